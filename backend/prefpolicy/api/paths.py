"""Where the API lives: every route under ``/api/v1``, and under ``/api``, its alias for
the scripts written before the version (the same handlers, left out of the OpenAPI
schema, which lists each operation once).  The addresses the API gives out (``Location``
headers) are the version's."""

from __future__ import annotations

API = "/api/v1"  # the version every route is documented under
ALIAS = "/api"  # the same routes, as before the version
PREFIXES = (API, ALIAS)


def url(path: str) -> str:
    """The version's address of ``path`` (``/sessions/abc`` → ``/api/v1/sessions/abc``)."""
    return API + path


def everywhere(path: str) -> tuple[str, ...]:
    """``path`` under the version and under its alias (for the middlewares that match
    requests by their path)."""
    return tuple(prefix + path for prefix in PREFIXES)
