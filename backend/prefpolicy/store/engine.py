"""Engines with the connection settings the service relies on.

SQLite (the default) gets WAL (readers never block the writer), foreign keys,
a busy timeout, and write transactions opened with ``BEGIN IMMEDIATE``: a
transaction that reads and then writes would otherwise start as a reader and
fail to upgrade ("database is locked") when another writer got there first.
pysqlite's own transaction handling is disabled so that SQLAlchemy emits the
BEGIN (see SQLAlchemy's "Serializable isolation / Savepoints / Transactional
DDL" notes for pysqlite).  Other databases are used as they come.
"""

from __future__ import annotations

import json
from functools import partial

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.pool import StaticPool

BUSY_TIMEOUT_MS = 30_000
WRITE_OPTION = "prefpolicy_write"

_dumps = partial(json.dumps, separators=(",", ":"))


def make_engine(url: str) -> Engine:
    """An engine for ``url`` (any SQLAlchemy URL); SQLite is tuned as described above."""
    parsed = make_url(url)
    kwargs: dict = {"json_serializer": _dumps}
    sqlite = parsed.get_backend_name() == "sqlite"
    if sqlite:
        kwargs["connect_args"] = {"check_same_thread": False,
                                  "timeout": BUSY_TIMEOUT_MS / 1000}
        if parsed.database in (None, "", ":memory:"):
            # One shared connection, or every checkout would see its own empty database.
            kwargs["poolclass"] = StaticPool
    engine = create_engine(parsed, **kwargs)
    if sqlite:
        event.listen(engine, "connect", _sqlite_connect)
        event.listen(engine, "begin", _sqlite_begin)
    return engine


def writer(engine: Engine) -> Engine:
    """The same engine (and pool) whose transactions are write transactions."""
    return engine.execution_options(**{WRITE_OPTION: True})


def _sqlite_connect(dbapi_connection, _record) -> None:
    dbapi_connection.isolation_level = None  # we emit BEGIN ourselves
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
    cursor.close()


def _sqlite_begin(conn) -> None:
    write = conn.get_execution_options().get(WRITE_OPTION, False)
    conn.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")
