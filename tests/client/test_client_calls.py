"""prefpolicy.client.calls: what is sent again, and when, against a real server behind a
transport that loses a response or answers 503: a retried answer, undo or create stores
once; auto, which is not idempotent, is not sent again; a 503 is waited out, up to the
attempts allowed."""

from __future__ import annotations

import httpx
import pytest

from client_support import SMALL, DropAfterSending, Unavailable, by_score
from prefpolicy.client import Client, Query, Retry, ServerError
from prefpolicy.client.calls import base_url, ranking_levels

QUICK = Retry(attempts=4, backoff=0.01, max_backoff=0.05)


def _posting(suffix: str):
    return lambda request: request.method == "POST" and request.url.path.endswith(suffix)


@pytest.mark.parametrize("error", [httpx.ReadError, httpx.ConnectError])
def test_a_retried_answer_after_a_dropped_connection_is_stored_once(server, token, error):
    transport = DropAfterSending(_posting("/answers"), error)
    with Client(server.url, token, retry=QUICK, transport=transport) as pp:
        s = pp.sessions.create(**SMALL)
        q = s.ask()
        nxt = s.tell(q, by_score(q.policies))
        assert transport.dropped == 1 and isinstance(nxt, Query) and nxt.id == q.id + 1
        assert s.refresh().n_answers == 1 and len(s.history()) == 1
        assert s.ask() == nxt


def test_a_retried_undo_and_create_change_things_once(server, token):
    undo = DropAfterSending(_posting("/undo"))
    with Client(server.url, token, retry=QUICK, transport=undo) as pp:
        s = pp.sessions.create(**SMALL)
        s.auto(2)
        assert s.undo().n_answers == 1 and undo.dropped == 1
        assert s.refresh().n_answers == 1
    create = DropAfterSending(_posting("/sessions"))
    with Client(server.url, token, retry=QUICK, transport=create) as pp:
        before = len(list(pp.sessions.list()))
        made = pp.sessions.create(**SMALL)  # its Idempotency-Key makes the retry the same
        assert create.dropped == 1
        listed = [x.id for x in pp.sessions.list()]
        assert len(listed) == before + 1 and made.id in listed


def test_auto_is_not_sent_again_once_it_may_have_reached_the_server(server, token):
    transport = DropAfterSending(_posting("/auto"))
    with Client(server.url, token, retry=QUICK, transport=transport) as pp:
        s = pp.sessions.create(**SMALL)
        with pytest.raises(httpx.ReadError):
            s.auto(2)
        assert s.refresh().n_answers == 2  # given once, by the one request sent


def test_auto_is_sent_again_when_it_never_reached_the_server(server, token):
    # A refused connection: nothing was sent, so anything may be sent again.
    class RefuseOnce(httpx.HTTPTransport):
        refused = 0

        def handle_request(self, request):
            if not self.refused:
                self.refused += 1
                raise httpx.ConnectError("connection refused", request=request)
            return super().handle_request(request)

    transport = RefuseOnce()
    with Client(server.url, token, retry=QUICK, transport=transport) as pp:
        assert pp.health().status == "ok" and transport.refused == 1


def test_a_503_is_waited_out_and_the_last_one_raises(server, token):
    with Client(server.url, token, retry=QUICK, transport=Unavailable(2, "0")) as pp:
        assert pp.health().status == "ok"
    with Client(server.url, token, retry=QUICK, transport=Unavailable(10)) as pp:
        with pytest.raises(ServerError) as caught:
            pp.health()
    assert caught.value.status == 503 and caught.value.detail == "restarting"
    with Client(server.url, token, retry=Retry(attempts=1), transport=Unavailable(1)) as pp:
        with pytest.raises(ServerError):
            pp.health()


def test_the_backoff_doubles_within_its_bound_and_heeds_retry_after():
    rule = Retry(attempts=6, backoff=0.5, max_backoff=3.0, jitter=False)
    assert [rule.delay(k) for k in range(1, 6)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    assert rule.delay(1, "2") == 2.0 and rule.delay(1, "60") == 3.0
    assert rule.delay(1, "soon") == 0.5
    jittered = Retry(backoff=1.0, max_backoff=1.0)
    assert all(0.5 <= jittered.delay(1) <= 1.0 for _ in range(50))
    for bad in ({"attempts": 0}, {"attempts": 101}, {"backoff": -1},
                {"backoff": 5, "max_backoff": 1}):
        with pytest.raises(ValueError):
            Retry(**bad)


def test_rankings_and_addresses():
    assert ranking_levels([3, [1, 2], (0,)]) == [[3], [1, 2], [0]]
    assert base_url("http://h:1/api/v1/") == base_url("http://h:1/api") == "http://h:1"
    assert base_url("http://h:1/prefix") == "http://h:1/prefix"
