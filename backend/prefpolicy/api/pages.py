"""Pages of the lists (a user's sessions, a session's history, a user's tokens): ``limit``
items from an opaque ``cursor``, and where the next page is, as ``next`` in the body and
an RFC 8288 ``Link: <…>; rel="next"`` header.

A cursor names the last item of the page before (its key in the list's order: a
session's creation time and id, an answer's seq, a token's id), never a count, so a page
stays right while items are added before it.  It is the list's name and that key as
base64url JSON; a script passes it back as it is.

Under the alias ``/api`` (:mod:`.paths`) a list asked with neither ``limit`` nor
``cursor`` is the whole list, as before the pages, and a list that was a JSON array stays
one (its next page in the ``Link`` header only); under ``/api/v1`` every list is paged.
"""

from __future__ import annotations

import base64
import binascii
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated, Any, TypeVar
from urllib.parse import urlencode

from fastapi import Query, Request
from fastapi.responses import JSONResponse

from ..service.errors import Invalid
from .paths import ALIAS, API

DEFAULT_LIMIT = 50
MAX_LIMIT = 200
MAX_CURSOR = 512  # characters: a cursor the API gives out is under 100
MAX_KEY = 2**31 - 1  # the largest seq or id a cursor may name (the columns' integers)

T = TypeVar("T")

LimitQuery = Annotated[int | None, Query(
    ge=1, le=MAX_LIMIT,
    description=f"Items on the page: 1 to {MAX_LIMIT}, default {DEFAULT_LIMIT} (under the "
                f"alias /api, without limit or cursor: the whole list).")]
CursorQuery = Annotated[str | None, Query(
    min_length=1, max_length=MAX_CURSOR,
    description="Where the page starts: the cursor of the `next` link of the page before "
                "(opaque; absent: the first page).")]


async def via_alias(request: Request) -> None:
    """Marks a request that came in under the alias ``/api`` (a dependency of the alias's
    routes only, run before the route's own)."""
    request.state.api_alias = True


@dataclass(frozen=True)
class Page:
    """What a list route was asked: ``limit`` items (None: the whole list) after the
    ``after`` key (None: from the first), under the alias or not."""

    name: str
    limit: int | None
    after: tuple[Any, ...] | None
    alias: bool

    def fetch(self) -> int | None:
        """How many items to read: one more than the page, to know whether another
        follows (None: all of them)."""
        return None if self.limit is None else self.limit + 1

    def cut(self, items: Sequence[T], key: Callable[[T], tuple[Any, ...]],
            path: str) -> tuple[list[T], str | None]:
        """The page of ``items`` (as :meth:`fetch` read them) and the address of the next
        page (None on the last), ``path`` under the prefix the request came by."""
        if self.limit is None or len(items) <= self.limit:
            return list(items), None
        page = list(items[: self.limit])
        query = urlencode({"limit": self.limit, "cursor": encode(self.name, key(page[-1]))})
        return page, f"{ALIAS if self.alias else API}{path}?{query}"


def encode(name: str, key: tuple[Any, ...]) -> str:
    """The cursor of the item whose key in list ``name`` is ``key``."""
    values = [value.isoformat() if isinstance(value, datetime) else value for value in key]
    text = json.dumps([name, *values], separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(text).rstrip(b"=").decode()


def decode(name: str, cursor: str, read: Callable[[list[Any]], tuple[Any, ...]]
           ) -> tuple[Any, ...]:
    """The key a cursor of list ``name`` names, read by ``read`` from its values; a 422
    naming the cursor for anything that is not one."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        values = json.loads(raw)
        if not isinstance(values, list) or not values or values[0] != name:
            raise ValueError("another list's cursor")
        return read(values[1:])
    except (binascii.Error, ValueError, TypeError, IndexError, OverflowError) as exc:
        raise Invalid(f"cursor: {cursor[:40]!r} is not a cursor of this list; pass "
                      f"the cursor of a `next` link as it is", problem="invalid-cursor",
                      parameter="cursor") from exc


def paged(name: str, read: Callable[[list[Any]], tuple[Any, ...]]
          ) -> Callable[..., Any]:
    """The dependency that reads a list's ``limit`` and ``cursor`` (list ``name``, whose
    cursors' keys ``read`` checks)."""

    async def page(request: Request, limit: LimitQuery = None,
                   cursor: CursorQuery = None) -> Page:
        alias = getattr(request.state, "api_alias", False)
        after = None if cursor is None else decode(name, cursor, read)
        if limit is None and (cursor is not None or not alias):
            limit = DEFAULT_LIMIT
        return Page(name, limit, after, alias)

    return page


def session_key(values: list[Any]) -> tuple[datetime, str]:
    """A sessions cursor's key: the creation time (with its zone) and the id."""
    created, sid = values
    at = datetime.fromisoformat(created)
    if at.tzinfo is None or not isinstance(sid, str):
        raise ValueError("not a session's key")
    return at.astimezone(UTC), sid  # out of range in UTC: OverflowError, a bad cursor


def seq_key(values: list[Any]) -> tuple[int]:
    """A cursor's key that is one count (an answer's seq, a token's id)."""
    (value,) = values
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MAX_KEY:
        raise ValueError("not a position")
    return (value,)


def link_header(next_url: str | None) -> dict[str, str]:
    """The ``Link`` header of a page (none on the last)."""
    return {} if next_url is None else {"Link": f'<{next_url}>; rel="next"'}


def page_response(content: Any, next_url: str | None) -> JSONResponse:
    """A page's response: ``content`` (JSON-ready) with its ``Link`` header."""
    return JSONResponse(content, headers=link_header(next_url))


LINK = {"Link": {"description": 'RFC 8288: `<URL>; rel="next"`, the next page (absent on '
                                "the last).", "schema": {"type": "string"}}}
