"""The benchmark's own HTTP clients: many at once on one event loop, each an
aiohttp session on one keep-alive connection.

The load of ``prefpolicy bench`` runs on the server's machine, so what its
clients spend on a request is taken from the server.  httpx clients in threads
spent about 14 ms of CPU on each answer under 20 at once (a third of the two
cores).  Under the bench's default load (20 clients × 20 answers, ppl pair
mode, SQLite), aiohttp's client (3.14) spent 0.85–0.88 ms of CPU a request
against 0.50–0.51 ms for the hand-written HTTP/1.1 client used before, while
the server spent 11.0–11.6 ms a request; the throughput was the same within
the noise (aiohttp's over the hand-written client's: 1.03 and 1.02 with one
worker, 0.99 and 1.00 with two).  So a well-kept client serves.

Each client has a connector of one connection (``limit=1``), kept alive: a
client's requests stay on one connection, hence on one server process and its
learner cache.  A shared connector sent 5–12% of a client's requests on
another connection, which may reach the other process.  Bodies are JSON,
written and read with orjson.  The time a request may take is bounded by the
caller (the bench wraps each one in ``asyncio.wait_for``).
"""

from __future__ import annotations

import aiohttp
import orjson

_JSON = {"Content-Type": "application/json"}


class HTTPError(Exception):
    """The server broke the connection or answered what is not HTTP."""


class Response:
    __slots__ = ("status", "body")

    def __init__(self, status: int, body: bytes):
        self.status, self.body = status, body

    def json(self):
        return orjson.loads(self.body)


class Connection:
    """One client's connection to ``host:port``, opened on first use and after a close."""

    def __init__(self, host: str, port: int, headers: dict[str, str] | None = None):
        self.host, self.port = host, port
        self._base = f"http://{host}:{port}"
        self._headers = dict(headers or {})
        self._session: aiohttp.ClientSession | None = None

    def _open(self) -> aiohttp.ClientSession:
        # Created here, in the running loop, not in __init__.
        if self._session is None or self._session.closed:
            self._session = aiohttp.ClientSession(
                base_url=self._base, headers=self._headers,
                connector=aiohttp.TCPConnector(limit=1),
                timeout=aiohttp.ClientTimeout(total=None))
        return self._session

    async def request(self, method: str, path: str, json=None) -> Response:
        session = self._open()
        try:
            if json is None:
                answer = session.request(method, path)
            else:
                answer = session.request(method, path, data=orjson.dumps(json), headers=_JSON)
            async with answer as response:
                return Response(response.status, await response.read())
        except aiohttp.ClientError as exc:
            raise HTTPError(f"{method} {path}: {exc!r}") from exc

    async def close(self) -> None:
        session, self._session = self._session, None
        if session is not None:
            await session.close()
