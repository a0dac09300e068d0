"""Sessions: create, list (in pages), read, delete, and a session's history.

The operations behind these routes are `service/sessions.py`'s."""

from typing import Annotated

from fastapi import APIRouter, Depends, Response
from fastapi.responses import JSONResponse
from pydantic import TypeAdapter

from ..deps import IdempotencyKey, ServiceDep, UserDep
from ..pages import LINK, Page, page_response, paged, seq_key, session_key
from ..paths import url
from ..schemas import HistoryOut, SessionIn, SessionOut, SessionPageOut
from .errors import errors
from .jobs import created
from .links import session_links

router = APIRouter(prefix="/sessions", tags=["sessions"])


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
        return 201, content, {"Location": url(f"/sessions/{content['id']}")}

    status, content, headers = service.once(user, "create_session", idempotency_key,
                                            body.model_dump(mode="json"), run)
    return JSONResponse(content, status_code=status, headers=headers)


SessionsPage = Annotated[Page, Depends(paged("sessions", session_key))]
HistoryPage = Annotated[Page, Depends(paged("history", seq_key))]


@router.get("", response_model=SessionPageOut,
            responses={200: {"headers": LINK}, **errors(422)})
def list_sessions(service: ServiceDep, user: UserDep, page: SessionsPage) -> Response:
    """The user's sessions, its own and those it is a member of, newest first, a page
    at a time (`limit`, `cursor`); `next` and the `Link` header say where the next page
    is.  Under the alias /api: a JSON array of the sessions (all of them without
    `limit` and `cursor`), as before the pages."""
    views = service.sessions(user, page.after, page.fetch())
    items, next_url = page.cut(views, lambda view: (view["created_at"], view["id"]),
                               "/sessions")
    if page.alias:
        return page_response(_SESSIONS.dump_python(_SESSIONS.validate_python(items),
                                                   mode="json"), next_url)
    listed = SessionPageOut.model_validate({"items": items, "next": next_url})
    return page_response(listed.model_dump(mode="json"), next_url)


_SESSIONS = TypeAdapter(list[SessionOut])


@router.get("/{session_id}", response_model=SessionOut, responses=errors(404))
def get_session(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    return service.session(user, session_id)


@router.delete("/{session_id}", status_code=204, responses=errors(403, 404))
def delete_session(session_id: str, service: ServiceDep, user: UserDep) -> Response:
    """Delete the session with its whole log (its owner only: 403 for a member)."""
    service.delete_session(user, session_id)
    return Response(status_code=204)


@router.get("/{session_id}/history", response_model=HistoryOut,
            responses={200: {"headers": LINK}, **errors(404, 422)})
def session_history(session_id: str, service: ServiceDep, user: UserDep,
                    page: HistoryPage) -> Response:
    """Every answered query, oldest first, a page at a time (`limit`, `cursor`): what was
    shown, the answer, when, and the learner after it; `next` and the `Link` header say
    where the next page is.  Under the alias /api, without `limit` and `cursor`: every
    answered query at once, as before the pages."""
    history = service.history(user, session_id, page.after[0] if page.after else None,
                              page.fetch())
    entries, next_url = page.cut(history["entries"], lambda entry: (entry["seq"],),
                                 f"/sessions/{session_id}/history")
    body = HistoryOut.model_validate({**history, "entries": entries, "next": next_url})
    return page_response(body.model_dump(mode="json"), next_url)
