from collections.abc import Iterator
from typing import Literal

from fastapi import APIRouter, Response
from fastapi.responses import StreamingResponse
from pydantic import TypeAdapter

from ..deps import ServiceDep, UserDep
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
