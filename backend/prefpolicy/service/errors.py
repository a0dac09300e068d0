"""The refusals of the service; each message names the problem.

:class:`NotFound` (no such session or policy), :class:`Forbidden` (the user's role
on the session does not allow it), :class:`Conflict` (the request does not fit the
session's current state), :class:`Invalid` (the request itself is wrong) and
:class:`TooLarge` (it is more than a limit allows).  The API maps them to 404, 403,
409, 422 and 413.

Their documented bodies are `api/routes/errors.py`'s.

The client raises them again as exceptions of its own (`client/errors.py`).
"""

import reprlib

_BRIEF = reprlib.Repr()
_BRIEF.maxlevel, _BRIEF.maxstring, _BRIEF.maxother = 3, 80, 80
_BRIEF.maxdict = _BRIEF.maxlist = 8


def brief(value: object) -> str:
    """``repr(value)`` for a refusal's message, cut short and nested at most three levels
    (a client's value may be long or deep; the message only has to name it)."""
    return _BRIEF.repr(value)


class ServiceError(Exception):
    """A request the service refuses; the message names the problem.  Keyword
    arguments are facts a client may act on (``open_query_id``), sent beside it;
    ``problem`` names the kind of refusal where one class covers several (a script tells
    them apart by it: the API's problem ``type``), else the class's :attr:`PROBLEM`."""

    PROBLEM = "refused"

    def __init__(self, message: str, *, problem: str | None = None, **facts: object):
        super().__init__(message)
        self.problem = problem or self.PROBLEM
        self.facts = facts


class NotFound(ServiceError):
    PROBLEM = "not-found"


class Forbidden(ServiceError):
    """What the user's role on a session does not allow (an observer's answer, an
    expert's change of the panel); the message names the role and what it allows."""

    PROBLEM = "forbidden"


class Conflict(ServiceError):
    PROBLEM = "conflict"


class Invalid(ServiceError):
    PROBLEM = "invalid"


class TooLarge(Invalid):
    """Over a limit of its size (an import's answers, policies, ids or re-run); the
    message names the limit."""

    PROBLEM = "too-large"
