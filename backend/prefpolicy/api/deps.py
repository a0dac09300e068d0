"""Dependencies shared by the routers.

Each is ``async``: it only reads the request, and FastAPI runs a plain ``def``
dependency in the thread pool, a hop between threads for every one of them on
every request."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from ..service.accounts import Accounts, Identity
from ..service.jobs import Jobs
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
