"""The health check, open to all."""

from fastapi import APIRouter

from ..deps import ServiceDep
from ..schemas import HealthOut

router = APIRouter(tags=["health"])


@router.get("/health", response_model=HealthOut)
def health(service: ServiceDep) -> dict:
    """Whether the server is up and its database answers."""
    return service.health()
