"""Creating, listing, reading and deleting sessions."""

import pytest
from fastapi.testclient import TestClient

from factories import FAST, bearer, make_client, make_session, other_user, session_body
from prefpolicy.api import schemas
from prefpolicy.core.answers.experts import EXPERT_KINDS
from prefpolicy.core.answers.queries import QUERY_MODES
from prefpolicy.core.learn.learner import METHODS
from prefpolicy.core.sim.policy import N_PARAMS


def test_create_with_defaults_then_read_it_back(client):
    response = client.post("/api/sessions", json={"name": "Ward 3", "settings": FAST})
    assert response.status_code == 201
    created = response.json()
    assert created["name"] == "Ward 3"
    assert created["patient"] == {"tumor0": 1.3, "toxicity0": 0.0}
    assert created["horizon"] == 12
    assert (created["method"], created["query_mode"], created["ranking_size"]) == \
        ("ppl-ei", "pair", 4)
    assert created["expert"] == {"kind": "human"} and created["start"] == {"kind": "random"}
    assert isinstance(created["seed"], int)  # drawn, then stored
    assert created["n_answers"] == 0 and created["n_calls"] == 1 and created["open_query_id"] == 0
    assert response.headers["Location"] == f"/api/v1/sessions/{created['id']}"
    assert client.get(response.headers["Location"]).json() == created


def test_an_emulated_expert_is_stored_with_the_parameter_in_force(client):
    created = make_session(client, expert={"kind": "emulated", "noise": {"kind": "mistake"}})
    assert created["expert"] == {"kind": "emulated", "noise": {"kind": "mistake", "epsilon": 0.1}}


def test_every_setting_is_stored(client):
    created = make_session(client, patient={"tumor0": 0.8, "toxicity0": 0.2, "a1": 0.12},
                           horizon=6, method="es", query_mode="ranking", ranking_size=3, seed=11,
                           expert={"kind": "emulated",
                                   "noise": {"kind": "stochastic", "beta": 5}})
    assert created["patient"] == {"tumor0": 0.8, "toxicity0": 0.2, "a1": 0.12}
    assert created["horizon"] == 6 and created["seed"] == 11
    assert created["config"]["patient"] == {"tumor0": 0.8, "toxicity0": 0.2, "a1": 0.12,
                                            "horizon": 6}
    assert created["config"]["rounds"] == FAST["rounds"]
    assert created["expert"] == {"kind": "emulated", "noise": {"kind": "stochastic", "beta": 5.0}}
    query = client.get(f"/api/sessions/{created['id']}/query").json()
    assert query["kind"] == "ranking"
    assert len(query["policies"][0]["trajectory"]["month"]) == 7


def test_same_seed_same_first_query(client):
    first, second = make_session(client, seed=3), make_session(client, seed=3)
    queries = [client.get(f"/api/sessions/{s['id']}/query").json() for s in (first, second)]
    assert [p["trajectory"] for p in queries[0]["policies"]] == \
        [p["trajectory"] for p in queries[1]["policies"]]


def test_list_newest_first_and_delete(client):
    ids = [make_session(client, name=f"s{k}")["id"] for k in range(3)]
    assert [s["id"] for s in client.get("/api/sessions").json()] == ids[::-1]
    assert client.delete(f"/api/sessions/{ids[1]}").status_code == 204
    assert [s["id"] for s in client.get("/api/sessions").json()] == [ids[2], ids[0]]
    for path in ("", "/query", "/history", "/export"):
        response = client.get(f"/api/sessions/{ids[1]}{path}")
        assert response.status_code == 404 and ids[1] in response.json()["detail"]
    assert client.delete(f"/api/sessions/{ids[1]}").status_code == 404


@pytest.mark.parametrize("overrides, names", [
    ({"name": ""}, "name"),
    ({"name": None}, "name"),
    ({"method": "sgd"}, "method"),
    ({"query_mode": "triple"}, "query_mode"),
    ({"horizon": 0}, "horizon"),
    ({"ranking_size": 1}, "ranking_size"),
    ({"seed": -1}, "seed"),
    ({"patient": {"tumor0": -1}}, "tumor0"),
    ({"patient": {"zeta": 1}}, "zeta"),
    ({"patient": {"horizon": 3}}, "patient.horizon"),
    ({"patient": {"a1": "x"}}, "a1"),
    ({"expert": {"kind": "robot"}}, "expert"),
    ({"expert": {"kind": "emulated", "noise": {"kind": "psychic"}}}, "noise.kind"),
    ({"expert": {"kind": "emulated", "noise": {"kind": "oracle", "beta": 2}}}, "beta"),
    ({"expert": {"kind": "emulated", "noise": {"kind": "mistake", "epsilon": 2}}}, "epsilon"),
    ({"settings": {"rounds": 3, "wobble": 1}}, "wobble"),
    ({"settings": {"rounds": 0}}, "rounds"),
    ({"settings": {"method": "es"}}, "settings.method"),
    ({"settings": {"rounds": 1000, "offspring": 100}}, "rounds × offspring"),
    ({"colour": "red"}, "colour"),
])
def test_bad_session_body_is_refused_naming_the_field(client, overrides, names):
    response = client.post("/api/sessions", json=session_body(**overrides))
    assert response.status_code == 422, response.text
    assert names in response.json()["detail"]
    assert client.get("/api/sessions").json() == []


def test_schema_choices_match_the_core():
    def choices(alias):
        return set(alias.__args__)

    assert choices(schemas.Method) == set(METHODS)
    assert choices(schemas.QueryMode) == set(QUERY_MODES)
    assert choices(schemas.NoiseKind) == set(EXPERT_KINDS)
    assert schemas.N_PARAMS == N_PARAMS


def test_openapi_documents_every_resource(client):
    assert "swagger" in client.get("/docs").text.lower()
    paths = client.get("/openapi.json").json()["paths"]
    expected = {
        "/api/v1/sessions": {"get", "post"},
        "/api/v1/sessions/{session_id}": {"get", "delete"},
        "/api/v1/sessions/{session_id}/query": {"get"},
        "/api/v1/sessions/{session_id}/answers": {"post"},
        "/api/v1/sessions/{session_id}/undo": {"post"},
        "/api/v1/sessions/{session_id}/auto": {"post"},
        "/api/v1/sessions/{session_id}/history": {"get"},
        "/api/v1/sessions/{session_id}/policies/{pid}": {"get"},
        "/api/v1/sessions/{session_id}/policies/{pid}/export": {"get"},
        "/api/v1/sessions/{session_id}/best": {"get"},
        "/api/v1/sessions/{session_id}/utility": {"get"},
        "/api/v1/sessions/{session_id}/export": {"get"},
        "/api/v1/sessions/import": {"post"},
        "/api/v1/sessions/{session_id}/replay": {"get", "post"},
        "/api/v1/sessions/{session_id}/members": {"get", "post"},
        "/api/v1/sessions/{session_id}/members/{username}": {"delete"},
        "/api/v1/sessions/{session_id}/panel": {"get"},
        "/api/v1/jobs/{job_id}": {"get"},
        "/api/v1/health": {"get"},
        "/api/v1/auth/login": {"post"},
        "/api/v1/auth/link": {"post"},
        "/api/v1/auth/logout": {"post"},
        "/api/v1/auth/me": {"get"},
        "/api/v1/tokens": {"get", "post"},
        "/api/v1/tokens/{token_id}": {"delete"},
    }
    assert {path: set(ops) for path, ops in paths.items()} == expected
    answers = paths["/api/v1/sessions/{session_id}/answers"]["post"]["responses"]
    assert {"200", "401", "404", "409", "413", "415", "422"} <= set(answers)


def test_health(client):
    assert client.get("/api/health").json() == {"status": "ok", "version": "0.1.0",
                                                "database": "sqlite"}


def test_docs_state_the_limits_in_force(tmp_path):
    with make_client(tmp_path, max_body_bytes=5000) as small:
        description = small.get("/openapi.json").json()["info"]["description"]
        assert "5000 bytes" in description and "422" in description


def test_in_memory_database():
    from prefpolicy.api import Settings, create_app

    app = create_app(Settings(database_url="sqlite://"))
    with TestClient(app, headers=bearer(app.state.accounts.add_user("solo"))) as memory:
        sid = make_session(memory)["id"]
        assert memory.post(f"/api/sessions/{sid}/auto", json={"n": 2}).json()["id"] == 2


def test_an_idempotency_key_makes_a_retried_create_return_the_first_session(client):
    key = {"Idempotency-Key": "create-7f3a"}
    body = session_body(seed=None)  # the server draws the seed: a retry must not
    first = client.post("/api/sessions", json=body, headers=key)
    again = client.post("/api/sessions", json=body, headers=key)
    assert first.status_code == again.status_code == 201
    assert again.json() == first.json() and again.headers["Idempotent-Replayed"] == "true"
    assert again.headers["Location"] == first.headers["Location"] == \
        f"/api/v1/sessions/{first.json()['id']}"
    assert "Idempotent-Replayed" not in first.headers
    assert [s["id"] for s in client.get("/api/sessions").json()] == [first.json()["id"]]
    # The same key with another body cannot be a retry.
    other = client.post("/api/sessions", json={**body, "name": "another"}, headers=key)
    assert other.status_code == 422 and "another body" in other.json()["detail"]
    # Keys are per user: another user's request with it is a request of its own.
    theirs = client.post("/api/sessions", json=body, headers={**key, **other_user(client)})
    assert theirs.status_code == 201 and theirs.json()["id"] != first.json()["id"]
    # Without a key, every request creates.
    assert client.post("/api/sessions", json=body).json()["id"] != first.json()["id"]


def test_a_refused_create_keeps_no_key(client):
    key = {"Idempotency-Key": "k1"}
    refused = session_body(patient={"horizon": 5})  # refused by the service, not the schema
    for _ in range(2):
        bad = client.post("/api/sessions", json=refused, headers=key)
        assert bad.status_code == 422 and "Idempotent-Replayed" not in bad.headers
    # The body put right, with the same key: a request of its own, not a retry.
    assert client.post("/api/sessions", json=session_body(), headers=key).status_code == 201


@pytest.mark.parametrize("key", [b"", b"a" * 256, b"has space", "é".encode()])
def test_an_idempotency_key_out_of_range_is_refused(client, key):
    response = client.post("/api/sessions", json=session_body(), headers={"Idempotency-Key": key})
    assert response.status_code == 422 and "Idempotency-Key" in response.text
    assert client.get("/api/sessions").json() == []
