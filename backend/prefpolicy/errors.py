"""The refusals of the service; each message names the problem.

:class:`NotFound` (no such session or policy), :class:`Conflict` (the request does
not fit the session's current state) and :class:`Invalid` (the request itself is
wrong).  The API maps them to 404, 409 and 422.
"""

class ServiceError(Exception):
    """A request the service refuses; the message names the problem."""


class NotFound(ServiceError):
    pass


class Conflict(ServiceError):
    pass


class Invalid(ServiceError):
    pass
