"""Error bodies, for the OpenAPI documentation of each route."""

from pydantic import BaseModel, Field


class ProblemOut(BaseModel):
    loc: list[str] = Field(description="Where in the request: ('body', 'ranking', '0'), say.")
    msg: str
    type: str


class ErrorOut(BaseModel):
    detail: str = Field(description="What is wrong, in words.")
    errors: list[ProblemOut] | None = Field(
        None, description="For a malformed request, each problem found.")


MEANING = {401: "No valid API token or sign-in.",
           403: "A cross-site request, refused.",
           404: "No such session (or policy, or token).",
           409: "The request does not fit the session's current state.",
           413: "Request body too large.", 415: "Request body is not JSON.",
           422: "Invalid request; `detail` names the problem.",
           429: "Too many failed sign-ins; see Retry-After."}


def errors(*codes: int) -> dict:
    return {code: {"model": ErrorOut, "description": MEANING[code]} for code in codes}
