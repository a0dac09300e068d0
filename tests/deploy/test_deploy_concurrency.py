"""Several server processes on one database: no answer lost, one winner per race.

SQLite: one ``prefpolicy serve --workers 2`` on one file.  PostgreSQL: two
separate ``prefpolicy serve`` processes on one database, each client sending
its requests to both in turn, so that no request finds its session's state
in the process that served the previous one.
"""

import threading

import pytest
from sqlalchemy import create_engine, text

from factories import FAST, Server, oracle_ranking, worst_first

CLIENTS = 20
ANSWERS = 6
SETUPS = {"pair": ("ppl", "pair"), "ranking": ("ppl-parametric", "ranking"),
          "archive": ("es", "archive")}


@pytest.fixture(params=["sqlite", "postgresql"])
def deployment(request, tmp_path):
    """(database URL, the servers) for one database behind two server processes."""
    if request.param == "sqlite":
        db = f"sqlite:///{tmp_path / 'shared.sqlite'}"
        servers = [Server(db, tmp_path, workers=2)]
    else:
        db = request.getfixturevalue("pg_url")
        # One after the other: the first brings the database to the newest schema.
        servers = [Server(db, tmp_path)]
        servers.append(Server(db, tmp_path))
    yield db, servers
    for server in servers:
        server.stop()


def run_at_once(target, n: int) -> list:
    """``target(k, barrier)`` in n threads released together; their results in order."""
    barrier = threading.Barrier(n)
    results: list = [None] * n

    def run(k):
        try:
            results[k] = target(k, barrier)
        except Exception as exc:  # reported by the test, not lost in a thread
            results[k] = exc

    threads = [threading.Thread(target=run, args=(k,)) for k in range(n)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    return results


def answer_counts(db: str) -> dict[str, int]:
    engine = create_engine(db)
    try:
        with engine.connect() as connection:
            return dict(connection.execute(
                text("SELECT session_id, count(*) FROM answers GROUP BY session_id")).all())
    finally:
        engine.dispose()


def test_twenty_sessions_answered_at_once_lose_nothing(deployment):
    db, servers = deployment
    modes = list(SETUPS)

    def client(k, barrier):
        method, mode = SETUPS[modes[k % len(modes)]]
        sent, codes = [], []
        clients = [server.client(timeout=120) for server in servers]
        try:
            def http(step):  # every request to the next process in turn
                return clients[(k + step) % len(clients)]

            barrier.wait()  # every session is created at once, the first with the first user
            created = http(0).post("/api/sessions", json={
                "name": f"client {k}", "seed": k, "method": method, "query_mode": mode,
                "settings": FAST})
            assert created.status_code == 201, created.text
            sid = created.json()["id"]
            query = http(1).get(f"/api/sessions/{sid}/query").json()
            for step in range(ANSWERS):
                body = {"query_id": query["id"], "ranking": oracle_ranking(query),
                        "source": "script"}
                response = http(step).post(f"/api/sessions/{sid}/answers", json=body)
                codes.append(response.status_code)
                assert response.status_code == 200, response.text
                sent.append(body["ranking"])
                query = response.json()
                assert query["id"] == step + 1
            return sid, sent, codes
        finally:
            for c in clients:
                c.close()

    results = run_at_once(client, CLIENTS)
    failures = [r for r in results if isinstance(r, BaseException)]
    assert not failures, failures[:3]
    assert {code for _, _, codes in results for code in codes} == {200}

    counts = answer_counts(db)
    assert counts == {sid: ANSWERS for sid, _, _ in results}
    with servers[-1].client(timeout=120) as http:
        for sid, sent, _ in results:
            entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
            assert [e["ranking"] for e in entries] == sent
            assert http.get(f"/api/sessions/{sid}/replay").json()["identical"]
        assert len(http.get("/api/sessions").json()) == CLIENTS


def test_two_clients_answering_one_query_at_once_one_wins(deployment):
    """Two different answers to the open query, sent together to different processes."""
    db, servers = deployment
    with servers[0].client(timeout=120) as http:
        sid = http.post("/api/sessions", json={"name": "race", "seed": 3, "query_mode": "ranking",
                                               "settings": FAST}).json()["id"]
    for round_ in range(4):
        with servers[0].client(timeout=120) as http:
            query = http.get(f"/api/sessions/{sid}/query").json()
        rankings = [oracle_ranking(query), worst_first(query)]

        def send(k, barrier):
            with servers[k % len(servers)].client(timeout=120) as own:
                barrier.wait()
                return own.post(f"/api/sessions/{sid}/answers",
                                json={"query_id": query["id"], "ranking": rankings[k]})

        responses = run_at_once(send, 2)
        codes = sorted(r.status_code for r in responses)
        assert codes == [200, 409], [r.text for r in responses]
        winner = next(k for k, r in enumerate(responses) if r.status_code == 200)
        assert "already answered" in responses[1 - winner].json()["detail"]
        with servers[-1].client(timeout=120) as http:
            entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
            assert len(entries) == round_ + 1
            assert entries[-1]["ranking"] == rankings[winner]
            # The loser, sent again, learns the same: the answer stands.
            again = http.post(f"/api/sessions/{sid}/answers",
                              json={"query_id": query["id"], "ranking": rankings[1 - winner]})
            assert again.status_code == 409
    assert answer_counts(db) == {sid: 4}


def test_answer_undo_and_auto_at_once_keep_the_log_whole(deployment):
    """Requests that change one session, sent together: each fully happens or is refused."""
    db, servers = deployment
    with servers[0].client(timeout=120) as http:
        sid = http.post("/api/sessions", json={"name": "busy", "seed": 5, "query_mode": "pair",
                                               "settings": FAST}).json()["id"]
        http.post(f"/api/sessions/{sid}/auto", json={"n": 2})
    for _ in range(5):
        with servers[0].client(timeout=120) as http:
            query = http.get(f"/api/sessions/{sid}/query").json()
        requests = [("answers", {"query_id": query["id"], "ranking": oracle_ranking(query)}),
                    ("undo", {"query_id": query["last_query_id"]}), ("auto", {"n": 2})]

        def send(k, barrier):
            path, body = requests[k]
            with servers[k % len(servers)].client(timeout=120) as own:
                barrier.wait()
                return own.post(f"/api/sessions/{sid}/{path}", json=body)

        responses = run_at_once(send, len(requests))
        # An answer that finds its query closed by the others is a 409, and so is an undo
        # that finds another answer last: whoever loses a race learns it; nothing fails.
        assert responses[2].status_code == 200, responses[2].text
        assert {r.status_code for r in responses[:2]} <= {200, 409}, [r.text for r in responses]
    with servers[-1].client(timeout=120) as http:
        entries = http.get(f"/api/sessions/{sid}/history").json()["entries"]
        assert [e["seq"] for e in entries] == list(range(len(entries)))
        assert http.get(f"/api/sessions/{sid}/replay").json()["identical"]
        ids = [e["query_id"] for e in entries] + [http.get(f"/api/sessions/{sid}/query").json()["id"]]
        assert ids == sorted(set(ids))  # never reused, in the log's order
    assert answer_counts(db) == {sid: len(entries)}
