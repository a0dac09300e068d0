"""Dependencies shared by the routers.

Each is ``async``: it only reads the request, and FastAPI runs a plain ``def``
dependency in the thread pool, a hop between threads for every one of them on
every request."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Header, Request

from ..service.accounts import Accounts, Identity
from ..service.jobs import Jobs
from ..service.keys import KEY_LIFETIME, MAX_KEY
from ..service.sessions import Service
from .auth import current_identity, current_user


async def get_service(request: Request) -> Service:
    return request.app.state.service


async def get_jobs(request: Request) -> Jobs:
    return request.app.state.jobs


async def get_accounts(request: Request) -> Accounts:
    return request.app.state.accounts


ServiceDep = Annotated[Service, Depends(get_service)]
JobsDep = Annotated[Jobs, Depends(get_jobs)]
AccountsDep = Annotated[Accounts, Depends(get_accounts)]
IdentityDep = Annotated[Identity, Depends(current_identity)]
UserDep = Annotated[str, Depends(current_user)]
IdempotencyKey = Annotated[str | None, Header(
    alias="Idempotency-Key", max_length=MAX_KEY,
    description=f"Makes the request safe to retry: sent again with the same key and body "
                f"within {KEY_LIFETIME.total_seconds() / 3600:.0f} hours, it returns the "
                f"first response (with `Idempotent-Replayed: true`) and does nothing more; "
                f"the same key with another body is 422. 1 to {MAX_KEY} visible ASCII "
                f"characters, per user.")]
