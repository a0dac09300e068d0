"""A session's panel: its owner and members, each an expert (answers) or an observer
(reads); the owner adds and removes them.

The operations behind these routes are `service/members.py`'s."""

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse

from ..deps import ServiceDep, UserDep
from ..paths import url
from ..schemas import MemberIn, MemberOut, MembersOut, PanelOut
from .errors import errors
from .jobs import created

router = APIRouter(prefix="/sessions/{session_id}", tags=["members"])


@router.get("/members", response_model=MembersOut, responses=errors(404))
def list_members(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    """The session's owner (role `owner`) and then its members, in the order they were
    added; readable by every member, with the role of the account asking (`role`)."""
    return service.members.members(user, session_id)


@router.post("/members", status_code=201, response_model=MemberOut,
             responses={201: created("member"),
                        200: {"model": MemberOut,
                              "description": "Already a member: its role, as asked now."},
                        **errors(403, 404, 409, 415, 422)})
def add_member(session_id: str, body: MemberIn, service: ServiceDep, user: UserDep
               ) -> JSONResponse:
    """Put an account on the session's panel as `expert` or `observer` (the owner only:
    403 for a member).  Safe to retry: an account that is a member already keeps its
    place, with the role asked (200; the same role changes nothing).  An unknown user
    name is 422 (`unknown-user`), the owner's own name 409 (`member-is-owner`)."""
    new, member = service.members.add(user, session_id, body.username, body.role)
    content = MemberOut.model_validate(member).model_dump(mode="json")
    headers = {"Location": url(f"/sessions/{session_id}/members/{body.username}")}
    return JSONResponse(content, status_code=201 if new else 200, headers=headers)


@router.delete("/members/{username}", status_code=204, responses=errors(403, 404, 409))
def remove_member(session_id: str, username: str, service: ServiceDep,
                  user: UserDep) -> Response:
    """Take an account off the session's panel (the owner only): it no longer sees the
    session (404).  Its answers stay in the log, with its name.  Not a member: 404."""
    service.members.remove(user, session_id, username)
    return Response(status_code=204)


@router.get("/panel", response_model=PanelOut, responses=errors(404))
def panel(session_id: str, service: ServiceDep, user: UserDep) -> dict:
    """How the panel agrees (readable by every member): per member the answers, the
    estimated rate of mistakes with its 90% interval, the agreement with the rest of the
    panel, the comparisons the others contradict and whether its answers run against the
    panel's (`flagged`); Krippendorff's alpha over the pairs two members compared, the
    pairs that split them, and the recommendation with its probability.  A session that
    weighs no answer by who gave it (not `recommend=evidence`) says why (`reason`)."""
    return service.members.panel(user, session_id)
