"""The REST API (SPEC §6): routers, schemas, dependencies."""

from .app import create_app
from .settings import Settings

__all__ = ["Settings", "create_app"]
