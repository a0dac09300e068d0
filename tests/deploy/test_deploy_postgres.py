"""The store and the service on a real PostgreSQL server (a throwaway one: tests/pg_cluster.py)."""

import threading
import time

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import create_engine, text

from factories import FAST, oracle_ranking, worst_first
from prefpolicy.service.records import learner_after, tell_and_write
from prefpolicy.service.sessions import Conflict, Service
from prefpolicy.store import Database, upgrade
from prefpolicy.store.models import Base

USER = "local"


@pytest.fixture
def service(pg_url):
    upgrade(pg_url)
    db = Database(pg_url)
    yield Service(db)
    db.dispose()


def new_session(service, **overrides) -> str:
    fields = {"name": "pg", "patient": {}, "horizon": 12, "method": "ppl",
              "query_mode": "ranking", "seed": 11, "settings": FAST, **overrides}
    return service.create_session(USER, **fields)["id"]


def test_migrations_match_the_models(pg_url):
    upgrade(pg_url)
    upgrade(pg_url)  # a second time changes nothing
    db = Database(pg_url)
    try:
        with db.engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            assert compare_metadata(context, Base.metadata) == []
        assert db.engine.dialect.name == "postgresql"
    finally:
        db.dispose()


def test_times_are_utc_whatever_the_server_time_zone(pg_url):
    admin = create_engine(pg_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        name = connection.execute(text("SELECT current_database()")).scalar()
        connection.execute(text(f"ALTER DATABASE \"{name}\" SET timezone TO 'Asia/Tokyo'"))
    admin.dispose()
    upgrade(pg_url)
    db = Database(pg_url)
    try:
        with db.engine.connect() as connection:
            assert connection.execute(text("SHOW timezone")).scalar() == "Asia/Tokyo"
        service = Service(db)
        sid = new_session(service)
        service.answer(USER, sid, 0, oracle_ranking(service.query(USER, sid)))
        created = service.session(USER, sid)["created_at"]
        answered = service.history(USER, sid)["entries"][0]["answered_at"]
        assert created.utcoffset().total_seconds() == answered.utcoffset().total_seconds() == 0
    finally:
        db.dispose()


def waiting_on_a_lock(url: str, timeout: float = 60.0) -> None:
    """Return once some transaction of this database waits for another's lock."""
    engine = create_engine(url, isolation_level="AUTOCOMMIT")
    deadline = time.monotonic() + timeout
    try:
        with engine.connect() as connection:
            while time.monotonic() < deadline:
                if connection.execute(text(
                        "SELECT count(*) FROM pg_stat_activity WHERE datname = current_database()"
                        " AND wait_event_type = 'Lock'")).scalar():
                    return
                time.sleep(0.02)
    finally:
        engine.dispose()
    raise AssertionError("no transaction came to wait for the rival's uncommitted answer")


@pytest.mark.parametrize("rival_rank, outcome", [(oracle_ranking, "same response"),
                                                 (worst_first, "409")])
def test_an_answer_that_loses_on_the_unique_key(service, pg_url, rival_rank, outcome):
    """The fallback for a writer that did not queue on the session's row.

    Every writer of this version locks the session's row first, so answers
    to one session queue up and the UNIQUE key (session_id, seq) is never
    what decides between them.  A writer that skips the lock — an older
    process, a script on the database — can still insert answer n first;
    then the answer that loses on the key is judged against it: the same
    answer gets the same response, a different one 409.
    """
    sid = new_session(service)
    query = service.query(USER, sid)
    with service.db.read() as repo:
        row = repo.session(USER, sid)
    release, stored = threading.Event(), threading.Event()

    def rival():
        # What a writer stores for answer 0, without taking the row lock.
        with service.db.write() as repo:
            tell_and_write(repo, row, learner_after(repo, row, 0), rival_rank(query), source="human")
            stored.set()
            assert release.wait(60)

    result: dict = {}

    def ours():
        try:
            result["response"] = service.answer(USER, sid, query["id"], oracle_ranking(query))
        except Conflict as exc:
            result["conflict"] = str(exc)

    first = threading.Thread(target=rival)
    first.start()
    assert stored.wait(60)
    second = threading.Thread(target=ours)
    second.start()
    waiting_on_a_lock(pg_url)  # ours has told the learner and now waits on the key
    release.set()
    first.join(60)
    second.join(60)

    if outcome == "same response":
        assert result["response"] == service.query(USER, sid)
        assert result["response"]["id"] == 1
    else:
        assert "already answered" in result["conflict"]
    history = service.history(USER, sid)["entries"]
    assert [e["ranking"] for e in history] == [rival_rank(query)]
    assert service.replay(USER, sid)["identical"]


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_a_read_transaction_sees_one_snapshot(backend, tmp_path, request):
    url = f"sqlite:///{tmp_path / 'x.sqlite'}" if backend == "sqlite" else \
        request.getfixturevalue("pg_url")
    upgrade(url)
    db = Database(url)
    try:
        service = Service(db)
        sid = new_session(service)
        query = service.query(USER, sid)
        with db.read() as repo:
            assert repo.n_answers(sid) == 0
            service.answer(USER, sid, 0, oracle_ranking(query))  # commits meanwhile
            assert repo.n_answers(sid) == 0
            assert repo.summary(sid, 1) is None
        with db.read() as repo:
            assert repo.n_answers(sid) == 1
    finally:
        db.dispose()


# ---------------------------------------------------------------------------- accounts
@pytest.fixture
def pg_client(pg_url):
    from fastapi.testclient import TestClient

    from factories import bearer
    from prefpolicy.api import Settings, create_app

    app = create_app(Settings(database_url=pg_url))
    with TestClient(app, headers=bearer(app.state.accounts.add_user("tester"))) as client:
        yield client
    app.state.service.db.dispose()


def test_hostile_input_is_a_4xx_on_postgresql(pg_client):
    sid = pg_client.post("/api/sessions", json={"name": "pg", "settings": FAST}).json()["id"]
    nul = "a\u0000b"
    requests = [
        ("POST", "/api/auth/login", {"name": nul, "password": "whatever1"}),
        ("POST", "/api/auth/link", {"token": nul}),
        ("POST", "/api/tokens", {"label": nul}),
        ("POST", "/api/sessions", {"name": nul}),
        ("POST", "/api/sessions", {"name": "x", "settings": {nul: 1}}),
        ("DELETE", f"/api/tokens/{2**31}", None),
        ("GET", f"/api/sessions/{sid}/policies/{2**31}", None),
        ("POST", f"/api/sessions/{sid}/answers", {"query_id": 2**40, "ranking": [[0], [1]]}),
        ("GET", "/api/sessions/%00", None),
        ("GET", "/api/sessions/" + "f" * 500, None),
    ]
    for method, path, body in requests:
        response = pg_client.request(method, path, json=body)
        assert 400 <= response.status_code < 500, (method, path, response.text)
    assert len(pg_client.get("/api/sessions").json()) == 1


def test_a_link_signs_in_once_under_a_race_on_postgresql(pg_url):
    from prefpolicy.service.accounts import Accounts, Unauthorized

    upgrade(pg_url)
    db = Database(pg_url)
    try:
        accounts = Accounts(db)
        link = accounts.issue_link("local")
        barrier = threading.Barrier(8)
        outcomes = []

        def use():
            barrier.wait()
            try:
                outcomes.append(accounts.sign_in_with_link(link)[0])
            except Unauthorized:
                outcomes.append(None)

        threads = [threading.Thread(target=use) for _ in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert outcomes.count("local") == 1 and outcomes.count(None) == 7
    finally:
        db.dispose()
