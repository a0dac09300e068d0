"""Schemathesis, stateful: sequences that follow the links between operations.

The links are inferred from the schema (a created or imported session's ``id``
feeds every ``/api/v1/sessions/{session_id}`` route), so a run creates sessions,
answers, undoes, lets the emulated expert answer, exports, imports and deletes,
with generated bodies at every step.  The checks: no server error, and every
response fits its documented status codes, content type and body schema.

A second machine (``Clinic``) follows what people do, with valid and invalid
answers, and checks the state: each session holds the answers given and replays.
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

from factories import run_jobs  # noqa: E402
from prefpolicy.api import Settings, create_app  # noqa: E402
from prefpolicy.service.keys import KEY_LIFETIME  # noqa: E402

_workdir = Path(tempfile.mkdtemp(prefix="prefpolicy-stateful-"))
app = create_app(Settings(database_url=f"sqlite:///{_workdir / 'stateful.sqlite'}"))
AUTH = {"Authorization": f"Bearer {app.state.accounts.add_user('stateful')}"}
# The session routes only: a link from the token list to a token's deletion would let a
# run revoke its own credentials.
schema = schemathesis.openapi.from_asgi("/openapi.json", app).include(path_regex="^/api/v1/sessions")
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_schema_conformance]


class Workflow(schema.as_state_machine()):
    def get_call_kwargs(self, case):
        return {"headers": AUTH}

    def validate_response(self, response, case, additional_checks=None, **kwargs):
        case.validate_response(response, checks=CHECKS)

    def teardown(self):
        # Every run starts from an empty account, so that a run replays the same: no
        # session, no job still queued, no Idempotency-Key remembered.
        from fastapi.testclient import TestClient

        from prefpolicy.store.models import utcnow

        with TestClient(app, headers=AUTH) as client:
            run_jobs(client)
            for listed in client.get("/api/sessions").json():
                client.delete(f"/api/sessions/{listed['id']}")
        with app.state.service.db.write() as repo:
            repo.prune_idempotency_keys(utcnow() + KEY_LIFETIME)


def test_the_links_reach_every_session_route():
    names = " ".join(dir(Workflow))
    for route in ("POST_api_v1_sessions_session_id_answers",
                  "POST_api_v1_sessions_session_id_undo", "POST_api_v1_sessions_session_id_auto",
                  "GET_api_v1_sessions_session_id_export", "POST_api_v1_sessions_import"):
        assert route in names, route


TestWorkflow = Workflow.TestCase
TestWorkflow.settings = settings(max_examples=12, stateful_step_count=8, deadline=None,
                                 derandomize=True, suppress_health_check=list(HealthCheck))


# ---------------------------------------------------------------- a clinic's workflow
# The run above checks the schema's promises on generated steps.  This one follows what
# people do, in any order: create, answer (well or wrongly), undo, let the expert answer,
# export and import, delete; after every step each session replays bit for bit and holds
# exactly the answers the steps gave it.
from hypothesis import strategies as st  # noqa: E402
from hypothesis.stateful import (  # noqa: E402
    Bundle,
    RuleBasedStateMachine,
    consumes,
    invariant,
    rule,
)

from factories import FAST, make_client  # noqa: E402

_clinic = make_client(Path(tempfile.mkdtemp(prefix="prefpolicy-clinic-")))


def _comparable(doc: dict) -> dict:
    """An export without what a copy changes: its id, name and times."""
    keep = {k: v for k, v in doc["session"].items() if k not in ("id", "name", "created_at")}
    answers = [{k: v for k, v in a.items() if k != "answered_at"} for a in doc["answers"]]
    return {"session": keep, "policies": doc["policies"], "queries": doc["queries"],
            "answers": answers}


class Clinic(RuleBasedStateMachine):
    sessions = Bundle("sessions")

    def __init__(self):
        super().__init__()
        self.answers: dict[str, int] = {}

    @rule(target=sessions, method=st.sampled_from(["ppl-ei", "ppl", "ppl-parametric", "es"]),
          mode=st.sampled_from(["pair", "ranking", "archive"]),
          emulated=st.booleans(), seed=st.integers(0, 2**32))
    def create(self, method, mode, emulated, seed):
        expert = {"kind": "emulated"} if emulated else {"kind": "human"}
        response = _clinic.post("/api/sessions", json={
            "name": "clinic", "method": method, "query_mode": mode, "seed": seed,
            "expert": expert, "settings": FAST})
        assert response.status_code == 201, response.text
        sid = response.json()["id"]
        self.answers[sid] = 0
        return sid

    @rule(sid=sessions, order=st.randoms(use_true_random=False), tie=st.booleans())
    def answer(self, sid, order, tie):
        if sid not in self.answers:
            return
        query = _clinic.get(f"/api/sessions/{sid}/query").json()
        ids = [p["id"] for p in query["policies"]]
        order.shuffle(ids)
        ranking = [ids[:2], *[[i] for i in ids[2:]]] if tie else [[i] for i in ids]
        response = _clinic.post(f"/api/sessions/{sid}/answers",
                                json={"query_id": query["id"], "ranking": ranking})
        assert response.status_code == 200, response.text
        self.answers[sid] += 1

    @rule(sid=sessions)
    def answer_with_an_unshown_policy(self, sid):
        if sid not in self.answers:
            return
        query = _clinic.get(f"/api/sessions/{sid}/query").json()
        ranking = [[p["id"]] for p in query["policies"]][1:] + [[10**6]]
        response = _clinic.post(f"/api/sessions/{sid}/answers",
                                json={"query_id": query["id"], "ranking": ranking})
        assert response.status_code == 422, response.text

    @rule(sid=sessions)
    def undo(self, sid):
        if sid not in self.answers:
            return
        last = _clinic.get(f"/api/sessions/{sid}/query").json()["last_query_id"]
        response = _clinic.post(f"/api/sessions/{sid}/undo", json={"query_id": last or 0})
        if self.answers[sid] == 0:
            assert response.status_code == 409, response.text
        else:
            assert response.status_code == 200, response.text
            self.answers[sid] -= 1

    @rule(sid=sessions, n=st.integers(1, 3))
    def auto(self, sid, n):
        if sid not in self.answers:
            return
        response = _clinic.post(f"/api/sessions/{sid}/auto", json={"n": n})
        assert response.status_code == 200, response.text
        self.answers[sid] += n

    @rule(target=sessions, sid=sessions)
    def export_and_import(self, sid):
        if sid not in self.answers:
            return sid
        doc = _clinic.get(f"/api/sessions/{sid}/export").json()
        response = _clinic.post("/api/sessions/import", json=doc)
        assert response.status_code == 201, response.text
        copy = response.json()["id"]
        again = _clinic.get(f"/api/sessions/{copy}/export").json()
        assert _comparable(again) == _comparable(doc)
        self.answers[copy] = self.answers[sid]
        return copy

    @rule(sid=consumes(sessions))
    def delete(self, sid):
        if sid not in self.answers:
            return
        assert _clinic.delete(f"/api/sessions/{sid}").status_code == 204
        assert _clinic.get(f"/api/sessions/{sid}").status_code == 404
        del self.answers[sid]

    @invariant()
    def every_session_replays_and_holds_its_answers(self):
        for sid, n in self.answers.items():
            assert _clinic.get(f"/api/sessions/{sid}").json()["n_answers"] == n
            assert _clinic.get(f"/api/sessions/{sid}/replay").json()["identical"] is True

    def teardown(self):
        for sid in list(self.answers):
            _clinic.delete(f"/api/sessions/{sid}")


TestClinic = Clinic.TestCase
TestClinic.settings = settings(max_examples=10, stateful_step_count=12, deadline=None,
                               derandomize=True, suppress_health_check=list(HealthCheck))
