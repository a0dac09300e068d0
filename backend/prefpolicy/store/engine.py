"""Engines with the connection settings the service relies on.

SQLite (the default) gets WAL (readers never block the writer), foreign keys,
a busy timeout, and write transactions opened with ``BEGIN IMMEDIATE``: a
transaction that reads and then writes would otherwise start as a reader and
fail to upgrade ("database is locked") when another writer got there first.
pysqlite's own transaction handling is disabled so that SQLAlchemy emits the
BEGIN (see SQLAlchemy's "Serializable isolation / Savepoints / Transactional
DDL" notes for pysqlite).  Other databases are used as they come, except
that a pooled connection is tested before use (``pool_pre_ping``): a server
process outlives restarts of a database server, which close its connections.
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
    else:
        kwargs["pool_pre_ping"] = True
    engine = create_engine(parsed, **kwargs)
    if sqlite:
        event.listen(engine, "connect", _sqlite_connect)
        event.listen(engine, "begin", _sqlite_begin)
    return engine


def reader(engine: Engine) -> Engine:
    """The same engine (and pool) whose transactions each read one snapshot.

    SQLite's read transactions do already (WAL).  Elsewhere they run at
    REPEATABLE READ: at READ COMMITTED every statement would see the latest
    commit, and a history read between an undo's commit and the next
    statement would pair answers with snapshots that are gone.  Read-only
    transactions at that level never fail on a concurrent update.
    """
    if engine.dialect.name == "sqlite":
        return engine
    return engine.execution_options(isolation_level="REPEATABLE READ")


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
