"""Export, import and replay of sessions (JSON and CSV; long work as jobs).

Export, import and replay themselves are `service/exchange.py`'s."""

from collections.abc import Iterator
from typing import Literal

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse, StreamingResponse
from pydantic import TypeAdapter

from ..deps import IdempotencyKey, JobsDep, ServiceDep, UserDep
from ..paths import url
from ..schemas import (
    ExportAnswer,
    ExportDoc,
    ExportHead,
    ExportPolicy,
    ExportQuery,
    ReplayOut,
    SessionOut,
)
from .errors import errors
from .jobs import created, job_started, started_reply, started_response
from .links import export_links, session_links

router = APIRouter(prefix="/sessions", tags=["export, import and replay"])


@router.get("/{session_id}/export", responses={
    200: {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/ExportDoc"}},
                      "text/csv": {"schema": {"type": "string"}}},
          "description": "JSON: the whole session. CSV: one row per comparison pair.",
          **export_links()},
    **errors(404, 422)})
def export_session(session_id: str, service: ServiceDep, user: UserDep,
           format: Literal["json", "csv"] = "json") -> Response:
    """Download the session: JSON (importable) or CSV (seq, query_id, better_id, worse_id,
    tie, answered_at; a tied pair is listed in the order given).  Streamed as it is read,
    at any length."""
    if format == "csv":
        return StreamingResponse(service.exchange.export_csv(user, session_id),
                                 media_type="text/csv",
                                 headers=_attachment(f"prefpolicy-{session_id}.csv"))
    return StreamingResponse(json_pieces(service.exchange.export_parts(user, session_id)),
                             media_type="application/json",
                             headers=_attachment(f"prefpolicy-{session_id}.json"))


# Each list of an export, in the document's order, as its entries' model reads and writes it.
_LISTS = {name: TypeAdapter(list[model]) for name, model in
          (("policies", ExportPolicy), ("queries", ExportQuery), ("answers", ExportAnswer))}


def json_pieces(parts: Iterator[tuple[str, list[dict]]]) -> Iterator[bytes]:
    """The bytes of ``ExportDoc.model_validate(doc).model_dump_json()`` for the document
    whose pieces are ``parts`` (:meth:`~prefpolicy.service.exchange.Exchange.export_parts`),
    written a batch at a time: every entry validated and dumped by its own model, as the
    whole document's model does (but not sized as an import is)."""
    _, (head,) = next(parts)
    yield ExportHead.model_validate(head).model_dump_json().encode()[:-1]  # without its "}"
    pending = next(parts, None)
    for name, adapter in _LISTS.items():
        yield f',"{name}":['.encode()
        separator = b""
        while pending is not None and pending[0] == name:
            if pending[1]:
                yield separator + adapter.dump_json(adapter.validate_python(pending[1]))[1:-1]
                separator = b","
            pending = next(parts, None)
        yield b"]"
    if pending is not None:
        raise ValueError(f"an export's {pending[0]} came after its lists")
    yield b"}"


@router.post("/import", status_code=201, response_model=SessionOut,
             responses={201: {"description": "Imported at once: the new session.",
                              **session_links(), **created("session")},
                        **job_started(), **errors(409, 413, 415, 422)})
def import_session(body: ExportDoc, jobs: JobsDep, service: ServiceDep, user: UserDep,
                   idempotency_key: IdempotencyKey = None) -> JSONResponse:
    """Rebuild a session from its JSON export; refused (422) unless its log reproduces it.

    The export is checked here (its shape, config and numbering: a 422 at once); its
    re-run is done at once (201, the session) when it fits about a second of work, else
    queued as a job (202, `Location: /api/v1/jobs/{job_id}`), which fails with the 422's
    words if the log does not reproduce and names the new session when done. With an
    `Idempotency-Key`, a retry (the same key and file) gets the first response (the same
    session, or the same job) and imports nothing more."""
    doc = body.model_dump(mode="json")
    status, content, headers = service.once(
        user, "import_session", idempotency_key, doc,
        lambda: started_reply(jobs.import_session(user, doc), SessionOut, 201,
                              location=lambda session: url(f"/sessions/{session['id']}")))
    return JSONResponse(content, status_code=status, headers=headers)


REPLAY = {200: {"description": "Replayed at once."}, **job_started(), **errors(403, 404)}


@router.get("/{session_id}/replay", response_model=ReplayOut, responses=REPLAY)
def replay_session(session_id: str, jobs: JobsDep, user: UserDep) -> JSONResponse:
    """Re-run the log from config and seed; does it reproduce every stored query?

    Answered at once (200) when the re-run fits about a second of work; a longer one is
    a job (202, `Location: /api/v1/jobs/{job_id}`), as `POST` starts it; the session's
    replay job still under way is given again rather than another started."""
    return started_response(jobs.replay(user, session_id), ReplayOut, 200)


@router.post("/{session_id}/replay", response_model=ReplayOut, responses=REPLAY)
def start_replay(session_id: str, jobs: JobsDep, user: UserDep) -> JSONResponse:
    """Replay the session: at once (200) when it fits about a second of work, else as a
    job (202, `Location: /api/v1/jobs/{job_id}`)."""
    return started_response(jobs.replay(user, session_id), ReplayOut, 200)


def _attachment(filename: str) -> dict:
    return {"Content-Disposition": f'attachment; filename="{filename}"'}
