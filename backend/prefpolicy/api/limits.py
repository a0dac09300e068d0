"""Request bodies: a size limit checked before anything is parsed, and JSON only."""

from __future__ import annotations

import email.message
import json

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

BODY_METHODS = {"POST", "PUT", "PATCH"}


def is_json(content_type: str | None) -> bool:
    if not content_type:
        return False
    message = email.message.Message()
    message["content-type"] = content_type
    subtype = message.get_content_subtype()
    return message.get_content_maintype() == "application" and (
        subtype == "json" or subtype.endswith("+json"))


class BodyLimits:
    """ASGI middleware: 413 for a body over the limit, 415 for a body that is not JSON.

    The limit of a path may be raised in ``overrides`` (``{(method, path): bytes}``).
    A body sent without Content-Length is read up to the limit before the app
    sees any of it.
    """

    def __init__(self, app: ASGIApp, default: int, overrides: dict[tuple[str, str], int]):
        self.app = app
        self.default = default
        self.overrides = overrides

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in BODY_METHODS:
            await self.app(scope, receive, send)
            return
        limit = self.overrides.get((scope["method"], scope["path"].rstrip("/")), self.default)
        headers = Headers(scope=scope)
        declared = headers.get("content-length")
        chunked = "chunked" in headers.get("transfer-encoding", "").lower()
        if declared is not None:
            try:
                size = int(declared)
            except ValueError:
                await reply(send, 400, f"Content-Length {declared!r} is not a number")
                return
            if size > limit:
                await reply(send, 413, f"request body is {size} bytes; the limit is {limit}")
                return
        if (chunked or (declared is not None and int(declared) > 0)) and \
                not is_json(headers.get("content-type")):
            await reply(send, 415, "request bodies must be JSON (Content-Type: "
                         f"application/json), got {headers.get('content-type')!r}")
            return
        if declared is None and chunked:
            body, more = bytearray(), True
            while more:
                message = await receive()
                if message["type"] != "http.request":
                    await self.app(scope, receive, send)  # the client left; let the app see it
                    return
                body += message.get("body", b"")
                more = message.get("more_body", False)
                if len(body) > limit:
                    await reply(send, 413, f"request body exceeds the limit of {limit} bytes")
                    return
            receive = _replay(bytes(body), receive)
        await self.app(scope, receive, send)


def _replay(body: bytes, receive: Receive) -> Receive:
    sent = False

    async def replayed() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replayed


async def reply(send: Send, status: int, detail: str,
                headers: list[tuple[bytes, bytes]] | None = None) -> None:
    """A JSON error answered by a middleware, before the app has read the request.

    The connection is closed after it: the request's body may be left unread.
    """
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close"), *(headers or [])]})
    await send({"type": "http.response.body", "body": body})
