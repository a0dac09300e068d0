"""Error bodies, for the OpenAPI documentation of each route."""

from pydantic import BaseModel


class ErrorOut(BaseModel):
    detail: str


def errors(*codes: int) -> dict:
    meaning = {401: "No valid API token or sign-in.",
               403: "A cross-site request, refused.",
               404: "No such session (or policy, or token).",
               409: "The request does not fit the session's current state.",
               413: "Request body too large.", 415: "Request body is not JSON.",
               422: "Invalid request; `detail` names the problem.",
               429: "Too many failed sign-ins; see Retry-After."}
    return {code: {"model": ErrorOut, "description": meaning[code]} for code in codes}
