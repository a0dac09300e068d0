"""A session's policies: one policy, its file, the best and J_t's weights."""

from fastapi import APIRouter, Path, Response

from ..deps import ServiceDep, UserDep
from ..schemas import MAX_ID, BestOut, PolicyFileOut, PolicyOut, UtilityOut
from .errors import errors

router = APIRouter(prefix="/sessions/{session_id}", tags=["policies"])


@router.get("/policies/{pid}", response_model=PolicyOut, responses=errors(404, 422))
def get_policy(session_id: str, pid: int = Path(ge=0, le=MAX_ID), *, service: ServiceDep,
           user: UserDep) -> dict:
    """A demonstrated policy: its 41 parameters, its treatment and its score."""
    return service.policy(user, session_id, pid)


@router.get("/policies/{pid}/export", response_model=PolicyFileOut,
             responses=errors(404, 422))
def export_policy(session_id: str, response: Response, pid: int = Path(ge=0, le=MAX_ID), *,
                service: ServiceDep, user: UserDep) -> dict:
    """One policy as a self-contained JSON file: its 41 parameters, their layout (how to
    compute a dose from a state), the patient it was learned for and its treatment there."""
    document = service.policy_file(user, session_id, pid)
    # Named after the stored session's id (hex), never after what the path carried.
    response.headers["Content-Disposition"] = (
        f'attachment; filename="prefpolicy-{document["session_id"]}-policy-{pid}.json"')
    return document


@router.get("/best", response_model=BestOut, responses=errors(404))
def best_policy(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    """The recommended policy, with its dose over a (tumor, toxicity) grid."""
    return service.best(user, session_id)


@router.get("/utility", response_model=UtilityOut, responses=errors(404))
def utility_weights(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    """J_t's weights over the visitation bins (ppl only; otherwise null and the reason)."""
    return service.utility(user, session_id)
