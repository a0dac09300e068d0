"""Who a request is, and whether it may come from where it comes from.

Two ASGI middlewares run before any route, so that their answer comes before
any other (a 413, a 415, a 422 would otherwise tell an anonymous caller about
the request it had no right to make):

* :class:`CrossOriginGuard` refuses (403) a state-changing request that a
  browser says comes from another site.  Browsers send ``Sec-Fetch-Site``
  (Fetch Metadata) and ``Origin`` with such requests; scripts send neither
  and pass.  This is the algorithm of Go's ``http.CrossOriginProtection``:
  safe methods pass; ``Sec-Fetch-Site`` must be ``same-origin`` or ``none``;
  without it, an ``Origin`` must name this host (or a trusted origin).  With
  ``SameSite=Lax`` on the cookie, that is two independent defences against
  cross-site request forgery.
* :class:`AuthGate` answers 401 to every ``/api`` request (under ``/api/v1`` and its
  alias alike) without a valid Bearer token or sign-in cookie, except the open routes
  (health and sign-in), and records the :class:`~prefpolicy.service.accounts.Identity` of the
  others for :func:`current_identity`.

Its routes (sign in, sign out, the sign-in link) are `api/routes/auth.py`'s.
"""

from __future__ import annotations

from typing import Annotated
from urllib.parse import urlsplit

from fastapi import Depends, Request
from fastapi.security import APIKeyCookie, HTTPBearer
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send

from ..service.accounts import Accounts, Identity, Unauthorized
from .limits import reply
from .paths import everywhere

COOKIE = "prefpolicy_session"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
NO_CREDENTIALS = "sign in, or send an API token as 'Authorization: Bearer TOKEN'"
# Routes anyone may call: (method, path), under the version and its alias alike.
OPEN = {(method, path) for method, route in (("GET", "/health"), ("HEAD", "/health"),
                                             ("POST", "/auth/login"), ("POST", "/auth/link"))
        for path in everywhere(route)}


def bearer_token(headers: Headers) -> str | None:
    scheme, _, value = headers.get("authorization", "").partition(" ")
    return value.strip() or None if scheme.lower() == "bearer" else None


def cookie_token(headers: Headers) -> str | None:
    """The sign-in cookie's value, found by a plain split of the Cookie header.

    Not ``http.cookies``: it gives up on the whole header at the first cookie it
    cannot parse (another app on the same host may set one), and its unquoting
    takes time quadratic in the backslashes of a value.  Our secrets are
    URL-safe and never quoted.
    """
    for part in headers.get("cookie", "").split(";"):
        name, sep, value = part.partition("=")
        if sep and name.strip() == COOKIE:
            return value.strip() or None
    return None


class CrossOriginGuard:
    """ASGI middleware: 403 for a cross-site state-changing request (see the module)."""

    def __init__(self, app: ASGIApp, trusted_origins: tuple[str, ...] = ()):
        self.app = app
        self.trusted = {origin.rstrip("/").lower() for origin in trusted_origins}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] not in SAFE_METHODS:
            problem = self.problem(Headers(scope=scope))
            if problem:
                await reply(send, 403, problem)
                return
        await self.app(scope, receive, send)

    def problem(self, headers: Headers) -> str | None:
        origin = headers.get("origin")
        if origin is not None and origin.rstrip("/").lower() in self.trusted:
            return None
        site = headers.get("sec-fetch-site")
        if site is not None:
            if site in ("same-origin", "none"):
                return None
            return f"cross-site request refused (Sec-Fetch-Site: {site})"
        if origin is None:
            return None  # not a browser, or one too old to tell: SameSite still holds
        if urlsplit(origin).netloc.lower() == headers.get("host", "").lower():
            return None
        return f"cross-site request refused (Origin: {origin})"


class AuthGate:
    """ASGI middleware: 401 for an ``/api`` request without valid credentials."""

    def __init__(self, app: ASGIApp, accounts: Accounts):
        self.app = app
        self.accounts = accounts

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        path = scope.get("path", "")
        if scope["type"] != "http" or not (path == "/api" or path.startswith("/api/")) \
                or (scope["method"], path.rstrip("/")) in OPEN:
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        bearer, cookie = bearer_token(headers), cookie_token(headers)
        identity = None
        if bearer or cookie:
            identity = await run_in_threadpool(self.accounts.identify, bearer, cookie)
        if identity is None:
            detail = ("the token or sign-in is not valid (revoked or expired)" if bearer or cookie
                      else NO_CREDENTIALS)
            await reply(send, 401, detail, [(b"www-authenticate", b"Bearer")])
            return
        scope.setdefault("state", {})["identity"] = identity
        await self.app(scope, receive, send)


# The security schemes, declared for the OpenAPI document; AuthGate did the checking.
_bearer = HTTPBearer(auto_error=False, scheme_name="APIToken",
                     description="An API token (`prefpolicy users add`).")
class _DeclaredCookie(APIKeyCookie):
    """The cookie scheme for the OpenAPI document only: AuthGate has read the cookie
    already (Starlette's cookie parser unquotes in quadratic time, on the event loop)."""

    async def __call__(self, request: Request) -> None:
        return None


_cookie = _DeclaredCookie(name=COOKIE, auto_error=False, scheme_name="SignInCookie",
                          description="The browser's sign-in (POST /api/v1/auth/login).")


async def current_identity(request: Request, _b: Annotated[object, Depends(_bearer)],
                           _c: Annotated[object, Depends(_cookie)]) -> Identity:
    # async: it only reads what AuthGate recorded (no hop to the thread pool)
    identity = getattr(request.state, "identity", None)
    if identity is None:  # a route outside AuthGate's reach: refuse rather than serve
        raise Unauthorized(NO_CREDENTIALS)
    return identity


async def current_user(identity: Annotated[Identity, Depends(current_identity)]) -> str:
    return identity.name
