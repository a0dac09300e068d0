"""A signed-in user's API tokens for scripts: create, list, revoke."""

from fastapi import APIRouter, Path, Response

from ..deps import AccountsDep, UserDep
from ..schemas import MAX_ID, NewTokenOut, TokenIn, TokenOut
from .errors import errors
from .jobs import created

router = APIRouter(prefix="/api/tokens", tags=["accounts"])


@router.get("", response_model=list[TokenOut], responses=errors(401))
def list_tokens(user: UserDep, accounts: AccountsDep) -> list[dict]:
    """The user's API tokens (never their secrets)."""
    return accounts.tokens(user)


@router.post("", status_code=201, response_model=NewTokenOut,
             responses={201: created("token"), **errors(401, 403, 413, 415, 422)})
def create_token(body: TokenIn, user: UserDep, accounts: AccountsDep,
                 response: Response) -> dict:
    """A new API token; its secret is in this response only (``Location``: where
    ``DELETE`` revokes it)."""
    view, secret = accounts.issue_token(user, body.label)
    response.headers["Location"] = f"/api/tokens/{view['id']}"
    return {**view, "token": secret}


@router.delete("/{token_id}", status_code=204, responses=errors(401, 403, 404))
def revoke_token(user: UserDep, accounts: AccountsDep,
                 token_id: int = Path(ge=0, le=MAX_ID)) -> Response:
    """Revoke one of the user's API tokens: it stops working at once."""
    accounts.revoke_token(user, token_id)
    return Response(status_code=204)
