"""Sessions: create, list, read, delete, and a session's history.

The operations behind these routes are `service/sessions.py`'s."""

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse

from ..deps import IdempotencyKey, ServiceDep, UserDep
from ..schemas import HistoryOut, SessionIn, SessionOut
from .errors import errors
from .jobs import created
from .links import session_links

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


@router.post("", status_code=201, response_model=SessionOut,
             responses={201: {**session_links(), **created("session")},
                        **errors(409, 413, 415, 422)})
def create_session(body: SessionIn, service: ServiceDep, user: UserDep,
                   idempotency_key: IdempotencyKey = None) -> Response:
    """Start a session; its first query is open at once.

    With an `Idempotency-Key`, a retry (the same key and body) returns the session
    the first request created, and creates no other."""
    def run() -> tuple[int, dict, dict]:
        view = service.create_session(
            user, name=body.name, patient=body.patient.model_dump(), horizon=body.horizon,
            method=body.method, query_mode=body.query_mode, ranking_size=body.ranking_size,
            seed=body.seed, expert=body.expert.model_dump(), start=body.start.model_dump(),
            settings=body.settings,
            cohort=body.cohort.model_dump(exclude_none=True) if body.cohort else None,
            display=body.model_dump(
                include={"survival_month", "reference", "planned_answers"}, exclude_none=True))
        content = SessionOut.model_validate(view).model_dump(mode="json")
        return 201, content, {"Location": f"/api/sessions/{content['id']}"}

    status, content, headers = service.once(user, "create_session", idempotency_key,
                                            body.model_dump(mode="json"), run)
    return JSONResponse(content, status_code=status, headers=headers)


@router.get("", response_model=list[SessionOut])
def list_sessions(service: ServiceDep, user: UserDep) -> list[dict]:
    """The user's sessions, newest first."""
    return service.sessions(user)


@router.get("/{session_id}", response_model=SessionOut, responses=errors(404))
def get_session(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    return service.session(user, session_id)


@router.delete("/{session_id}", status_code=204, responses=errors(404))
def delete_session(session_id: str, service: ServiceDep, user: UserDep) -> Response:
    """Delete the session with its whole log."""
    service.delete_session(user, session_id)
    return Response(status_code=204)


@router.get("/{session_id}/history", response_model=HistoryOut, responses=errors(404))
def session_history(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    """Every answered query: what was shown, the answer, when, and the learner after it."""
    return service.history(user, session_id)
