"""What the commands share: failing with a message, and the session database option."""

from __future__ import annotations

import os
from typing import Annotated

import typer


def fail(message: str) -> None:
    typer.echo(f"Error: {message}", err=True)
    raise typer.Exit(code=2)


DB_OPTION_HELP = "SQLAlchemy URL of the session database (default: $PREFPOLICY_DB, else the " \
                 "SQLite file ./data/prefpolicy.sqlite, its folder created)."


DbOption = Annotated[str | None, typer.Option(help=DB_OPTION_HELP)]


def db_url(db: str | None) -> str:
    return db or os.environ.get("PREFPOLICY_DB") or "sqlite:///data/prefpolicy.sqlite"


def migrate(url: str, quiet: bool = False) -> None:
    from sqlalchemy.engine import make_url

    from ..store import upgrade

    shown = make_url(url).render_as_string(hide_password=True)
    try:
        upgrade(url)
    except Exception as exc:  # a bad URL, an unreachable server, a read-only file…
        fail(f"cannot bring the database {shown} to the newest schema: {exc}")
    if not quiet:
        typer.echo(f"database {shown} is at the newest schema", err=True)
