"""Idempotency keys: a request sent again with the same ``Idempotency-Key`` gets the
first response, and does its work once.

As Stripe's keys: a key names one request of one user to one route for
:data:`KEY_LIFETIME`.  The same key with the same body returns the stored response
(status, body and headers); with another body it is refused, since it cannot be a
retry.  While the first request is still under way, a second one with its key is a
Conflict rather than a second piece of work.  A request that was refused stores
nothing: fixing the body and sending it again with the same key is a new attempt.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Mapping
from datetime import timedelta

from ..store import Database
from ..store.models import utcnow
from .errors import Conflict, Invalid

KEY_LIFETIME = timedelta(hours=24)
MAX_KEY = 255
_KEY = re.compile(r"[\x21-\x7e]{1,%d}" % MAX_KEY)  # visible ASCII, as a header carries it

# Set on a response that is a stored one, given again.
REPLAYED = "Idempotent-Replayed"
# (status code, JSON body, headers): what a route answered.
Reply = tuple[int, object, dict]


def digest(body: object) -> str:
    """The SHA-256 of a request body's canonical JSON: equal bodies, equal digests."""
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode()).hexdigest()


def check_key(key: str) -> str:
    if not _KEY.fullmatch(key):
        raise Invalid(f"Idempotency-Key: 1 to {MAX_KEY} visible ASCII characters, "
                      f"got {len(key)} characters")
    return key


def once(db: Database, user: str, route: str, key: str | None, body: Mapping,
         run: Callable[[], Reply]) -> Reply:
    """``run()``'s reply, or, for a key seen with this body before, the first reply."""
    if key is None:
        return run()
    check_key(key)
    mine = digest(body)
    now = utcnow()
    with db.write() as repo:
        repo.prune_idempotency_keys(now - KEY_LIFETIME)
        user_id = repo.ensure_user(user)
        row = repo.idempotency_key(user_id, route, key)
        row_id = None if row else repo.claim_idempotency_key(user_id, route, key, mine, now)
        if row_id is None:
            row = row or repo.idempotency_key(user_id, route, key)
            assert row is not None  # claimed by another request, so it is there
            if row.digest != mine:
                raise Invalid(f"Idempotency-Key {key!r} was sent with another body in the "
                              f"last {KEY_LIFETIME.total_seconds() / 3600:.0f} hours; a "
                              f"retry sends the same body, a new request a new key")
            if row.status_code == 0:
                raise Conflict(f"a request with Idempotency-Key {key!r} is still under way; "
                               f"send it again in a moment for its response",
                               problem="request-under-way")
            return (row.status_code, row.response["body"],
                    {**row.response["headers"], REPLAYED: "true"})
    try:
        status, content, headers = run()
    except BaseException:
        with db.write() as repo:
            repo.delete_idempotency_key(row_id)
        raise
    with db.write() as repo:
        repo.keep_response(row_id, status, {"body": content, "headers": dict(headers)})
    return status, content, headers
