from typing import Literal

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse

from ..deps import JobsDep, ServiceDep, UserDep
from ..schemas import ExportDoc, ReplayOut, SessionOut
from .errors import errors
from .jobs import job_started, started_response
from .links import export_links, session_links

router = APIRouter(prefix="/api/sessions", tags=["export, import and replay"])


@router.get("/{session_id}/export", responses={
    200: {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/ExportDoc"}},
                      "text/csv": {"schema": {"type": "string"}}},
          "description": "JSON: the whole session. CSV: one row per comparison pair.",
          **export_links()},
    **errors(404, 422)})
def export(session_id: str, service: ServiceDep, user: UserDep,
           format: Literal["json", "csv"] = "json") -> Response:
    """Download the session: JSON (importable) or CSV (seq, query_id, better_id, worse_id,
    tie, answered_at; a tied pair is listed in the order given)."""
    if format == "csv":
        return Response(service.exchange.export_csv(user, session_id), media_type="text/csv",
                        headers=_attachment(f"prefpolicy-{session_id}.csv"))
    doc = ExportDoc.model_validate(service.exchange.export(user, session_id))
    return Response(doc.model_dump_json(), media_type="application/json",
                    headers=_attachment(f"prefpolicy-{session_id}.json"))


@router.post("/import", status_code=201, response_model=SessionOut,
             responses={201: {"description": "Imported at once: the new session.",
                              **session_links()},
                        **job_started(), **errors(413, 415, 422)})
def import_session(body: ExportDoc, jobs: JobsDep, user: UserDep) -> JSONResponse:
    """Rebuild a session from its JSON export; refused (422) unless its log reproduces it.

    The export is checked here (its shape, config and numbering: a 422 at once); its
    re-run is done at once (201, the session) when it fits about a second of work, else
    queued as a job (202, `Location: /api/jobs/{job_id}`), which fails with the 422's
    words if the log does not reproduce and names the new session when done."""
    started = jobs.import_session(user, body.model_dump(mode="json"))
    return started_response(started, SessionOut, 201)


REPLAY = {200: {"description": "Replayed at once."}, **job_started(), **errors(404)}


@router.get("/{session_id}/replay", response_model=ReplayOut, responses=REPLAY)
def replay(session_id: str, jobs: JobsDep, user: UserDep) -> JSONResponse:
    """Re-run the log from config and seed; does it reproduce every stored query?

    Answered at once (200) when the re-run fits about a second of work; a longer one is
    a job (202, `Location: /api/jobs/{job_id}`), as `POST` starts it; the session's
    replay job still under way is given again rather than another started."""
    return started_response(jobs.replay(user, session_id), ReplayOut, 200)


@router.post("/{session_id}/replay", response_model=ReplayOut, responses=REPLAY)
def start_replay(session_id: str, jobs: JobsDep, user: UserDep) -> JSONResponse:
    """Replay the session: at once (200) when it fits about a second of work, else as a
    job (202, `Location: /api/jobs/{job_id}`)."""
    return started_response(jobs.replay(user, session_id), ReplayOut, 200)


def _attachment(filename: str) -> dict:
    return {"Content-Disposition": f'attachment; filename="{filename}"'}
