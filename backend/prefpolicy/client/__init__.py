"""A Python client of the prefpolicy service (on httpx): :class:`Client`, and
:class:`AsyncClient` with the same surface, awaited.

::

    from prefpolicy.client import Client

    pp = Client("http://127.0.0.1:8000", token)
    s = pp.sessions.create(method="ppl-ei", query_mode="pair")
    while not (q := s.ask()).done and not q.can_stop:
        s.tell(q, my_ranking(q.policies))
    print(s.best())

Requests are sent again after a connection error or a 503 (:class:`Retry`), where the
service's rules make that safe; a long import or replay, which the server runs as a job,
is waited for; a refusal raises its :class:`PrefpolicyError` (:mod:`.errors`).  The
bodies are the server's own models (:mod:`prefpolicy.api.responses`).  docs/client.md
says more.
"""

from .aio import AsyncClient, AsyncSession
from .calls import Retry
from .errors import (
    Conflict,
    Forbidden,
    Invalid,
    JobFailed,
    NotFound,
    PrefpolicyError,
    RateLimited,
    ServerError,
    TooLarge,
    Unauthorized,
)
from .responses import Query
from .sync import Client, Session

__all__ = ["AsyncClient", "AsyncSession", "Client", "Conflict", "Forbidden", "Invalid",
           "JobFailed", "NotFound", "PrefpolicyError", "Query", "RateLimited", "Retry",
           "ServerError", "Session", "TooLarge", "Unauthorized"]
