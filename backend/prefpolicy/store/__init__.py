"""Persistence of sessions: SQLAlchemy models, engine set-up, the repository, migrations."""

from .migrate import upgrade
from .repository import Database, IntegrityError, Repository

__all__ = ["Database", "IntegrityError", "Repository", "upgrade"]
