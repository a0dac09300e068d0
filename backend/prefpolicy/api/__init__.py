"""The REST API (SPEC §6): routers, schemas, dependencies.

``create_app`` and ``Settings`` are imported on first use, so that importing one of the
API's light modules (:mod:`.responses`, the response bodies the client reuses) does not
build the app's imports: the learner, the database, FastAPI's routing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .app import create_app
    from .settings import Settings

__all__ = ["Settings", "create_app"]


def __getattr__(name: str) -> Any:
    if name == "create_app":
        from .app import create_app

        return create_app
    if name == "Settings":
        from .settings import Settings

        return Settings
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
