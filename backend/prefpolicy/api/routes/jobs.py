"""Jobs: long work (a replay, an import) run outside the request that started it.

The jobs themselves are `service/jobs.py`'s; `bench/jobs.py` measures them."""

from collections.abc import Callable

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from ...service.jobs import Started
from ..deps import JobsDep, UserDep
from ..paths import url
from ..schemas import JobOut
from .errors import ErrorOut, errors

router = APIRouter(prefix="/jobs", tags=["jobs"])
GET_JOB = "get_job"


@router.get("/{job_id}", response_model=JobOut, responses=errors(404))
def get_job(job_id: str, jobs: JobsDep, user: UserDep) -> dict:
    """A job's state and progress (``done`` of ``total`` answers re-run), its result once
    done, or why it failed; another user's job is 404."""
    return jobs.get(user, job_id)


def job_started() -> dict:
    """The OpenAPI entries of a 202 (the job, where to follow it, and the link there)
    and of the 429 of a user with too many jobs under way."""
    return {429: {"model": ErrorOut, "description": "Too many of the user's jobs are queued "
                  "or running; see Retry-After.",
                  "headers": {"Retry-After": {"description": "Seconds to wait.",
                                              "schema": {"type": "string"}}}},
            202: {"model": JobOut, "description": "Too long for one request: queued as a "
                  "job; follow `Location` (GET /api/v1/jobs/{job_id}).",
                  "headers": {"Location": {"description": "The job's address.",
                                           "schema": {"type": "string"}}},
                  "links": {"Job": {"operationId": GET_JOB,
                                    "parameters": {"job_id": "$response.body#/id"}}}}}


def started_reply(started: Started, model: type[BaseModel], status: int,
                  location: Callable[[dict], str] | None = None) -> tuple[int, dict, dict]:
    """(``status``, the result of work done at once, its ``location(result)`` as the
    ``Location`` if given), or (202, the job, its ``Location``)."""
    if started.job is None:
        content = model.model_validate(started.result).model_dump(mode="json")
        return status, content, {} if location is None else {"Location": location(content)}
    job = JobOut.model_validate(started.job)
    return 202, job.model_dump(mode="json"), {"Location": url(f"/jobs/{job.id}")}


def created(what: str) -> dict:
    """The OpenAPI entry of a 201's ``Location`` header: the address of ``what``."""
    return {"headers": {"Location": {"description": f"The new {what}'s address.",
                                     "schema": {"type": "string"}}}}


def started_response(started: Started, model: type[BaseModel], status: int) -> JSONResponse:
    """:func:`started_reply` as a response."""
    code, content, headers = started_reply(started, model, status)
    return JSONResponse(content, status_code=code, headers=headers)
