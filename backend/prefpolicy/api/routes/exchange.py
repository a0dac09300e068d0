from typing import Literal

from fastapi import APIRouter, Response

from ..deps import ServiceDep, UserDep
from ..schemas import ExportDoc, ReplayOut, SessionOut
from .errors import errors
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
             responses={201: session_links(), **errors(413, 415, 422)})
def import_session(body: ExportDoc, service: ServiceDep, user: UserDep) -> dict:
    """Rebuild a session from its JSON export; refused (422) unless its log reproduces it."""
    return service.exchange.import_session(user, body.model_dump())


@router.get("/{session_id}/replay", response_model=ReplayOut, responses=errors(404))
def replay(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    """Re-run the log from config and seed; does it reproduce every stored query?"""
    return service.replay(user, session_id)


def _attachment(filename: str) -> dict:
    return {"Content-Disposition": f'attachment; filename="{filename}"'}
