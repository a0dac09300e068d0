"""Error bodies, for the OpenAPI documentation of each route.

The refusals themselves are `service/errors.py`'s.

The client's exceptions for them are `client/errors.py`'s."""

from pydantic import BaseModel, ConfigDict, Field


class ProblemOut(BaseModel):
    loc: list[str] = Field(description="Where in the request: ('body', 'ranking', '0'), say.")
    msg: str
    type: str


class ErrorOut(BaseModel):
    """A refusal as RFC 9457 problem details (``application/problem+json``, api/problems.py)."""

    model_config = ConfigDict(extra="allow")  # the facts beside: open_query_id, limit, …

    type: str = Field(description="The kind of refusal, a stable URI: "
                                  "urn:prefpolicy:problem:<kind> (docs/service.md lists them).")
    title: str = Field(description="The kind of refusal, in words.")
    status: int = Field(description="The HTTP status.")
    detail: str = Field(description="What is wrong in this request, in words.")
    errors: list[ProblemOut] | None = Field(
        None, description="For a malformed request, each problem found.")
    open_query_id: int | None = Field(
        None, description="Where a refusal concerns a query: the session's open query.")


MEANING = {401: "No valid API token or sign-in.",
           403: "A cross-site request, refused; or what the user's role on the session "
                "does not allow (`type` says which).",
           404: "No such session (or policy, or token).",
           409: "The request does not fit the session's current state.",
           413: "Request body too large.", 415: "Request body is not JSON.",
           422: "Invalid request; `detail` names the problem.",
           429: "Too many failed sign-ins; see Retry-After."}


def errors(*codes: int) -> dict:
    return {code: {"model": ErrorOut, "description": MEANING[code],
                   "content": {"application/problem+json": {
                       "schema": {"$ref": "#/components/schemas/ErrorOut"}}}}
            for code in codes}
