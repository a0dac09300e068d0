"""The SQLite settings the service relies on, through the repository."""

import threading
from datetime import UTC, datetime

import pytest

from factories import db_url
from prefpolicy.store import Database, IntegrityError, upgrade


@pytest.fixture
def db(tmp_path):
    url = db_url(tmp_path)
    upgrade(url)
    database = Database(url)
    yield database
    database.dispose()


def add_session(repo, sid="s1"):
    owner = repo.ensure_user("local")
    return repo.add_session(id=sid, owner_id=owner, name="n", config={}, expert={}, seed=1,
                            created_at=datetime.now(UTC))


def add_answer(repo, sid="s1", seq=0):
    repo.add_answer(session_id=sid, seq=seq, query_id=seq, shown=[1, 0], ranking=[[1], [0]],
                    source="human", created_at=datetime.now(UTC))


def test_connection_settings(db):
    with db.engine.connect() as connection:
        pragma = connection.exec_driver_sql
        assert pragma("PRAGMA journal_mode").scalar() == "wal"
        assert pragma("PRAGMA foreign_keys").scalar() == 1
        assert pragma("PRAGMA busy_timeout").scalar() >= 5000


def test_one_answer_per_position(db):
    with db.write() as repo:
        add_session(repo)
        add_answer(repo)
    with pytest.raises(IntegrityError), db.write() as repo:
        add_answer(repo)
    with db.read() as repo:
        assert repo.n_answers("s1") == 1


def test_failed_write_changes_nothing(db):
    with pytest.raises(RuntimeError), db.write() as repo:
        add_session(repo)
        raise RuntimeError("boom")
    with db.read() as repo:
        assert repo.sessions("local") == []


def test_foreign_keys_are_enforced(db):
    with pytest.raises(IntegrityError), db.write() as repo:
        add_answer(repo, sid="nosuchsession")


def test_writers_queue_up_instead_of_deadlocking(db):
    """A write transaction that reads first still sees the writer before it.

    With a deferred BEGIN the second writer's read would start a snapshot
    before the first commits, and its write would then fail ("database is
    locked"); BEGIN IMMEDIATE makes it wait for the first instead.
    """
    with db.write() as repo:
        add_session(repo)
    inside = threading.Event()
    seen = []

    def first():
        with db.write() as repo:
            add_answer(repo, seq=0)
            inside.set()
            threading.Event().wait(0.3)  # hold the write lock a while

    def second():
        inside.wait()
        with db.write() as repo:
            n = repo.n_answers("s1")
            seen.append(n)
            add_answer(repo, seq=n)

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert seen == [1]
    with db.read() as repo:
        assert [a.seq for a in repo.answers("s1")] == [0, 1]


def test_times_come_back_in_utc(db):
    with db.write() as repo:
        add_session(repo)
    with db.read() as repo:
        assert repo.session("local", "s1").created_at.utcoffset().total_seconds() == 0


def test_sessions_belong_to_their_owner(db):
    with db.write() as repo:
        add_session(repo)
    with db.read() as repo:
        assert repo.session("local", "s1") is not None
        assert repo.session("someone else", "s1") is None


def test_deleting_a_session_deletes_its_log(db):
    with db.write() as repo:
        add_session(repo)
        add_answer(repo)
        repo.add_snapshot("s1", 0, state={}, summary={}, utility=None)
        repo.add_policies("s1", [{"pid": 0, "first_seq": 0, "params": [0.0] * 41,
                                  "trajectory": {}, "score": 1.0}])
    with db.write() as repo:
        repo.delete_session("s1")
    with db.read() as repo:
        assert repo.n_answers("s1") == 0 and repo.n_policies("s1") == 0
        assert repo.latest_snapshot("s1") is None


def test_writers_of_other_processes_wait_on_the_lock_file_beside_the_database(db, tmp_path):
    """Writers queue on an flock of ``<database>-write.lock``: one held by another
    process holds back a write here until it is released (and then it succeeds)."""
    import subprocess
    import sys
    import time

    with db.write() as repo:
        add_session(repo)
    lock_file = tmp_path / "test.sqlite-write.lock"
    assert lock_file.exists()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, sys, time\n"
         "f = open(sys.argv[1], 'a')\nfcntl.flock(f, fcntl.LOCK_EX)\n"
         "print('held', flush=True)\ntime.sleep(0.6)\n", str(lock_file)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        began = time.monotonic()
        with db.write() as repo:
            add_answer(repo)
        assert time.monotonic() - began >= 0.4
    finally:
        holder.wait(timeout=10)
    with db.read() as repo:
        assert repo.n_answers("s1") == 1


def test_a_database_server_gets_a_pool_as_large_as_a_busy_process_needs():
    # A process serves up to 40 requests at once; with SQLAlchemy's default pool of 5,
    # most requests under load opened a connection (a new PostgreSQL backend) each.
    from prefpolicy.store.engine import POOL_OVERFLOW, POOL_SIZE, make_engine

    engine = make_engine("postgresql+psycopg://user:secret@127.0.0.1:1/none")
    assert engine.pool.size() == POOL_SIZE >= 20 and engine.pool._max_overflow == POOL_OVERFLOW
    engine.dispose()


def test_json_columns_read_as_json_reads_them_to_the_bit():
    import json
    import math

    import numpy as np

    from prefpolicy.store.repository import loads

    rng = np.random.default_rng(0)
    floats = (rng.standard_normal(5000) * 10.0 ** rng.integers(-300, 300, 5000)).tolist()
    floats += [5e-324, 1e-310, 1.7976931348623157e308, -0.0, 0.1, 1 / 3, 1e16, 123456789.0]
    for value in (floats, [2**63 - 1, -(2**63), 0, -1], {"é": "\u00e9", "n": None, "t": True},
                  {"s": "\ud800"}, [[3], [1, 2]], {"digits": "1234567890123456789012"}):
        text = json.dumps(value)
        assert repr(loads(text)) == repr(json.loads(text)) == repr(value)
    # What json.dumps writes and orjson refuses: still read.
    special = loads(json.dumps([math.nan, math.inf, -math.inf]))
    assert math.isnan(special[0]) and special[1:] == [math.inf, -math.inf]
    assert np.array_equal(np.array(loads(json.dumps(floats))).view(np.int64),
                          np.array(floats).view(np.int64))
