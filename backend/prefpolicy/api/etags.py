"""ETags: every ``GET`` of the API answered in one piece (a session, its open query, its
history, a policy, the best, J_t, a job, the lists) carries a strong ``ETag``, the hash
of its body, and a ``GET`` with ``If-None-Match`` naming it is answered ``304 Not
Modified`` with no body: a script that polls an open query sends a few bytes until the
query changes.  Streamed answers (the exports) go through untouched.
"""

from __future__ import annotations

import hashlib

from starlette.datastructures import Headers, MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send


def etag(body: bytes) -> str:
    """The ETag of a body: a quoted hash of its bytes."""
    return '"' + hashlib.blake2b(body, digest_size=16).hexdigest() + '"'


def _matches(if_none_match: str, tag: str) -> bool:
    """Whether an ``If-None-Match`` header names ``tag`` (weakly compared, as RFC 9110
    asks of it, or ``*``)."""
    wanted = {t.strip().removeprefix("W/") for t in if_none_match.split(",")}
    return "*" in wanted or tag in wanted


class ETags:
    """ASGI middleware: an ``ETag`` on each ``GET /api/…`` answered 200 in one body, and
    304 for a request whose ``If-None-Match`` names it."""

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "GET" \
                or not scope["path"].startswith("/api/"):
            await self.app(scope, receive, send)
            return
        asked = Headers(scope=scope).get("if-none-match")
        start: Message | None = None

        async def tagged(message: Message) -> None:
            nonlocal start
            if message["type"] == "http.response.start":
                if message["status"] != 200:
                    await send(message)
                    return
                start = message  # held until the body says whether it comes whole
                return
            if start is None:  # not a 200, or already sent on
                await send(message)
                return
            held, start = start, None
            if message.get("more_body", False):  # streamed: as it is
                await send(held)
                await send(message)
                return
            body = message.get("body", b"")
            tag = etag(body)
            headers = MutableHeaders(raw=list(held["headers"]))
            headers["ETag"] = tag
            if asked is not None and _matches(asked, tag):
                for name in ("content-length", "content-type"):
                    del headers[name]
                await send({**held, "status": 304, "headers": headers.raw})
                await send({"type": "http.response.body", "body": b""})
                return
            await send({**held, "headers": headers.raw})
            await send(message)

        await self.app(scope, receive, tagged)
