"""A signed-in user's API tokens for scripts: create, list (in pages), revoke."""

from typing import Annotated

from fastapi import APIRouter, Depends, Path, Response
from pydantic import TypeAdapter

from ..deps import AccountsDep, UserDep
from ..pages import LINK, Page, page_response, paged, seq_key
from ..paths import url
from ..schemas import MAX_ID, NewTokenOut, TokenIn, TokenOut, TokenPageOut
from .errors import errors
from .jobs import created

router = APIRouter(prefix="/tokens", tags=["accounts"])


TokensPage = Annotated[Page, Depends(paged("tokens", seq_key))]


@router.get("", response_model=TokenPageOut,
            responses={200: {"headers": LINK}, **errors(401, 422)})
def list_tokens(user: UserDep, accounts: AccountsDep, page: TokensPage) -> Response:
    """The user's API tokens (never their secrets), oldest first, a page at a time
    (`limit`, `cursor`); `next` and the `Link` header say where the next page is.  Under
    the alias /api: a JSON array of the tokens (all of them without `limit` and
    `cursor`), as before the pages."""
    views = accounts.tokens(user, page.after[0] if page.after else None, page.fetch())
    items, next_url = page.cut(views, lambda view: (view["id"],), "/tokens")
    if page.alias:
        return page_response(_TOKENS.dump_python(_TOKENS.validate_python(items), mode="json"),
                             next_url)
    listed = TokenPageOut.model_validate({"items": items, "next": next_url})
    return page_response(listed.model_dump(mode="json"), next_url)


_TOKENS = TypeAdapter(list[TokenOut])


@router.post("", status_code=201, response_model=NewTokenOut,
             responses={201: created("token"), **errors(401, 403, 413, 415, 422)})
def create_token(body: TokenIn, user: UserDep, accounts: AccountsDep,
                 response: Response) -> dict:
    """A new API token; its secret is in this response only (``Location``: where
    ``DELETE`` revokes it)."""
    view, secret = accounts.issue_token(user, body.label)
    response.headers["Location"] = url(f"/tokens/{view['id']}")
    return {**view, "token": secret}


@router.delete("/{token_id}", status_code=204, responses=errors(401, 403, 404))
def revoke_token(user: UserDep, accounts: AccountsDep,
                 token_id: int = Path(ge=0, le=MAX_ID)) -> Response:
    """Revoke one of the user's API tokens: it stops working at once."""
    accounts.revoke_token(user, token_id)
    return Response(status_code=204)
