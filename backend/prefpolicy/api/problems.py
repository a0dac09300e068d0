"""Refusals as RFC 9457 problem details (``application/problem+json``): ``type``, a
stable URI per kind of refusal (``urn:prefpolicy:problem:<kind>``), so that a script
tells two 409s apart by it, not by their words; ``title``, the kind in words; ``status``;
``detail``, what is wrong in this request; and the facts a client may act on
(``open_query_id``, ``last_query_id``, ``errors``, …) beside them.
"""

from __future__ import annotations

from fastapi.responses import JSONResponse

MEDIA_TYPE = "application/problem+json"
PREFIX = "urn:prefpolicy:problem:"

# Each kind of refusal and its title; docs/service.md lists them with what they mean.
TITLES = {
    "not-found": "No such thing",
    "conflict": "Does not fit the session's current state",
    "query-not-open": "That query is not open",
    "answer-differs": "That query was answered otherwise",
    "undo-not-last": "Only the last answer can be undone",
    "nothing-to-undo": "No answer to undo",
    "session-busy": "The session kept changing",
    "session-full": "The session holds the most answers a session may",
    "request-under-way": "The request with that Idempotency-Key is still under way",
    "user-exists": "That user name is taken",
    "invalid": "Invalid request",
    "invalid-body": "The request body does not fit its schema",
    "invalid-parameter": "A parameter of the request is invalid",
    "invalid-cursor": "Not a cursor of this list",
    "too-large": "Over a limit",
    "unauthorized": "No valid credentials",
    "rate-limited": "Too many failed sign-ins",
    "forbidden": "Forbidden",
    "not-an-expert": "An observer reads; only the owner and the experts answer",
    "not-your-answer": "An expert undoes only its own answers",
    "not-the-owner": "Only the session's owner may do that",
    "unknown-user": "No account of that user name",
    "member-is-owner": "That account owns the session",
    "method-not-allowed": "Method not allowed",
    "unsupported-media-type": "The request body is not JSON",
    "internal-error": "Internal server error",
    "bad-request": "Bad request",
    "refused": "Refused",
}
# The kind of a refusal that names none, by its status.
BY_STATUS = {400: "bad-request", 401: "unauthorized", 403: "forbidden", 404: "not-found",
             405: "method-not-allowed", 409: "conflict", 413: "too-large",
             415: "unsupported-media-type", 422: "invalid", 429: "rate-limited",
             500: "internal-error"}


def document(status: int, detail: str, kind: str | None = None, **facts: object) -> dict:
    """The problem-details document of a refusal (its kind by its status if not named)."""
    kind = kind or BY_STATUS.get(status, "refused")
    return {"type": PREFIX + kind, "title": TITLES.get(kind, TITLES["refused"]),
            "status": status, "detail": detail, **facts}


def problem(status: int, detail: str, kind: str | None = None, headers: dict | None = None,
            **facts: object) -> JSONResponse:
    """The problem-details response of a refusal."""
    return JSONResponse(document(status, detail, kind, **facts), status_code=status,
                        headers=headers, media_type=MEDIA_TYPE)
