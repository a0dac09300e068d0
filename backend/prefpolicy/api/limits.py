"""Request bodies: a size and a shape limit checked before anything is parsed, and JSON only.

The shape limit (nesting depth and number of values) is read off the raw bytes with no
recursion, so that no recursive code of the parser, pydantic or ours ever sees a body
nested deeper than any real request is: a few hundred levels of ``[[[…]]]`` would
otherwise reach Python's recursion limit somewhere and answer 500.
"""

from __future__ import annotations

import email.message
import json
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .problems import MEDIA_TYPE, document

BODY_METHODS = {"POST", "PUT", "PATCH"}
# A creation's cohort.patients[k] nests 4 levels deep, an export's
# session.config.cohort.patients[k] 6.  Thirty-two leaves room for what later versions add.
MAX_DEPTH = 32
# Values (array items and object members) of one body: an ordinary request holds at most
# a few thousand (a cohort of 64 patients, a ranking of 1000 ids).  A route may have its
# own limit, a limit of its size (an import's: service/exchange.py).
MAX_VALUES = 100_000

# A JSON string, escapes included: brackets and commas inside one are text.
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"')
_OPEN = np.zeros(256, dtype=np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1
_NOT_STRUCTURE = bytes(b for b in range(256) if b not in b"[]{},")


@dataclass(frozen=True)
class Shape:
    """How deep a JSON text nests and about how many values it holds."""

    depth: int
    values: int


def json_shape(body: bytes) -> Shape:
    """The nesting depth and the number of values (an upper bound: commas plus
    containers plus one) of the JSON text ``body``, without parsing it.

    Exact for valid JSON; for text that is not, a bound that the parser then refuses
    anyway.  Linear in the size, in C loops (regex, translate, numpy): 4 to 17 ms a MiB
    as measured, more for a text of many short strings.
    """
    structure = _STRING.sub(b"", body).translate(None, _NOT_STRUCTURE)
    commas = structure.count(b",")
    brackets = np.frombuffer(structure.replace(b",", b""), dtype=np.uint8)
    if brackets.size == 0:
        return Shape(0, commas + 1)
    steps = _OPEN[brackets]
    depth = int(np.cumsum(steps, dtype=np.int64).max())
    return Shape(max(depth, 0), commas + int((steps > 0).sum()) + 1)


def shape_error(body: bytes, max_values: int, too_many: int = 422) -> tuple[int, str] | None:
    """The status and reason ``body`` is refused for its shape, or None: 422 for a
    body nested too deep, ``too_many`` for one of too many values."""
    shape = json_shape(body)
    if shape.depth > MAX_DEPTH:
        return 422, (f"the request body nests {shape.depth} levels deep; the limit is "
                     f"{MAX_DEPTH}")
    if shape.values > max_values:
        return too_many, (f"the request body holds about {shape.values:,} values; the limit "
                          f"is {max_values:,}")
    return None


def is_json(content_type: str | None) -> bool:
    if not content_type:
        return False
    message = email.message.Message()
    message["content-type"] = content_type
    subtype = message.get_content_subtype()
    return message.get_content_maintype() == "application" and (
        subtype == "json" or subtype.endswith("+json"))


class BodyLimits:
    """ASGI middleware: 413 for a body over the size limit, 415 for a body that is not
    JSON, 422 for JSON nested deeper than :data:`MAX_DEPTH` or holding more values than
    :data:`MAX_VALUES`.

    The size limit of a path may be raised in ``overrides`` (``{(method, path): bytes}``),
    and its number of values in ``values`` (``{(method, path): count}``: a limit of its
    size, 413 beyond it); ``prechecks`` (``{(method, path): check}``) reads a path's raw
    body first, ``check(body)`` giving the limit of its size it is over (413) or None.
    The body is read whole, up to the limit, before the app sees any of it.
    """

    def __init__(self, app: ASGIApp, default: int, overrides: dict[tuple[str, str], int],
                 values: dict[tuple[str, str], int] | None = None,
                 prechecks: dict[tuple[str, str], Callable[[bytes], str | None]] | None = None):
        self.app = app
        self.default = default
        self.overrides = overrides
        self.values = values or {}
        self.prechecks = prechecks or {}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in BODY_METHODS:
            await self.app(scope, receive, send)
            return
        route = (scope["method"], scope["path"].rstrip("/"))
        limit = self.overrides.get(route, self.default)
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
        if not chunked and (declared is None or int(declared) == 0):
            await self.app(scope, receive, send)
            return
        if not is_json(headers.get("content-type")):
            await reply(send, 415, "request bodies must be JSON (Content-Type: "
                         f"application/json), got {headers.get('content-type')!r}")
            return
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
        body = bytes(body)
        precheck = self.prechecks.get(route)
        problem = precheck(body) if precheck is not None else None
        if problem is not None:
            await reply(send, 413, problem)
            return
        refusal = shape_error(body, self.values.get(route, MAX_VALUES),
                              413 if route in self.values else 422)
        if refusal is not None:
            await reply(send, *refusal)
            return
        await self.app(scope, _replay(body, receive), send)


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
    """A refusal answered by a middleware (problem details, :mod:`.problems`), before the
    app has read the request.

    The connection is closed after it: the request's body may be left unread.
    """
    body = json.dumps(document(status, detail)).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", MEDIA_TYPE.encode()),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close"), *(headers or [])]})
    await send({"type": "http.response.body", "body": body})
