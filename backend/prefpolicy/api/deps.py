"""Dependencies shared by the routers."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from ..service import LOCAL_USER, Service


def get_service(request: Request) -> Service:
    return request.app.state.service


def current_user() -> str:
    # Until sign-in lands (SPEC §8) every request acts as the placeholder local
    # user; the service already scopes every session to its owner.
    return LOCAL_USER


ServiceDep = Annotated[Service, Depends(get_service)]
UserDep = Annotated[str, Depends(current_user)]
