"""End to end: a real `prefpolicy serve` process, driven over HTTP.

The server runs on a temporary SQLite file and, where a PostgreSQL server
can be started (see ``tests/pg_cluster.py``), on a PostgreSQL database too.
"""

import csv
import io
import sqlite3
import threading
import time

import httpx
import pytest

from factories import FAST, Server, oracle_ranking, worst_first
from prefpolicy.api import schemas
from prefpolicy.store.engine import POOL_OVERFLOW, POOL_SIZE


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def server(request, tmp_path_factory):
    workdir = tmp_path_factory.mktemp("server")
    if request.param == "sqlite":
        db = f"sqlite:///{workdir / 'x.sqlite'}"
    else:
        db = request.getfixturevalue("postgres").create_database(f"e2e_{workdir.name}")
    running = Server(db, workdir)
    yield running
    running.stop()


def create(http, **body):
    response = http.post("/api/sessions", json={"name": "e2e", "seed": 1, "settings": FAST,
                                                **body})
    assert response.status_code == 201, response.text
    return response.json()["id"]


def answer(http, sid, query, rank=oracle_ranking):
    return http.post(f"/api/sessions/{sid}/answers",
                     json={"query_id": query["id"], "ranking": rank(query), "source": "script"})


@pytest.mark.parametrize("mode", ["pair", "ranking", "archive"])
def test_scripted_expert_improves_the_policy(server, mode):
    with server.client(timeout=30) as http:
        sid = create(http, query_mode=mode)
        query = http.get(f"/api/sessions/{sid}/query").json()
        for _ in range(30):
            response = answer(http, sid, query)
            assert response.status_code == 200, response.text
            query = response.json()
        assert query["id"] == 30
        first = http.get(f"/api/sessions/{sid}/policies/0").json()["score"]
        best = http.get(f"/api/sessions/{sid}/best").json()["score"]
        assert best < first
        entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
        assert len(entries) == 30 and {e["source"] for e in entries} == {"script"}
        assert http.get(f"/api/sessions/{sid}/replay").json()["identical"]


def test_answers_are_idempotent_and_one_of_two_racing_answers_wins(server):
    with server.client(timeout=30) as http:
        sid = create(http, query_mode="ranking")
        query = http.get(f"/api/sessions/{sid}/query").json()
        first, again = answer(http, sid, query), answer(http, sid, query)
        assert first.status_code == again.status_code == 200
        assert first.content == again.content
        conflict = answer(http, sid, query, rank=worst_first)
        assert conflict.status_code == 409 and "already answered" in conflict.json()["detail"]

        query = first.json()
        rankings = [oracle_ranking(query), worst_first(query), oracle_ranking(query)]
        barrier = threading.Barrier(len(rankings))
        results = [None] * len(rankings)

        def send(k):
            with server.client(timeout=30) as own:
                barrier.wait()
                results[k] = own.post(f"/api/sessions/{sid}/answers",
                                      json={"query_id": query["id"], "ranking": rankings[k]})

        threads = [threading.Thread(target=send, args=(k,)) for k in range(len(rankings))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        codes = [r.status_code for r in results]
        # Either the oracle's answer won (both its senders get the same response,
        # the other 409) or the reversed one did (both oracle senders get 409).
        assert codes in ([200, 409, 200], [409, 200, 409]), codes
        if codes[0] == 200:
            assert results[0].content == results[2].content
        entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
        assert len(entries) == 2
        assert entries[1]["ranking"] == rankings[codes.index(200)]


def test_retries_and_races_store_each_answer_once_and_say_so(server):
    """The retry rules over HTTP: a retried undo drops one answer, a retried answer with
    another note is 409, an answer to an undone query is 409 with the open id, and a
    client racing /auto gets 409s, never a 200 for an answer that was not stored."""
    with server.client(timeout=60) as http:
        sid = create(http, query_mode="pair")
        query = http.get(f"/api/sessions/{sid}/query").json()
        for _ in range(3):
            response = answer(http, sid, query)
            assert response.status_code == 200, response.text
            query = response.json()
        undo = {"query_id": query["last_query_id"]}
        first = http.post(f"/api/sessions/{sid}/undo", json=undo)
        again = http.post(f"/api/sessions/{sid}/undo", json=undo)  # a client's retry
        assert first.status_code == again.status_code == 200 and first.content == again.content
        assert http.get(f"/api/sessions/{sid}").json()["n_answers"] == 2
        # The undone query is closed for good: its id names no open query again.
        stale = answer(http, sid, query | {"id": undo["query_id"]})
        assert stale.status_code == 409, stale.text
        assert stale.json()["open_query_id"] == first.json()["id"] != undo["query_id"]

        reopened = first.json()
        noted = {"query_id": reopened["id"], "ranking": oracle_ranking(reopened),
                 "source": "script", "note": "first thoughts"}
        assert http.post(f"/api/sessions/{sid}/answers", json=noted).status_code == 200
        changed = http.post(f"/api/sessions/{sid}/answers",
                            json=noted | {"note": "second thoughts"})
        assert changed.status_code == 409 and "differs in its note" in changed.json()["detail"]
        entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
        assert entries[-1]["note"] == "first thoughts" and len(entries) == 3

    # A script answering the open query while /auto answers too.
    stop, results = threading.Event(), []

    def keep_answering():
        with server.client(timeout=60) as own:
            while not stop.is_set():
                open_now = own.get(f"/api/sessions/{sid}/query").json()
                response = answer(own, sid, open_now)
                results.append((open_now["id"], response.status_code, response.json()))

    racer = threading.Thread(target=keep_answering)
    racer.start()
    try:
        with server.client(timeout=120) as http:
            for _ in range(3):
                assert http.post(f"/api/sessions/{sid}/auto", json={"n": 4}).status_code == 200
    finally:
        stop.set()
        racer.join()
    with server.client(timeout=60) as http:
        entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
        stored = {e["query_id"]: e["source"] for e in entries}
        assert http.get(f"/api/sessions/{sid}/replay").json()["identical"]
    assert {code for _, code, _ in results} <= {200, 409}, results
    for query_id, code, body in results:
        if code == 200:  # acknowledged: stored as the script's
            assert stored[query_id] == "script", (query_id, stored)
        else:  # refused: says which query is open
            assert "open_query_id" in body and stored.get(query_id) != "script"
    ids = [e["query_id"] for e in entries]
    assert results and ids == sorted(set(ids)) and "auto" in stored.values()


def test_export_import_replay_is_identical(server):
    with server.client(timeout=30) as http:
        sid = create(http, query_mode="archive", expert={"kind": "emulated",
                                                         "noise": {"kind": "mistake"}})
        query = http.get(f"/api/sessions/{sid}/query").json()
        for _ in range(3):
            query = answer(http, sid, query).json()
        http.post(f"/api/sessions/{sid}/auto", json={"n": 4})
        doc = http.get(f"/api/sessions/{sid}/export").json()
        imported = http.post("/api/sessions/import", json=doc)
        assert imported.status_code == 201, imported.text
        copy = imported.json()["id"]
        assert http.get(f"/api/sessions/{copy}/replay").json() == \
            {"identical": True, "n_answers": 7, "divergence": None}
        assert http.get(f"/api/sessions/{copy}/query").json()["policies"] == \
            http.get(f"/api/sessions/{sid}/query").json()["policies"]


def answered(http, sid: str, n: int) -> None:
    """Let the oracle answer until the session has ``n`` answers (``auto`` may stop early)."""
    given = http.get(f"/api/sessions/{sid}").json()["n_answers"]
    while given < n:
        response = http.post(f"/api/sessions/{sid}/auto",
                             json={"n": min(n - given, 200), "noise": {"kind": "oracle"}})
        assert response.status_code == 200, response.text
        given = http.get(f"/api/sessions/{sid}").json()["n_answers"]


def pairs_stated(ranking: list[list[int]]) -> int:
    """The comparison pairs a ranking states: each id against every later one."""
    sizes = [len(level) for level in ranking]
    return sum(size * (size - 1) // 2 + size * sum(sizes[k + 1:]) for k, size in enumerate(sizes))


@pytest.mark.parametrize("answers, body", [
    (12, {"cohort": {"size": 16}, "query_mode": "ranking"}),  # 500 before: the import's limits
    (220, {}),  # beyond the 200 answers one import re-runs
], ids=["cohort-16", "one-patient"])
def test_a_long_session_exports_whole_as_json_and_csv(server, monkeypatch, answers, body):
    with server.client(timeout=120) as http:
        sid = create(http, **body)
        answered(http, sid, answers)
        # Downloads left after their first piece, more than the server's database
        # connections: each gives its read transaction back.
        for _ in range(POOL_SIZE + POOL_OVERFLOW + 1):
            with http.stream("GET", f"/api/sessions/{sid}/export") as left:
                next(left.iter_bytes())
        response = http.get(f"/api/sessions/{sid}/export")
        assert response.status_code == 200 and "attachment" in \
            response.headers["content-disposition"]
        # Whole and valid: the import's model reads it (its size check aside).
        monkeypatch.setattr(schemas, "check_import_size", lambda data: None)
        doc = schemas.ExportDoc.model_validate_json(response.content)
        assert len(doc.answers) == answers and len(doc.queries) == answers + 1
        assert [a.seq for a in doc.answers] == list(range(answers))
        shown = {pid for q in doc.queries for pid in q.policies}
        assert shown <= {p.id for p in doc.policies}
        table = http.get(f"/api/sessions/{sid}/export?format=csv")
        assert table.status_code == 200, table.text
        rows = list(csv.DictReader(io.StringIO(table.text)))
        assert len(rows) == sum(pairs_stated(a.ranking) for a in doc.answers)
        assert [int(r["seq"]) for r in rows] == sorted(int(r["seq"]) for r in rows)
        assert {int(r["seq"]) for r in rows} == set(range(answers))
        # And it imports back: at once, or as a job followed to its end.
        imported = http.post("/api/sessions/import", content=response.content,
                             headers={"content-type": "application/json"})
        assert imported.status_code in (201, 202), imported.text
        if imported.status_code == 202:
            job = imported.json()
            while job["state"] in ("queued", "running"):
                time.sleep(0.5)
                job = http.get(imported.headers["Location"]).json()
            assert job["state"] == "done", job
            copy = job["result"]["session_id"]
        else:
            copy = imported.json()["id"]
        assert http.get(f"/api/sessions/{copy}").json()["n_answers"] == answers
        again = http.get(f"/api/sessions/{copy}/export")
        assert [a["query_id"] for a in again.json()["answers"]] == \
            [a.query_id for a in doc.answers]


def test_an_import_sent_twice_with_one_idempotency_key_makes_one_session(server):
    with server.client(timeout=60) as http:
        sid = create(http, query_mode="pair")
        answered(http, sid, 4)
        doc = http.get(f"/api/sessions/{sid}/export").content
        before = {s["id"] for s in http.get("/api/sessions").json()}
        sent = [http.post("/api/sessions/import", content=doc,
                          headers={"content-type": "application/json",
                                   "Idempotency-Key": "import-ward-3"}) for _ in range(2)]
        assert [r.status_code for r in sent] == [201, 201], sent[0].text
        assert sent[0].json() == sent[1].json()
        assert sent[1].headers["Idempotent-Replayed"] == "true"
        after = {s["id"] for s in http.get("/api/sessions").json()}
        assert after - before == {sent[0].json()["id"]}
        # The same key with another file cannot be a retry.
        other = http.post("/api/sessions/import", content=doc.replace(b'"seed":1', b'"seed":2'),
                          headers={"content-type": "application/json",
                                   "Idempotency-Key": "import-ward-3"})
        assert other.status_code == 422 and "another body" in other.json()["detail"]


def test_kill_mid_session_loses_no_acknowledged_answer(tmp_path):
    path = tmp_path / "x.sqlite"
    db = f"sqlite:///{path}"
    server = Server(db, tmp_path)
    acknowledged: list[tuple[dict, dict]] = []  # (answer sent, response)
    in_flight: list[dict] = []
    try:
        with server.client(timeout=30) as http:
            sid = create(http, query_mode="archive")
            query = http.get(f"/api/sessions/{sid}/query").json()
        stop = threading.Event()

        def keep_answering(query):
            with server.client(timeout=30) as http:
                while not stop.is_set():
                    body = {"query_id": query["id"], "ranking": oracle_ranking(query)}
                    in_flight[:] = [body]
                    try:
                        response = http.post(f"/api/sessions/{sid}/answers", json=body)
                    except httpx.TransportError:
                        return  # the server died under this request
                    acknowledged.append((body, response.json()))
                    query = response.json()

        worker = threading.Thread(target=keep_answering, args=(query,))
        worker.start()
        while len(acknowledged) < 8:
            threading.Event().wait(0.01)
        server.kill()
        stop.set()
        worker.join()
    finally:
        server.stop()

    with sqlite3.connect(path) as raw:
        assert raw.execute("PRAGMA integrity_check").fetchone() == ("ok",)

    server = Server(db, tmp_path)
    try:
        with server.client(timeout=30) as http:
            entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
            acked = len(acknowledged)
            assert [e["ranking"] for e in entries[:acked]] == \
                [body["ranking"] for body, _ in acknowledged]
            now_open = http.get(f"/api/sessions/{sid}/query").json()
            if len(entries) == acked:
                assert now_open == acknowledged[-1][1]
            else:
                # The request in flight at the kill was committed, unacknowledged:
                # sending it again is answered as it would have been.
                assert len(entries) == acked + 1
                assert entries[-1]["ranking"] == in_flight[0]["ranking"]
                again = http.post(f"/api/sessions/{sid}/answers", json=in_flight[0])
                assert again.json() == now_open
            assert http.get(f"/api/sessions/{sid}/replay").json()["identical"]
    finally:
        server.stop()


def test_oversized_and_non_json_bodies_over_http(server):
    with server.client(timeout=30) as http:
        sid = create(http)
        huge = b'{"query_id": 0, "ranking": [' + b"1, " * 400_000 + b"0]}"
        json_type = {"content-type": "application/json"}
        declared = http.post(f"/api/sessions/{sid}/answers", content=huge, headers=json_type)
        assert declared.status_code == 413 and "limit" in declared.json()["detail"]
        chunked = http.post(f"/api/sessions/{sid}/answers", headers=json_type,
                            content=(huge[k:k + 65536] for k in range(0, len(huge), 65536)))
        assert chunked.request.headers["transfer-encoding"] == "chunked"
        assert chunked.status_code == 413 and "limit" in chunked.json()["detail"]
        text = http.post(f"/api/sessions/{sid}/answers", content=b"query 0: 1 > 0",
                         headers={"content-type": "text/plain"})
        assert text.status_code == 415
        assert http.get(f"/api/sessions/{sid}").json()["n_answers"] == 0


def test_a_first_start_prints_a_one_time_sign_in_link(tmp_path):
    import re

    db = f"sqlite:///{tmp_path / 'first.sqlite'}"
    server = Server(db, tmp_path)
    try:
        printed = re.findall(r"http://127\.0\.0\.1:(\d+)/\?signin=(ppl_[\w-]+)",
                             server.log.read_text())
        assert len(printed) == 1 and printed[0][0] == str(server.port)
        link = printed[0][1]
        with httpx.Client(base_url=server.url, timeout=30) as browser:
            assert browser.get("/api/sessions").status_code == 401
            signed_in = browser.post("/api/auth/link", json={"token": link})
            assert signed_in.json() == {"name": "local", "via": "cookie"}
            assert browser.get("/api/sessions").json() == []
            # A write another site makes the browser send is refused over real HTTP too.
            forged = browser.post("/api/sessions", json={"name": "forged"},
                                  headers={"Origin": "https://evil.example"})
            assert forged.status_code == 403
            assert browser.post("/api/auth/link", json={"token": link}).status_code == 401
    finally:
        server.stop()
    # The test server gave its own user a token: someone can sign in, so no new link.
    again = Server(db, tmp_path)
    again.stop()
    assert "signin=" not in again.log.read_text()


def test_the_sign_in_link_names_the_public_address(tmp_path, monkeypatch):
    monkeypatch.setenv("PREFPOLICY_PUBLIC_URL", "https://ward.example/prefpolicy/")
    server = Server(f"sqlite:///{tmp_path / 'public.sqlite'}", tmp_path)
    server.stop()
    assert "    https://ward.example/prefpolicy/?signin=ppl_" in server.log.read_text()


def test_parallel_wrong_passwords_do_not_outrun_the_rate_limit(tmp_path):
    db = f"sqlite:///{tmp_path / 'limit.sqlite'}"
    server = Server(db, tmp_path)
    try:
        from prefpolicy.service.accounts import Accounts
        from prefpolicy.store import Database

        store = Database(db)
        Accounts(store).add_user("clinician", "the right password")
        store.dispose()
        barrier = threading.Barrier(12)
        codes = []

        def guess():
            with httpx.Client(base_url=server.url, timeout=60) as http:
                barrier.wait()
                codes.append(http.post("/api/auth/login", json={
                    "name": "clinician", "password": "a wrong guess"}).status_code)

        threads = [threading.Thread(target=guess) for _ in range(12)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        # 5 failures per name: however the 12 interleave, only 5 get a password check.
        assert sorted(codes) == [401] * 5 + [429] * 7
    finally:
        server.stop()
