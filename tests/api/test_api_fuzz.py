"""Schemathesis over the whole OpenAPI schema, in process and signed in.

Every operation gets generated requests, valid and invalid, sent with a
user's API token; path parameters that name a session are pointed at a real
session of that user half the time (a random id only ever meets a 404).  The
checks: no server error, and every response has a documented status code,
content type and headers, and a body that fits its schema.
"""

from __future__ import annotations

import tempfile
import zlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from factories import FAST, answer_open

schemathesis = pytest.importorskip("schemathesis")
from schemathesis.checks import (  # noqa: E402
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from prefpolicy.api import Settings, create_app  # noqa: E402

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_headers_conformance, response_schema_conformance]
EXAMPLES = 25

_workdir = Path(tempfile.mkdtemp(prefix="prefpolicy-fuzz-"))
app = create_app(Settings(database_url=f"sqlite:///{_workdir / 'fuzz.sqlite'}"))
TOKEN = app.state.accounts.add_user("fuzzer")
OWN_TOKEN_ID = app.state.accounts.tokens("fuzzer")[0]["id"]
AUTH = {"Authorization": f"Bearer {TOKEN}"}
schema = schemathesis.openapi.from_asgi("/openapi.json", app)


def real_session() -> str:
    """A session of the fuzzing user with one answer (made again if a case deleted it)."""
    from fastapi.testclient import TestClient

    with TestClient(app, headers=AUTH) as client:
        for listed in client.get("/api/sessions").json():
            if listed["n_answers"] >= 1:
                return listed["id"]
        sid = client.post("/api/sessions", json={"name": "fuzz", "seed": 1,
                                                 "settings": dict(FAST)}).json()["id"]
        answer_open(client, sid)
        return sid


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_no_server_error_and_every_response_fits_the_schema(case):
    path = case.path_parameters or {}
    coin = zlib.crc32(repr((path, case.query, case.body)).encode()) % 2
    if "session_id" in path and coin == 0:
        path["session_id"] = real_session()
        if "pid" in path:
            path["pid"] = 0
    if str(path.get("token_id")) == str(OWN_TOKEN_ID):
        path["token_id"] = OWN_TOKEN_ID + 1000  # revoking its own token would end the run
    # The work of one request is bounded by counting it (prefpolicy.service.bounds), not by a
    # clock: an `auto` of 200 answers is about 5 s of one core, and several times that
    # on a machine busy with the browser tests beside it.  The timeout only catches a
    # request that never ends.
    case.call_and_validate(headers=AUTH, checks=CHECKS, timeout=120)
