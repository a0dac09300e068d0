"""prefpolicy.client.errors against a real server: each refusal raises its class, with the
problem document's type, title, status, detail and the facts beside (open_query_id, …)."""

from __future__ import annotations

import json

import pytest

from client_support import SMALL, by_score
from prefpolicy.client import (
    Client,
    Conflict,
    Forbidden,
    Invalid,
    NotFound,
    PrefpolicyError,
    RateLimited,
    TooLarge,
    Unauthorized,
)

PREFIX = "urn:prefpolicy:problem:"


def _is_problem(error: PrefpolicyError, status: int, kind: str) -> None:
    assert error.status == status and error.type == PREFIX + kind and error.kind == kind
    assert error.title and error.detail and str(error).startswith(str(status))
    assert error.response is not None and error.response.status_code == status


def test_404_not_found(pp):
    with pytest.raises(NotFound) as caught:
        pp.sessions.get("0123456789abcdef")
    _is_problem(caught.value, 404, "not-found")
    assert "0123456789abcdef" in caught.value.detail


def test_409_conflicts_carry_the_open_query(pp):
    s = pp.sessions.create(**SMALL)
    q = s.ask()
    s.tell(q, by_score(q.policies))
    with pytest.raises(Conflict) as differs:
        s.tell(q, by_score(q.policies)[::-1])  # another answer to an answered query
    _is_problem(differs.value, 409, "answer-differs")
    assert differs.value.open_query_id == q.id + 1
    with pytest.raises(Conflict) as ahead:
        s.tell(q.id + 7, by_score(q.policies))
    _is_problem(ahead.value, 409, "query-not-open")
    assert ahead.value.open_query_id == q.id + 1 and ahead.value.extra["open_query_id"] == q.id + 1
    with pytest.raises(Conflict) as not_last:
        s.undo(q.id + 1)  # the open query: not answered
    assert not_last.value.last_query_id == q.id
    assert not_last.value.no_such_fact is None


def test_422_invalid_body_ranking_and_parameter(pp):
    with pytest.raises(Invalid) as body:
        pp.sessions.create(method="nope")
    _is_problem(body.value, 422, "invalid-body")
    assert body.value.errors[0]["loc"][:2] == ["body", "method"]
    s = pp.sessions.create(**SMALL)
    q = s.ask()
    with pytest.raises(Invalid) as ranking:
        s.tell(q, [q.policies[0]])  # a shown policy left out
    _is_problem(ranking.value, 422, "invalid")
    with pytest.raises(Invalid) as limit:
        next(iter(pp.sessions.list(limit=500)))
    _is_problem(limit.value, 422, "invalid-parameter")
    assert "limit" in limit.value.detail
    with pytest.raises(Invalid) as cursor:
        pp.request("GET", "/sessions", params={"cursor": "nonsense"})
    _is_problem(cursor.value, 422, "invalid-cursor")
    assert cursor.value.parameter == "cursor"


def test_422_an_export_that_does_not_reproduce(pp):
    s = pp.sessions.create(**SMALL)
    s.auto(2)
    doc = s.export()
    doc["answers"][1]["ranking"] = doc["answers"][1]["ranking"][::-1]
    with pytest.raises(Invalid) as caught:
        pp.sessions.import_(doc)
    assert "does not reproduce" in caught.value.detail


def test_413_an_import_over_its_answers(pp):
    answers = ",".join(['{"query_id": 0}'] * 10_001)
    text = '{"format": "prefpolicy-session", "version": 1, "answers": [%s]}' % answers
    with pytest.raises(TooLarge) as caught:
        pp.sessions.import_(text)
    _is_problem(caught.value, 413, "too-large")
    assert "10,000" in caught.value.detail


def test_429_too_many_failed_sign_ins(pp):
    wrong = {"name": "nobody-here", "password": "not the password at all"}
    for _ in range(5):
        with pytest.raises(Unauthorized):
            pp.request("POST", "/auth/login", json=wrong)
    with pytest.raises(RateLimited) as caught:
        pp.request("POST", "/auth/login", json=wrong)
    _is_problem(caught.value, 429, "rate-limited")
    assert caught.value.retry_after is not None and caught.value.retry_after > 0


def test_401_a_bad_token(server):
    with Client(server.url, "ppa_" + "x" * 43) as pp:
        assert pp.health().status == "ok"  # open
        with pytest.raises(Unauthorized) as caught:
            pp.sessions.create(**SMALL)
    _is_problem(caught.value, 401, "unauthorized")
    assert caught.value.response.headers["www-authenticate"] == "Bearer"


def test_403_a_write_from_another_site(server, token):
    with Client(server.url, token, headers={"Origin": "https://elsewhere.example"}) as pp:
        with pytest.raises(Forbidden) as caught:
            pp.sessions.create(**SMALL)
    _is_problem(caught.value, 403, "forbidden")


def test_every_error_is_a_prefpolicy_error_and_reads_a_body_that_is_not_a_problem():
    import httpx

    from prefpolicy.client.errors import ServerError, error_of

    for kind in (NotFound, Conflict, Invalid, TooLarge, RateLimited, Unauthorized, Forbidden,
                 ServerError):
        assert issubclass(kind, PrefpolicyError)
    plain = error_of(httpx.Response(502, text="bad gateway"))
    assert isinstance(plain, ServerError) and plain.status == 502 and plain.detail == "bad gateway"
    odd = error_of(httpx.Response(418, content=json.dumps({"x": 1}).encode()))
    assert type(odd) is PrefpolicyError and odd.status == 418
