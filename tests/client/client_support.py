"""What the client's tests share beside their fixtures (conftest.py)."""

from __future__ import annotations

import httpx

from factories import FAST

# The learner's budget and the session's length: a few fast answers to done.
SMALL = {"seed": 3, "settings": dict(FAST), "planned_answers": 3}


def by_score(policies):
    """Best first: the lower a treatment's score (max of tumor and toxicity), the better."""
    return sorted(policies, key=lambda p: (p.outcome.score, p.id))


class DropAfterSending(httpx.BaseTransport):
    """A transport that loses the response of the first request ``matches(request)``
    accepts: the request reaches the server and is answered, and the client sees
    ``error`` instead of the answer (a connection dropped on the way back)."""

    def __init__(self, matches, error: type[httpx.TransportError] = httpx.ReadError):
        self.inner = httpx.HTTPTransport()
        self.matches, self.error, self.dropped = matches, error, 0

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        response = self.inner.handle_request(request)
        if not self.dropped and self.matches(request):
            response.read()
            response.close()
            self.dropped += 1
            raise self.error("connection dropped after the request was sent", request=request)
        return response

    def close(self) -> None:
        self.inner.close()


class AsyncDropAfterSending(httpx.AsyncBaseTransport):
    """:class:`DropAfterSending` for the async client."""

    def __init__(self, matches, error: type[httpx.TransportError] = httpx.ReadError):
        self.inner = httpx.AsyncHTTPTransport()
        self.matches, self.error, self.dropped = matches, error, 0

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        response = await self.inner.handle_async_request(request)
        if not self.dropped and self.matches(request):
            await response.aread()
            await response.aclose()
            self.dropped += 1
            raise self.error("connection dropped after the request was sent", request=request)
        return response

    async def aclose(self) -> None:
        await self.inner.aclose()


class Unavailable(httpx.BaseTransport):
    """A transport in front of the server that answers 503 (as a proxy whose server is
    restarting does) to the first ``times`` requests, and passes the rest on."""

    def __init__(self, times: int, retry_after: str | None = None):
        self.inner = httpx.HTTPTransport()
        self.times, self.retry_after, self.refused = times, retry_after, 0

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        if self.refused < self.times:
            self.refused += 1
            headers = {"Retry-After": self.retry_after} if self.retry_after else {}
            return httpx.Response(503, headers=headers, text="restarting", request=request)
        return self.inner.handle_request(request)

    def close(self) -> None:
        self.inner.close()
