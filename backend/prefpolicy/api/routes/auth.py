"""Sign-in routes: a password, a one-time link, sign-out and who is signed in.

The gate every request passes is `api/auth.py`."""

from fastapi import APIRouter, Request, Response

from ..auth import COOKIE, cookie_token
from ..deps import AccountsDep, IdentityDep
from ..schemas import IdentityOut, LinkIn, SignInIn
from .errors import errors

router = APIRouter(prefix="/auth", tags=["accounts"])


@router.post("/login", response_model=IdentityOut, responses=errors(401, 403, 422, 429))
def login(body: SignInIn, request: Request, response: Response, accounts: AccountsDep) -> dict:
    """Sign a browser in with a name and password: sets the sign-in cookie."""
    client = request.client.host if request.client else "unknown"
    secret = accounts.sign_in(body.name, body.password, client)
    _set_cookie(request, response, secret, accounts)
    return {"name": body.name, "via": "cookie"}


@router.post("/link", response_model=IdentityOut, responses=errors(401, 403, 422))
def sign_in_link(body: LinkIn, request: Request, response: Response, accounts: AccountsDep) -> dict:
    """Sign a browser in with a one-time sign-in link (as printed by a first start)."""
    name, secret = accounts.sign_in_with_link(body.token)
    _set_cookie(request, response, secret, accounts)
    return {"name": name, "via": "cookie"}


@router.post("/logout", status_code=204, responses=errors(401, 403))
def logout(request: Request, _identity: IdentityDep, accounts: AccountsDep) -> Response:
    """Sign this browser out (its cookie stops working); a token is not affected."""
    accounts.sign_out(cookie_token(request.headers))
    response = Response(status_code=204)
    response.delete_cookie(COOKIE, **_cookie_attributes(request))
    return response


@router.get("/me", response_model=IdentityOut, responses=errors(401))
def current_user(identity: IdentityDep) -> dict:
    """Who the request acts for."""
    return {"name": identity.name, "via": identity.via}


def _cookie_attributes(request: Request) -> dict:
    # Secure when the request came over HTTPS (behind a trusted proxy: its X-Forwarded-Proto).
    return {"path": "/", "httponly": True, "samesite": "lax",
            "secure": request.url.scheme == "https"}


def _set_cookie(request: Request, response: Response, secret: str, accounts) -> None:
    response.set_cookie(COOKIE, secret, max_age=int(accounts.policy.browser_ttl.total_seconds()),
                        **_cookie_attributes(request))
