"""Bring a database to the newest schema with Alembic, from any working directory."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine
from sqlalchemy.engine import make_url

import prefpolicy

from .engine import writer


def migrations_dir() -> Path:
    """The top-level ``migrations/`` folder of the repository.

    It sits beside ``backend/``, outside the package, so it is found from the
    package's location; that holds for the editable install (``pip install -e``)
    every entry point here uses, not for a wheel, which would need the folder
    shipped inside the package.
    """
    path = Path(prefpolicy.__file__).resolve().parents[2] / "migrations"
    if not (path / "env.py").is_file():
        raise RuntimeError(f"Alembic migrations not found in {path}; install the project "
                           "with `pip install -e .` from a checkout")
    return path


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(migrations_dir()))
    config.attributes["url"] = url  # read by env.py
    return config


def upgrade(url: str, revision: str = "head", *, engine: Engine | None = None) -> None:
    """Apply every migration up to ``revision``, creating an SQLite file and its folder.

    With ``engine`` the migrations run on one of its connections (an in-memory
    SQLite database exists only there).
    """
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    config = alembic_config(url)
    if engine is None:
        command.upgrade(config, revision)
        return
    with writer(engine).connect() as connection:
        config.attributes["connection"] = connection
        command.upgrade(config, revision)
