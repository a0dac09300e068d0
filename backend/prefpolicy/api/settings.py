"""What an app instance needs to know: its database and its request limits."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from ..service.accounts import SignInPolicy
from ..service.exchange import MAX_IMPORT_BYTES

DEFAULT_DB = "sqlite:///data/prefpolicy.sqlite"
MiB = 1024 * 1024


@dataclass(frozen=True)
class Settings:
    """Settings of one app; every test builds its own on a temporary SQLite file.

    Parameters
    ----------
    database_url : str, default="sqlite:///data/prefpolicy.sqlite"
        Any SQLAlchemy URL; a relative SQLite path is relative to the working directory.
    migrate : bool, default=True
        Bring the database to the newest schema when the app is created.
        ``prefpolicy serve`` migrates once itself and turns this off for its workers.
    max_body_bytes : int, default=1 MiB
        Largest request body, checked before the body is parsed.
    max_import_bytes : int, default=64 MiB
        Largest body of ``POST /api/sessions/import`` (an export carries every
        policy and J_t's weights after every answer).
    sign_in : SignInPolicy
        Lifetimes of sign-ins and links, and the failed sign-in limits.
    trusted_origins : tuple of str, default=()
        Origins (``https://host:port``) from which browsers may send writes besides
        this server's own, e.g. when a proxy serves the app under another name.
    """

    database_url: str = DEFAULT_DB
    migrate: bool = True
    max_body_bytes: int = 1 * MiB
    max_import_bytes: int = MAX_IMPORT_BYTES
    sign_in: SignInPolicy = field(default_factory=SignInPolicy)
    trusted_origins: tuple[str, ...] = ()

    @classmethod
    def from_env(cls) -> Settings:
        """Read PREFPOLICY_DB, PREFPOLICY_MIGRATE and PREFPOLICY_TRUSTED_ORIGINS
        (comma-separated), as server worker processes do."""
        origins = os.environ.get("PREFPOLICY_TRUSTED_ORIGINS", "")
        return cls(database_url=os.environ.get("PREFPOLICY_DB", DEFAULT_DB),
                   migrate=os.environ.get("PREFPOLICY_MIGRATE", "1") not in ("0", "false", ""),
                   trusted_origins=tuple(o.strip() for o in origins.split(",") if o.strip()))
