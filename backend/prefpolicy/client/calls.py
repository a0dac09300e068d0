"""What the two clients share: the requests of each operation (:class:`Call`, built here
and sent by :class:`~prefpolicy.client.Client` or
:class:`~prefpolicy.client.AsyncClient`), the retry rule (:class:`Retry`) and how long
to wait between polls of a job.

Which requests are sent again after a failure that may have reached the server (a
connection dropped while the answer was on its way) is the service's retry rules
(docs/service.md): an answer and an undo name their query and are idempotent; a create
and an import carry an ``Idempotency-Key`` that makes a retry return the first
response; every ``GET``, a ``DELETE`` and a replay change nothing twice.  Only ``auto``
is not (it would answer ``n`` more queries): it is sent again only after a failure to
connect, which no request survives to reach the server.
"""

from __future__ import annotations

import random
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from email.utils import parsedate_to_datetime
from typing import Any, Literal
from urllib.parse import quote

import httpx

from .responses import Query, ShownPolicyOut

API = "/api/v1"
# Failures in which the request never reached the server: safe to retry whatever it is.
NOT_SENT = (httpx.ConnectError, httpx.ConnectTimeout, httpx.PoolTimeout)
RETRIED_STATUS = 503

Policy = int | ShownPolicyOut
Ranking = Sequence[Policy | Sequence[Policy]]


@dataclass(frozen=True)
class Retry:
    """How a request is sent again after a connection error or a 503: at most
    ``attempts`` sends in all (1: never again), the k-th retry after ``backoff`` × 2^(k−1)
    seconds, at most ``max_backoff`` (or the 503's ``Retry-After``, within the same
    bound), each wait drawn in its upper half when ``jitter`` (so that clients retrying
    together spread out)."""

    attempts: int = 5
    backoff: float = 0.25
    max_backoff: float = 8.0
    jitter: bool = True

    def __post_init__(self) -> None:
        if not 1 <= self.attempts <= 100:
            raise ValueError(f"attempts must be in [1, 100], got {self.attempts}")
        if not 0 <= self.backoff <= self.max_backoff <= 3600:
            raise ValueError("need 0 <= backoff <= max_backoff <= 3600 seconds, got "
                             f"{self.backoff} and {self.max_backoff}")

    def delay(self, retry: int, retry_after: str | None = None) -> float:
        """Seconds to wait before retry number ``retry`` (1, 2, …)."""
        wait = self.backoff * 2 ** (retry - 1)
        asked = _seconds(retry_after)
        if asked is not None:
            wait = max(wait, asked)
        wait = min(wait, self.max_backoff)
        return wait * random.uniform(0.5, 1.0) if self.jitter else wait


def _seconds(retry_after: str | None) -> float | None:
    """A ``Retry-After`` header in seconds (a number or an HTTP date), or None."""
    if not retry_after:
        return None
    try:
        return max(0.0, float(retry_after))
    except ValueError:
        pass
    try:
        from datetime import UTC, datetime

        return max(0.0, (parsedate_to_datetime(retry_after) - datetime.now(UTC)).total_seconds())
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class Call:
    """One request: ``path`` under ``/api/v1`` (or an address the server gave, which
    starts with ``/api/``), and whether it may be sent again after a failure that may
    have reached the server (``safe``)."""

    method: str
    path: str
    json: Any = None
    content: bytes | None = None
    params: Mapping[str, Any] | None = None
    headers: Mapping[str, str] = field(default_factory=dict)
    safe: bool = True

    @property
    def url(self) -> str:
        return self.path if self.path.startswith("/api/") else API + self.path

    def may_retry(self, error: httpx.TransportError) -> bool:
        """Whether the request may be sent again after ``error``."""
        return self.safe or isinstance(error, NOT_SENT)


def base_url(url: str) -> str:
    """The server's address, without the API's prefix if it was given with it."""
    url = url.rstrip("/")
    for prefix in (API, "/api"):
        if url.endswith(prefix):
            return url[: -len(prefix)]
    return url


def poll_delay(poll: int) -> float:
    """Seconds between the polls of a job: 0.2 s, growing to 2 s."""
    return min(2.0, 0.2 * 1.5 ** poll)


def idempotency_key() -> dict[str, str]:
    """A new ``Idempotency-Key`` header: one per call, the same for its retries."""
    return {"Idempotency-Key": f"prefpolicy-client-{uuid.uuid4().hex}"}


def _id(policy: Policy) -> int:
    return policy.id if isinstance(policy, ShownPolicyOut) else int(policy)


def ranking_levels(ranking: Ranking) -> list[list[int]]:
    """A ranking as the API takes it: levels, best first, each a list of tied ids.  An
    item of ``ranking`` is a policy (its id or the shown policy itself), a level of one,
    or a sequence of tied ones."""
    levels = []
    for item in ranking:
        if isinstance(item, int | ShownPolicyOut):
            levels.append([_id(item)])
        else:
            levels.append([_id(policy) for policy in item])
    return levels


def query_id(query: Query | int) -> int:
    return query.id if isinstance(query, Query) else int(query)


# ------------------------------------------------------------------ the operations
def create_session(name: str, fields: Mapping[str, Any]) -> Call:
    return Call("POST", "/sessions", json={"name": name, **fields}, headers=idempotency_key())


def list_sessions(limit: int) -> Call:
    return Call("GET", "/sessions", params={"limit": limit})


def get_session(sid: str) -> Call:
    return Call("GET", f"/sessions/{sid}")


def delete_session(sid: str) -> Call:
    return Call("DELETE", f"/sessions/{sid}")


def export_session(sid: str, format: Literal["json", "csv"]) -> Call:
    return Call("GET", f"/sessions/{sid}/export", params={"format": format})


def import_session(data: Mapping[str, Any] | bytes | str) -> Call:
    if isinstance(data, str):
        data = data.encode()
    if isinstance(data, bytes):
        return Call("POST", "/sessions/import", content=data,
                    headers={"Content-Type": "application/json", **idempotency_key()})
    return Call("POST", "/sessions/import", json=dict(data), headers=idempotency_key())


def start_replay(sid: str) -> Call:
    return Call("POST", f"/sessions/{sid}/replay")


def open_query(sid: str, etag: str | None) -> Call:
    return Call("GET", f"/sessions/{sid}/query",
                headers={} if etag is None else {"If-None-Match": etag})


def answer(sid: str, query: Query | int, ranking: Ranking, note: str | None,
           source: Literal["script", "human"]) -> Call:
    body: dict[str, Any] = {"query_id": query_id(query), "ranking": ranking_levels(ranking),
                            "source": source}
    if note is not None:
        body["note"] = note
    return Call("POST", f"/sessions/{sid}/answers", json=body)


def undo_answer(sid: str, query: Query | int) -> Call:
    return Call("POST", f"/sessions/{sid}/undo", json={"query_id": query_id(query)})


def auto_answer(sid: str, n: int, noise: Mapping[str, Any] | None) -> Call:
    body: dict[str, Any] = {"n": n}
    if noise is not None:
        body["noise"] = dict(noise)
    return Call("POST", f"/sessions/{sid}/auto", json=body, safe=False)


def session_history(sid: str, limit: int) -> Call:
    return Call("GET", f"/sessions/{sid}/history", params={"limit": limit})


def best_policy(sid: str) -> Call:
    return Call("GET", f"/sessions/{sid}/best")


def get_policy(sid: str, pid: int) -> Call:
    return Call("GET", f"/sessions/{sid}/policies/{pid}")


def utility_weights(sid: str) -> Call:
    return Call("GET", f"/sessions/{sid}/utility")


def list_members(sid: str) -> Call:
    return Call("GET", f"/sessions/{sid}/members")


def session_panel(sid: str) -> Call:
    return Call("GET", f"/sessions/{sid}/panel")


def add_member(sid: str, username: str, role: Literal["expert", "observer"]) -> Call:
    # Safe to retry: an account already on the panel keeps its place, with the role asked.
    return Call("POST", f"/sessions/{sid}/members", json={"username": username, "role": role})


def remove_member(sid: str, username: str) -> Call:
    return Call("DELETE", f"/sessions/{sid}/members/{quote(username, safe='')}")


def get_job(job_id: str) -> Call:
    return Call("GET", f"/jobs/{job_id}")


def follow(link: str) -> Call:
    """A ``GET`` of an address the server gave (a ``next`` page)."""
    return Call("GET", link)


def health() -> Call:
    return Call("GET", "/health")
