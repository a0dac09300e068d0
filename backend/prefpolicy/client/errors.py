"""The service's refusals as exceptions: one class per kind of status, each carrying the
problem document (RFC 9457, ``application/problem+json``) the server answered with:
its ``type`` (``urn:prefpolicy:problem:<kind>``, what a script tells two refusals of one
status apart by), ``title``, ``status``, ``detail`` and the facts beside them
(``open_query_id``, ``last_query_id``, ``errors``, …), readable as attributes.

=====================  ======  ==========================================================
class                  status  what it means
=====================  ======  ==========================================================
:class:`Unauthorized`  401     no valid token (revoked, mistyped)
:class:`Forbidden`     403     what the user's role on a session does not allow, or a
                               write the server takes for a cross-site one
:class:`NotFound`      404     no such session, policy, token or job (or one of another
                               user's that this one is no member of)
:class:`Conflict`      409     the request does not fit the session's state
:class:`TooLarge`      413     over a limit of size (``detail`` names it)
:class:`Invalid`       422     an invalid request (and 400, 415)
:class:`RateLimited`   429     too many jobs under way or failed sign-ins (``retry_after``)
:class:`ServerError`   5xx     a fault of the server, or 503 after every retry
:class:`JobFailed`     —       a job (an import, a replay) ended ``failed``
=====================  ======  ==========================================================

The server's side of the same refusals: `service/errors.py` raises them,
`api/routes/errors.py` documents their bodies.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import httpx

PROBLEM_PREFIX = "urn:prefpolicy:problem:"


class PrefpolicyError(Exception):
    """A request the service refused (or a job that failed): the problem document's
    fields as attributes, the whole document as :attr:`problem`."""

    def __init__(self, problem: Mapping[str, Any], response: httpx.Response | None = None):
        self.problem: dict[str, Any] = dict(problem)
        self.response = response
        self.type: str | None = self.problem.get("type")
        self.title: str | None = self.problem.get("title")
        self.status: int | None = self.problem.get("status")
        self.detail: str = str(self.problem.get("detail") or self.title or "refused")
        super().__init__(f"{self.status} {self.detail}" if self.status else self.detail)

    @property
    def kind(self) -> str | None:
        """The kind of refusal: ``type`` without its prefix (``query-not-open``, …)."""
        if self.type and self.type.startswith(PROBLEM_PREFIX):
            return self.type.removeprefix(PROBLEM_PREFIX)
        return self.type

    @property
    def extra(self) -> dict[str, Any]:
        """The facts beside ``type``, ``title``, ``status`` and ``detail``."""
        return {key: value for key, value in self.problem.items()
                if key not in ("type", "title", "status", "detail")}

    def __getattr__(self, name: str) -> Any:
        # The facts beside (open_query_id, last_query_id, errors, limit, …): None if absent.
        if name.startswith("_") or name in ("problem", "response"):
            raise AttributeError(name)
        return self.__dict__.get("problem", {}).get(name)


class Unauthorized(PrefpolicyError):
    """401: no valid token or sign-in."""


class Forbidden(PrefpolicyError):
    """403: what the user's role on a session does not allow (``kind``:
    ``not-an-expert``, an observer's answer, undo or auto run; ``not-your-answer``, an
    expert's undo of another's answer; ``not-the-owner``, a member's delete, replay or
    change of the panel), or a write the server takes for a cross-site one."""


class NotFound(PrefpolicyError):
    """404: no such session, policy, token or job (another user's is 404 too)."""


class Conflict(PrefpolicyError):
    """409: the request does not fit the session's state; ``kind`` says how
    (``query-not-open``, ``answer-differs``, ``undo-not-last``, ``nothing-to-undo``, …)
    and ``open_query_id`` names the open query where it concerns one."""


class TooLarge(PrefpolicyError):
    """413: over a limit of size; ``detail`` names the limit."""


class Invalid(PrefpolicyError):
    """422 (and 400, 415): an invalid request; ``detail`` names the problem, ``errors``
    lists each one of a malformed body."""


class RateLimited(PrefpolicyError):
    """429: too many jobs under way or failed sign-ins; ``retry_after`` is the seconds
    the server asked to wait (None if it did not say)."""

    @property
    def retry_after(self) -> float | None:
        value = self.response.headers.get("retry-after") if self.response is not None else None
        try:
            return float(value) if value is not None else None
        except ValueError:
            return None


class ServerError(PrefpolicyError):
    """5xx: a fault of the server (the request changed nothing), or a 503 still there
    after every retry."""


class JobFailed(PrefpolicyError):
    """A job the client waited for (an import, a replay) ended ``failed``: ``detail`` is
    its ``error`` (an import that does not reproduce: the words of the 422 it would have
    been), :attr:`job` the job."""

    def __init__(self, job: Any):
        super().__init__({"type": PROBLEM_PREFIX + "job-failed", "title": "The job failed",
                          "detail": getattr(job, "error", None) or "the job failed",
                          "job_id": getattr(job, "id", None)})
        self.job = job


BY_STATUS: dict[int, type[PrefpolicyError]] = {
    400: Invalid, 401: Unauthorized, 403: Forbidden, 404: NotFound, 409: Conflict,
    413: TooLarge, 415: Invalid, 422: Invalid, 429: RateLimited}


def error_of(response: httpx.Response) -> PrefpolicyError:
    """The exception of a refused response: its class by status, its problem document
    (or, for a body that is not one, a document made from the status and the text)."""
    try:
        problem = response.json()
    except ValueError:
        problem = None
    if not isinstance(problem, dict) or "status" not in problem:
        problem = {"status": response.status_code, "title": response.reason_phrase,
                   "detail": response.text[:500] or response.reason_phrase}
    kind = BY_STATUS.get(response.status_code)
    if kind is None:
        kind = ServerError if response.status_code >= 500 else PrefpolicyError
    return kind(problem, response)
