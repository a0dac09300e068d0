"""Schemathesis, stateful: sequences that follow the links between operations.

The links are inferred from the schema (a created or imported session's ``id``
feeds every ``/api/sessions/{session_id}`` route), so a run creates sessions,
answers, undoes, lets the emulated expert answer, exports, imports and deletes,
with generated bodies at every step.  The checks: no server error, and every
response fits its documented status codes, content type and body schema.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

schemathesis = pytest.importorskip("schemathesis")
from schemathesis.checks import (  # noqa: E402
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

from prefpolicy.api import Settings, create_app  # noqa: E402

_workdir = Path(tempfile.mkdtemp(prefix="prefpolicy-stateful-"))
app = create_app(Settings(database_url=f"sqlite:///{_workdir / 'stateful.sqlite'}"))
AUTH = {"Authorization": f"Bearer {app.state.accounts.add_user('stateful')}"}
# The session routes only: a link from the token list to a token's deletion would let a
# run revoke its own credentials.
schema = schemathesis.openapi.from_asgi("/openapi.json", app).include(path_regex="^/api/sessions")
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_schema_conformance]


class Workflow(schema.as_state_machine()):
    def get_call_kwargs(self, case):
        return {"headers": AUTH}

    def validate_response(self, response, case, additional_checks=None, **kwargs):
        case.validate_response(response, checks=CHECKS)

    def teardown(self):
        # Every run starts from an empty account, so that a run replays the same.
        from fastapi.testclient import TestClient

        with TestClient(app, headers=AUTH) as client:
            for listed in client.get("/api/sessions").json():
                client.delete(f"/api/sessions/{listed['id']}")


def test_the_links_reach_every_session_route():
    names = " ".join(dir(Workflow))
    for route in ("POST_api_sessions_session_id_answers", "POST_api_sessions_session_id_undo",
                  "POST_api_sessions_session_id_auto", "GET_api_sessions_session_id_export",
                  "POST_api_sessions_import"):
        assert route in names, route


TestWorkflow = Workflow.TestCase
TestWorkflow.settings = settings(max_examples=12, stateful_step_count=8, deadline=None,
                                 derandomize=True, suppress_health_check=list(HealthCheck))
