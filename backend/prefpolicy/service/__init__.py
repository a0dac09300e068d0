"""The operations of the product: the only bridge between the store and the core.

- :mod:`.sessions`: :class:`~.sessions.Service`, every operation on sessions;
- :mod:`.exchange`: export (JSON, CSV) and the import that checks an export reproduces;
- :mod:`.records`: find a session, rebuild its learner, write an answer's rows;
- :mod:`.replay`: re-run a session's log and say where it diverges;
- :mod:`.learner_cache`: the learners that the last answers left, kept in the process;
- :mod:`.checks` and :mod:`.bounds`: what a request may ask, and the work it may cost;
- :mod:`.views`, :mod:`.outcomes`, :mod:`.describe`: what the pages and files show;
- :mod:`.accounts`: users, passwords, tokens, sign-in;
- :mod:`.errors`: the refusals, which the API maps to 404, 409 and 422.
"""

from .accounts import Accounts, RateLimited, SignInPolicy, Unauthorized
from .errors import Conflict, Invalid, NotFound, ServiceError
from .sessions import Service

__all__ = ["Accounts", "Conflict", "Invalid", "NotFound", "RateLimited", "Service",
           "ServiceError", "SignInPolicy", "Unauthorized"]
