"""The open query, answers (idempotent, validated), undo and the emulated expert."""

import threading

import pytest

from factories import answer_open, make_session, oracle_ranking, state_of, worst_first


def open_query(client, sid):
    return client.get(f"/api/sessions/{sid}/query").json()


def post_answer(client, sid, query_id, ranking, **extra):
    return client.post(f"/api/sessions/{sid}/answers",
                       json={"query_id": query_id, "ranking": ranking, **extra})


def test_open_query_shows_labelled_trajectories(client):
    sid = make_session(client, horizon=5)["id"]
    query = open_query(client, sid)
    assert (query["id"], query["kind"], query["step"]) == (0, "pair", 0)
    assert (query["n_calls"], query["n_comparisons"], query["conflicts"]) == (1, 0, [])
    assert [(p["id"], p["label"], p["role"]) for p in query["policies"]] == \
        [(1, "A", "candidate"), (0, "B", "best")]
    trajectory = query["policies"][0]["trajectory"]
    assert set(trajectory) == {"month", "tumor", "toxicity", "dose", "survival"}
    assert trajectory["month"] == [0, 1, 2, 3, 4, 5]
    assert len(trajectory["dose"]) == 6 and trajectory["dose"][-1] is None
    assert trajectory["survival"][0] == 1.0


def test_answer_returns_the_next_query(client):
    sid = make_session(client)["id"]
    first = open_query(client, sid)
    following = post_answer(client, sid, 0, oracle_ranking(first)).json()
    assert following["id"] == 1 and following["n_answers"] == 1
    assert following["n_comparisons"] == 1 and following["n_calls"] == 2
    assert following == open_query(client, sid)


def test_same_answer_again_gives_the_same_response(client):
    sid = make_session(client)["id"]
    query = open_query(client, sid)
    levels = oracle_ranking(query)
    first = post_answer(client, sid, 0, levels)
    flat = [pid for level in levels for pid in level]
    again = post_answer(client, sid, 0, flat)  # the same order, written flat
    assert first.status_code == again.status_code == 200
    assert first.json() == again.json()
    answer_open(client, sid)
    # Still the same, later: it is the response to *that* answer.
    assert post_answer(client, sid, 0, levels).json() == first.json()
    assert client.get(f"/api/sessions/{sid}").json()["n_answers"] == 2


def test_different_answer_to_an_answered_query_is_a_conflict(client):
    sid = make_session(client)["id"]
    query = open_query(client, sid)
    post_answer(client, sid, 0, oracle_ranking(query))
    before = state_of(client, sid)
    response = post_answer(client, sid, 0, worst_first(query))
    assert response.status_code == 409
    assert "query 0 was already answered" in response.json()["detail"]
    assert state_of(client, sid) == before


def test_query_that_is_not_open_yet_is_a_conflict(client):
    sid = make_session(client)["id"]
    before = state_of(client, sid)
    response = post_answer(client, sid, 3, [1, 0])
    assert response.status_code == 409
    assert "query 3 has not been asked yet" in response.json()["detail"]
    assert "the open query is 0" in response.json()["detail"]
    assert response.json()["open_query_id"] == 0
    assert state_of(client, sid) == before


@pytest.mark.parametrize("ranking, names", [
    ([[1], [7]], "policy 7 is not part of this query"),
    ([[1], [1]], "policy 1 appears more than once"),
    ([[1, 1], [0]], "policy 1 appears more than once"),
    ([[1]], "leaves out shown policy 0"),
    ([[1], []], "ranking.1"),
    ([], "ranking"),
    ([["1"], [0]], "ranking.0"),
    ([[True], [0]], "ranking.0"),
    ([[1.5], [0]], "ranking.0"),
    ("1,0", "ranking"),
])
def test_bad_ranking_is_refused_and_changes_nothing(client, ranking, names):
    sid = make_session(client)["id"]
    before = state_of(client, sid)
    response = post_answer(client, sid, 0, ranking)
    assert response.status_code == 422, response.text
    assert names in response.json()["detail"]
    assert state_of(client, sid) == before


@pytest.mark.parametrize("body, names", [
    ({"ranking": [1, 0]}, "query_id"),
    ({"query_id": 0}, "ranking"),
    ({"query_id": -1, "ranking": [1, 0]}, "query_id"),
    ({"query_id": 0, "ranking": [1, 0], "source": "auto"}, "source"),
    ({"query_id": 0, "ranking": [1, 0], "weight": 2}, "weight"),
])
def test_bad_answer_body_is_refused(client, body, names):
    sid = make_session(client)["id"]
    before = state_of(client, sid)
    response = client.post(f"/api/sessions/{sid}/answers", json=body)
    assert response.status_code == 422 and names in response.json()["detail"]
    assert state_of(client, sid) == before


def test_malformed_json_wrong_type_and_oversized_bodies(client):
    sid = make_session(client)["id"]
    url = f"/api/sessions/{sid}/answers"
    before = state_of(client, sid)
    json_type = {"content-type": "application/json"}
    broken = client.post(url, content=b'{"query_id": 0,', headers=json_type)
    assert broken.status_code == 422 and "JSON" in broken.json()["detail"]
    text = client.post(url, content=b'{"query_id": 0, "ranking": [1, 0]}',
                       headers={"content-type": "text/plain"})
    assert text.status_code == 415 and "application/json" in text.json()["detail"]
    form = client.post(url, data={"query_id": "0"})
    assert form.status_code == 415
    huge = b'{"query_id": 0, "ranking": [' + b"1, " * 400_000 + b"0]}"
    oversized = client.post(url, content=huge, headers={"content-type": "application/json"})
    assert oversized.status_code == 413 and "limit is 1048576" in oversized.json()["detail"]

    def chunks():
        yield huge[:1000]
        yield huge[1000:]

    streamed = client.post(url, content=chunks(), headers={"content-type": "application/json"})
    assert streamed.status_code == 413 and "limit" in streamed.json()["detail"]
    assert state_of(client, sid) == before


@pytest.mark.parametrize("method, path", [
    ("get", "/query"), ("post", "/answers"), ("post", "/undo"), ("post", "/auto"),
    ("get", "/history"), ("get", "/policies/0"), ("get", "/best"), ("get", "/utility"),
    ("get", "/export"), ("get", "/replay"), ("get", ""), ("delete", ""),
])
def test_unknown_session_is_404(client, method, path):
    kwargs = {"json": {"query_id": 0, "ranking": [1, 0]}} if path == "/answers" else \
        {"json": {"query_id": 0}} if path == "/undo" else {}
    if path == "/auto":
        kwargs = {"json": {"n": 1}}
    response = client.request(method, f"/api/sessions/nosuchsession{path}", **kwargs)
    assert response.status_code == 404
    assert "nosuchsession" in response.json()["detail"]


def undo(client, sid, query_id):
    return client.post(f"/api/sessions/{sid}/undo", json={"query_id": query_id})


def test_undo_reopens_exactly_the_previous_query_with_a_new_id(client):
    sid = make_session(client, query_mode="ranking")["id"]
    answer_open(client, sid)
    before = state_of(client, sid)
    query = open_query(client, sid)
    answer_open(client, sid, rank=worst_first)
    second = answer_open(client, sid)
    assert undo(client, sid, second["last_query_id"]).status_code == 200
    reopened = undo(client, sid, query["id"])
    assert reopened.status_code == 200
    # The same query (policies, placement, everything) under an id never used before.
    assert reopened.json()["id"] == 5 and reopened.json()["last_query_id"] == 0
    same = {"id", "progress"}
    assert {k: v for k, v in reopened.json().items() if k not in same} == \
        {k: v for k, v in query.items() if k not in same}
    after = state_of(client, sid)
    assert [after[k] for k in ("/utility", "/best")] == [before[k] for k in ("/utility", "/best")]
    assert after["/history"]["entries"] == before["/history"]["entries"]
    # The undone query is closed for good; the reopened one takes another answer.
    stale = post_answer(client, sid, query["id"], oracle_ranking(query))
    assert stale.status_code == 409 and stale.json()["open_query_id"] == 5
    assert "no longer open" in stale.json()["detail"]
    answered = post_answer(client, sid, 5, oracle_ranking(query))
    assert answered.status_code == 200 and answered.json()["id"] == 6
    ids = [e["query_id"] for e in client.get(f"/api/sessions/{sid}/history").json()["entries"]]
    assert ids == [0, 5]


def test_a_retried_undo_drops_nothing_more(client):
    sid = make_session(client)["id"]
    for _ in range(3):
        last = answer_open(client, sid)
    first = undo(client, sid, last["last_query_id"])
    assert first.status_code == 200 and first.json()["n_answers"] == 2
    again = undo(client, sid, last["last_query_id"])
    assert again.status_code == 200 and again.json() == first.json()
    assert client.get(f"/api/sessions/{sid}").json()["n_answers"] == 2
    # Once something is answered since, the same undo is refused: it names the last.
    answer_open(client, sid)
    late = undo(client, sid, last["last_query_id"])
    assert late.status_code == 409
    assert late.json()["last_query_id"] == first.json()["id"]
    assert f"that of query {first.json()['id']}" in late.json()["detail"]
    assert client.get(f"/api/sessions/{sid}").json()["n_answers"] == 3


def test_undo_of_an_answer_that_is_not_the_last_is_a_conflict(client):
    sid = make_session(client)["id"]
    answer_open(client, sid)
    answer_open(client, sid)
    before = state_of(client, sid)
    response = undo(client, sid, 0)
    assert response.status_code == 409
    assert response.json()["last_query_id"] == 1 and response.json()["open_query_id"] == 2
    assert state_of(client, sid) == before


@pytest.mark.parametrize("body", [None, {}, {"query_id": 0, "all": True}, {"query_id": -1}])
def test_undo_names_its_query_or_is_refused(client, body):
    sid = make_session(client)["id"]
    answer_open(client, sid)
    before = state_of(client, sid)
    response = client.post(f"/api/sessions/{sid}/undo", json=body)
    assert response.status_code == 422
    assert state_of(client, sid) == before


def test_undo_without_answers_is_a_conflict(client):
    sid = make_session(client)["id"]
    response = undo(client, sid, 0)
    assert response.status_code == 409 and "no answer to undo" in response.json()["detail"]


@pytest.mark.parametrize("change, named", [
    ({"note": "on second thoughts"}, "note"),
    ({"source": "script"}, "source"),
    ({"note": "x", "source": "script"}, "note and source"),
])
def test_an_answer_retried_with_another_note_or_source_is_a_conflict(client, change, named):
    sid = make_session(client)["id"]
    query = open_query(client, sid)
    first = post_answer(client, sid, 0, oracle_ranking(query), note="as planned")
    assert first.status_code == 200
    before = state_of(client, sid)
    again = post_answer(client, sid, 0, oracle_ranking(query), **{"note": "as planned", **change})
    assert again.status_code == 409
    assert f"differs in its {named}" in again.json()["detail"]
    assert again.json()["open_query_id"] == 1
    assert state_of(client, sid) == before
    # Exactly the same: the first response, nothing stored twice.
    same = post_answer(client, sid, 0, oracle_ranking(query), note="as planned")
    assert same.status_code == 200 and same.json() == first.json()


def test_an_answer_to_a_query_the_emulated_expert_answered_is_a_conflict(client):
    sid = make_session(client)["id"]
    query = open_query(client, sid)
    assert client.post(f"/api/sessions/{sid}/auto", json={"n": 1}).status_code == 200
    # The oracle's own ranking, but from a script: it was not stored, so it is no 200.
    late = post_answer(client, sid, query["id"], oracle_ranking(query), source="script")
    assert late.status_code == 409 and late.json()["open_query_id"] == 1
    assert "source 'auto'" in late.json()["detail"]


def test_auto_answers_with_the_sessions_expert(client):
    sid = make_session(client, expert={"kind": "emulated",
                                       "noise": {"kind": "mistake", "epsilon": 0.3}})["id"]
    query = client.post(f"/api/sessions/{sid}/auto", json={"n": 5}).json()
    assert query["id"] == 5
    entries = client.get(f"/api/sessions/{sid}/history").json()["entries"]
    assert [e["source"] for e in entries] == ["auto"] * 5
    assert {e["expert"]["kind"] for e in entries} == {"mistake"}


def test_auto_on_a_human_session_uses_the_oracle_unless_told(client):
    sid = make_session(client)["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 2})
    client.post(f"/api/sessions/{sid}/auto",
                json={"n": 1, "noise": {"kind": "equal", "delta": 0.5}})
    entries = client.get(f"/api/sessions/{sid}/history").json()["entries"]
    assert [e["expert"] for e in entries] == [{"kind": "oracle"}] * 2 + \
        [{"kind": "equal", "delta": 0.5}]
    assert all(e["recommended_score"] is None for e in entries)  # a human session's
    assert all(e["best_score"] is None for e in entries)


def test_emulated_answers_are_a_pure_function_of_the_session(client):
    body = {"seed": 5, "expert": {"kind": "emulated", "noise": {"kind": "stochastic", "beta": 2}}}
    rankings = []
    for _ in range(2):
        sid = make_session(client, **body)["id"]
        for _ in range(3):  # in several requests: no random state is kept between them
            client.post(f"/api/sessions/{sid}/auto", json={"n": 2})
        rankings.append([e["ranking"] for e in
                         client.get(f"/api/sessions/{sid}/history").json()["entries"]])
    assert rankings[0] == rankings[1]


@pytest.mark.parametrize("body, names", [
    ({"n": 0}, "n"), ({"n": 201}, "n"), ({"n": 1, "noise": {"kind": "psychic"}}, "noise.kind"),
    ({"n": 1, "noise": {"kind": "oracle", "delta": 1}}, "delta"),
])
def test_bad_auto_request_changes_nothing(client, body, names):
    sid = make_session(client)["id"]
    before = state_of(client, sid)
    response = client.post(f"/api/sessions/{sid}/auto", json=body)
    assert response.status_code == 422 and names in response.json()["detail"]
    assert state_of(client, sid) == before


def test_contradictions_are_reported_as_conflicts(client):
    sid = make_session(client, query_mode="archive")["id"]
    post_answer(client, sid, 0, [[1], [0]])
    query = post_answer(client, sid, 1, [[0], [1], [2]]).json()  # 0 over 1, against answer 0
    assert query["conflicts"] == [[0, 1]]
    entries = client.get(f"/api/sessions/{sid}/history").json()["entries"]
    assert [e["conflicts"] for e in entries] == [[], [[0, 1]]]


def test_concurrent_answers_to_one_query_one_wins(client):
    sid = make_session(client)["id"]
    query = open_query(client, sid)
    rankings = [oracle_ranking(query), worst_first(query)]
    barrier = threading.Barrier(2)
    results = [None, None]

    def send(k):
        barrier.wait()
        results[k] = post_answer(client, sid, query["id"], rankings[k])

    threads = [threading.Thread(target=send, args=(k,)) for k in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(r.status_code for r in results) == [200, 409]
    winner = next(k for k in range(2) if results[k].status_code == 200)
    entries = client.get(f"/api/sessions/{sid}/history").json()["entries"]
    assert [e["ranking"] for e in entries] == [rankings[winner]]
