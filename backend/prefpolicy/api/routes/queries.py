"""A session's open query, its answer, undo and the emulated expert's answers.

What a query shows, and how a candidate is placed, is `core/answers/queries.py`'s."""

from fastapi import APIRouter, Response

from ..deps import ServiceDep, UserDep
from ..schemas import AnswerIn, AutoIn, QueryOut, UndoIn
from .errors import errors
from .links import query_links

router = APIRouter(prefix="/sessions/{session_id}", tags=["queries"])


def _query_json(view: dict, headers: dict | None = None) -> Response:
    """A query as :class:`QueryOut` says, its JSON written by pydantic in one pass.

    FastAPI's own path turns the model into Python objects and encodes those
    again: 15 ms of an answer's response in archive mode at 200 policies.
    """
    body = QueryOut.model_validate(view).model_dump_json()
    return Response(body, media_type="application/json", headers=headers)


@router.get("/query", response_model=QueryOut, responses={200: query_links(), **errors(404)})
def open_query(session_id: str, service: ServiceDep, user: UserDep) -> Response:
    """The open query: the policies to rank, the new one first."""
    return _query_json(service.query(user, session_id))


@router.post("/answers", response_model=QueryOut,
             responses={200: query_links(), **errors(403, 404, 409, 413, 415, 422)})
def answer(session_id: str, body: AnswerIn, service: ServiceDep, user: UserDep) -> Response:
    """Answer the open query; returns the next one.

    Safe to retry: the same answer (ranking, note and source) to the same query
    again returns the first response and stores nothing. An answer that differs
    from the one stored for that query is 409, naming what differs; an answer to
    a query that is no longer open (its answer undone) or not yet asked is 409
    with the open query's id (`open_query_id`). A ranking that does not order
    exactly the shown policies is 422.
    """
    return _query_json(service.answer(user, session_id, body.query_id, body.ranking,
                                      source=body.source, note=body.note))


@router.post("/undo", response_model=QueryOut,
             responses={200: query_links(), **errors(403, 404, 409, 422)})
def undo_answer(session_id: str, body: UndoIn, service: ServiceDep, user: UserDep) -> Response:
    """Drop the answer to `query_id`, the last answered query; returns the query it
    answered, open again with a new id.

    Safe to retry: sent again after it succeeded, with nothing answered since, it
    drops nothing and returns the same query. Any other query id is 409, naming
    the last answered query (`last_query_id`) and the open one (`open_query_id`).
    """
    return _query_json(service.undo(user, session_id, body.query_id))


STOPPED = "Prefpolicy-Auto-Stopped"


@router.post("/auto", response_model=QueryOut, responses={
    200: {"headers": {STOPPED: {"description": "Set when fewer than n answers were given: "
                                               "why the run stopped.",
                                "schema": {"type": "string"}}}},
    **errors(403, 404, 413, 415, 422)})
def auto_answer(session_id: str, body: AutoIn, service: ServiceDep, user: UserDep) -> Response:
    """Let an emulated expert answer `n` queries; returns the open query after them.

    Each answer is stored as it is given (source "auto"); the expert's draws
    are a pure function of the session's seed and the answer's position.
    Each answer is priced just before it is given (its proposal, its storage
    and views, then its refits of J_t) against what is left of the work one
    request may cost; where the next would not fit, the run stops before it:
    the answers given stay, the response's `n_answers` counts them and the
    `Prefpolicy-Auto-Stopped` header says why.  `n` only caps the count, so a
    larger `n` never gives fewer answers.  The first answer is priced as the
    same ranking through `/answers` is, so it is a 422 only where that would be.
    """
    noise = body.noise.model_dump(exclude_none=True) if body.noise is not None else None
    view = service.auto(user, session_id, body.n, noise)
    return _query_json(view, {STOPPED: view["auto_stopped"]} if view.get("auto_stopped") else None)
