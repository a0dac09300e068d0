"""Engines with the connection settings the service relies on.

SQLite (the default) gets WAL (readers never block the writer), foreign keys,
a busy timeout, and write transactions opened with ``BEGIN IMMEDIATE``: a
transaction that reads and then writes would otherwise start as a reader and
fail to upgrade ("database is locked") when another writer got there first.
pysqlite's own transaction handling is disabled so that SQLAlchemy emits the
BEGIN (see SQLAlchemy's "Serializable isolation / Savepoints / Transactional
DDL" notes for pysqlite); the writers of a SQLite file queue on a lock file
beside it (:func:`write_lock`).  Other databases are used as they come, except
that a pooled connection is tested before use (``pool_pre_ping``): a server
process outlives restarts of a database server, which close its connections.
"""

from __future__ import annotations

import json
import os
import threading
from contextlib import AbstractContextManager, nullcontext
from functools import partial

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.pool import StaticPool

try:
    import fcntl
except ImportError:  # not a POSIX system
    fcntl = None

BUSY_TIMEOUT_MS = 30_000
# Connections a server process keeps open to a database server, and opens beyond
# them at peaks (closed again when returned).  A request holds one while it reads
# or writes, and a process serves up to 40 requests at once: with SQLAlchemy's
# default of 5 most requests under load opened a connection of their own, a new
# server process each time on PostgreSQL.
POOL_SIZE = 20
POOL_OVERFLOW = 10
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
        kwargs.update(pool_pre_ping=True, pool_size=POOL_SIZE, max_overflow=POOL_OVERFLOW)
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


class _FileWriteLock:
    """One writer at a time on a SQLite file, queued in the kernel, not polled.

    The threads of a process take a lock of the process, then the process an
    exclusive ``flock`` of a file beside the database, held until the write
    transaction ends.  Waiters are woken the moment the writer before is
    done; in SQLite's busy handler they sleep up to 100 ms at a time however
    soon it is, and the unlucky ones wait seconds under 20 concurrent
    clients.  Without ``fcntl`` (not a POSIX system) only the threads queue.
    """

    def __init__(self, database: str):
        self._path = database + "-write.lock"
        self._threads = threading.RLock()
        self._depth = 0
        self._fd: int | None = None
        self._pid: int | None = None

    def __enter__(self) -> None:
        self._threads.acquire()
        try:
            if self._depth == 0 and fcntl is not None:
                if self._pid != os.getpid():  # a forked child needs its own open file
                    self._fd, self._pid = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o600), \
                        os.getpid()
                fcntl.flock(self._fd, fcntl.LOCK_EX)
            self._depth += 1
        except BaseException:
            self._threads.release()
            raise

    def __exit__(self, *exc) -> None:
        try:
            self._depth -= 1
            if self._depth == 0 and fcntl is not None:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
        finally:
            self._threads.release()


_WRITE_LOCKS: dict[str, _FileWriteLock] = {}
_LOCKS_LOCK = threading.Lock()


def write_lock(engine: Engine) -> AbstractContextManager:
    """What a write transaction holds, beyond the database's own lock: for a SQLite
    file, its :class:`_FileWriteLock` (one per file and process); elsewhere nothing,
    rows are locked and writers to different sessions run in parallel."""
    if engine.dialect.name != "sqlite" or engine.url.database in (None, "", ":memory:"):
        return nullcontext()
    path = os.path.abspath(engine.url.database)
    with _LOCKS_LOCK:
        return _WRITE_LOCKS.setdefault(path, _FileWriteLock(path))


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
