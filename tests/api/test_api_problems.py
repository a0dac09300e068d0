"""Refusals as RFC 9457 problem details: a stable type per kind of refusal, so that a
script tells two 409s apart by it, with the facts it may act on beside."""

import pytest

from factories import answer_open, make_session, worst_first

PROBLEM = "application/problem+json"


def _problem(response, status: int, kind: str) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == PROBLEM
    body = response.json()
    assert body["type"] == f"urn:prefpolicy:problem:{kind}" and body["status"] == status
    assert body["title"] and body["detail"]
    return body


def test_each_conflict_has_its_own_type_and_the_open_query(client):
    sid = make_session(client)["id"]
    query = client.get(f"/api/sessions/{sid}/query").json()
    nothing = client.post(f"/api/sessions/{sid}/undo", json={"query_id": query["id"]})
    assert _problem(nothing, 409, "nothing-to-undo")["open_query_id"] == query["id"]
    answer_open(client, sid)
    other = client.post(f"/api/sessions/{sid}/answers",
                        json={"query_id": query["id"], "ranking": worst_first(query)})
    assert _problem(other, 409, "answer-differs")["open_query_id"] == query["id"] + 1
    ahead = client.post(f"/api/sessions/{sid}/answers",
                        json={"query_id": query["id"] + 5, "ranking": worst_first(query)})
    _problem(ahead, 409, "query-not-open")
    answer_open(client, sid)
    early = client.post(f"/api/sessions/{sid}/undo", json={"query_id": query["id"]})
    assert _problem(early, 409, "undo-not-last")["last_query_id"] == query["id"] + 1


@pytest.mark.parametrize("request_, status, kind", [
    (("get", "/api/sessions/nope", None), 404, "not-found"),
    (("post", "/api/sessions", {"name": "x", "method": "nope"}), 422, "invalid-body"),
    (("get", "/api/nowhere", None), 404, "not-found"),
    (("delete", "/api/sessions", None), 405, "method-not-allowed"),
])
def test_every_refusal_is_a_problem_document(client, request_, status, kind):
    method, path, body = request_
    response = getattr(client, method)(path, **({"json": body} if body else {}))
    _problem(response, status, kind)


def test_refusals_before_the_app_are_problems_too(client):
    text = client.post("/api/sessions", content=b"name=x",
                       headers={"content-type": "text/plain"})
    _problem(text, 415, "unsupported-media-type")
    client.headers.pop("Authorization")
    _problem(client.get("/api/sessions"), 401, "unauthorized")
