"""ppl-ei sessions over the API: the default method, starting policies, bad settings,
and sessions exported before ppl-ei existed."""

import json
from pathlib import Path

import pytest

from factories import make_session, oracle_ranking

FIXTURE = Path(__file__).parent.parent / "fixtures" / "sessions-before-ppl-ei.json"


def test_a_constant_start_shows_that_dose_first(client):
    created = make_session(client, start={"kind": "constant", "dose": 0.3})
    assert created["start"] == {"kind": "constant", "dose": 0.3}
    assert created["method"] == "ppl-ei"
    first = client.get(f"/api/sessions/{created['id']}/policies/0").json()
    assert first["trajectory"]["dose"][:12] == pytest.approx([0.3] * 12)  # month 12 gets none
    assert first["params"][:40] == [0.0] * 40


def test_a_constant_start_defaults_to_half_a_dose(client):
    created = make_session(client, start={"kind": "constant"})
    assert created["start"] == {"kind": "constant", "dose": 0.5}
    assert created["config"]["initial_params"] == [0.0] * 41


def test_a_given_first_policy_through_settings(client):
    theta = [0.1] * 41
    created = make_session(client, settings={"rounds": 3, "offspring": 5, "initial_params": theta})
    assert created["start"] == {"kind": "given"}
    assert client.get(f"/api/sessions/{created['id']}/policies/0").json()["params"] == theta


def test_the_stored_config_writes_out_the_method_defaults(client):
    created = client.post("/api/sessions", json={"name": "defaults"}).json()
    # One patient: the longer search of new ppl-ei sessions; a cohort: the method's 400.
    assert created["config"]["rounds"] == 3200 and created["config"]["prior_scale"] == 3.0
    cohort = client.post("/api/sessions", json={"name": "cohort", "cohort": {"size": 4}}).json()
    assert cohort["config"]["rounds"] == 400
    # A drawn cohort: J_t on each patient's peak, offspring scored on 128 patients drawn apart
    assert (cohort["config"]["features"], cohort["config"]["simulate"]) == ("peaks", 128)
    # ... and searched for by a CMA-ES; one patient's offspring are sampled.
    assert (cohort["config"]["search"], created["config"]["search"]) == ("cma", "sample")
    given = client.post("/api/sessions", json={"name": "given",
                                               "cohort": {"patients": [{}, {}]}}).json()
    assert (given["config"]["features"], given["config"]["simulate"]) == ("visitation", None)
    assert (created["config"]["features"], created["config"]["simulate"]) == ("visitation", None)
    given = client.post("/api/sessions", json={"name": "given", "settings": {"offspring": 5}})
    assert given.json()["config"]["rounds"] == 400  # offspring set: the method's rounds
    paper = client.post("/api/sessions", json={"name": "paper", "method": "ppl"}).json()
    assert (paper["config"]["rounds"], paper["config"]["C"]) == (20, 1000.0)
    # New ppl-ei sessions confirm a pair-mode winner; the paper's ppl places as SPEC §5.
    assert (created["config"]["placement"], paper["config"]["placement"]) == ("confirm", "binary")
    assert (created["config"]["ranking_members"], paper["config"]["ranking_members"]) == \
        ("top", "spread")
    # They leave out treatments practically the same as one shown, and recommend from
    # every answer; ppl has neither.
    assert (created["config"]["tolerance"], created["config"]["recommend"]) == (0.02, "evidence")
    assert (paper["config"]["tolerance"], paper["config"]["recommend"]) == (None, "winner")
    # They simulate offspring with the vectorised tanh; the paper's ppl with numpy's.
    assert (created["config"]["rollout"], paper["config"]["rollout"]) == ("fast", "exact")
    assert cohort["config"]["rollout"] == "fast"
    chosen = client.post("/api/sessions", json={"name": "binary",
                                                "settings": {"placement": "binary"}}).json()
    assert chosen["config"]["placement"] == "binary"


@pytest.mark.parametrize("body, field", [
    ({"settings": {"prior_scale": 0}}, "prior_scale"),
    ({"settings": {"prior_scale": -1}}, "prior_scale"),
    ({"settings": {"prior_scale": "big"}}, "prior_scale"),
    ({"settings": {"restart_share": 2}}, "restart_share"),
    ({"settings": {"rollout": "quick"}}, "rollout must be one of exact, fast"),
    ({"settings": {"initial_params": [0.0] * 40}}, "initial_params must hold 41 numbers"),
    ('{"settings": {"initial_params": [%s1e999]}}' % ("0, " * 40), "initial_params[40]"),
    ({"settings": {"initial_params": [0.0] * 40 + [None]}}, r"initial_params[40]"),
    ({"start": {"kind": "constant", "dose": 1.0}}, "start.constant.dose: Input should be less than or equal to 0.999"),
    ({"start": {"kind": "constant", "dose": 0.0}}, "start.constant.dose: Input should be greater than or equal to 0.001"),
    ({"start": {"kind": "fixed"}}, "start"),
    ({"start": {"kind": "constant"}, "settings": {"initial_params": [0.0] * 41}},
     "settings.initial_params and a constant start"),
])
def test_bad_ppl_ei_settings_are_a_422_naming_the_field(client, body, field):
    before = client.get("/api/sessions").json()
    if isinstance(body, str):  # JSON text a Python dict cannot hold (a number out of range)
        response = client.post("/api/sessions", content='{"name": "bad", ' + body[1:],
                               headers={"Content-Type": "application/json"})
    else:
        response = client.post("/api/sessions", json={"name": "bad", **body})
    assert response.status_code == 422, response.text
    assert field in json.dumps(response.json())
    assert client.get("/api/sessions").json() == before


def test_a_ppl_ei_session_learns_from_a_scripted_oracle(client):
    sid = make_session(client, query_mode="ranking", start={"kind": "constant", "dose": 0.5},
                       settings={"rounds": 40})["id"]
    query = client.get(f"/api/sessions/{sid}/query").json()
    for _ in range(6):
        query = client.post(f"/api/sessions/{sid}/answers",
                            json={"query_id": query["id"], "ranking": oracle_ranking(query)}).json()
    best = client.get(f"/api/sessions/{sid}/best").json()
    start = client.get(f"/api/sessions/{sid}/policies/0").json()
    assert best["score"] < start["score"]  # better than the constant dose it started from
    assert client.get(f"/api/sessions/{sid}/replay").json()["identical"] is True


@pytest.mark.parametrize("method", ["ppl", "ppl-parametric", "es"])
def test_a_session_exported_before_ppl_ei_imports_and_replays(client, method):
    doc = json.loads(FIXTURE.read_text())[method]
    doc.pop("learner_state_after_2")
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 201, response.text
    sid = response.json()["id"]
    assert response.json()["method"] == method
    assert client.get(f"/api/sessions/{sid}/replay").json() == \
        {"identical": True, "n_answers": len(doc["answers"]), "divergence": None}
    policies = {p["id"]: p["params"] for p in doc["policies"]}
    for pid, params in policies.items():
        assert client.get(f"/api/sessions/{sid}/policies/{pid}").json()["params"] == params


BEFORE_PLACEMENT = FIXTURE.parent / "sessions-before-placement.json"
BEFORE_EVIDENCE = FIXTURE.parent / "sessions-before-evidence.json"


def _import_replays(client, doc) -> dict:
    """Import an export (which re-runs every answer), check that it replays bit for bit
    and keeps every policy, answer and query; its export again."""
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 201, response.text
    sid = response.json()["id"]
    assert client.get(f"/api/sessions/{sid}/replay").json() == \
        {"identical": True, "n_answers": len(doc["answers"]), "divergence": None}
    export = client.get(f"/api/sessions/{sid}/export").json()
    assert [p["params"] for p in export["policies"]] == [p["params"] for p in doc["policies"]]
    assert [a["ranking"] for a in export["answers"]] == [a["ranking"] for a in doc["answers"]]
    assert [q["policies"] for q in export["queries"]] == [q["policies"] for q in doc["queries"]]
    return export


@pytest.mark.parametrize("case", ["ppl-ei pair", "ppl pair", "ppl-ei ranking"])
def test_a_session_exported_before_the_placement_setting_replays_bit_for_bit(client, case):
    doc = json.loads(BEFORE_PLACEMENT.read_text())[case]
    assert "placement" not in doc["session"]["config"]
    export = _import_replays(client, doc)
    assert export["session"]["config"]["placement"] == "binary"


def test_an_unknown_placement_is_a_422_naming_the_choices(client):
    response = client.post("/api/sessions", json={"name": "x", "settings": {
        "placement": "sometimes"}})
    assert response.status_code == 422
    assert "settings.placement must be one of binary, best, confirm" in response.json()["detail"]


@pytest.mark.parametrize("case", ["ppl-ei pair", "ppl-ei ranking", "ppl pair"])
def test_a_session_exported_before_the_tolerance_and_evidence_replays_bit_for_bit(client, case):
    doc = json.loads(BEFORE_EVIDENCE.read_text())[case]
    config = doc["session"]["config"]
    assert "tolerance" not in config
    export = _import_replays(client, doc)
    assert (export["session"]["config"]["tolerance"], export["session"]["config"]["recommend"]) \
        == (None, config["recommend"])
    # The recommendation is the best of the comparisons won, as when it was recorded.
    sid = export["session"]["id"]
    best = client.get(f"/api/sessions/{sid}/best").json()
    assert best["id"] == doc["answers"][-1]["best"]
    assert best["confidence"] is None and best["confidence_text"] is None


def test_a_new_session_says_how_sure_its_recommendation_is_and_when_to_stop(client):
    sid = client.post("/api/sessions", json={"name": "stop", "seed": 3,
                                             "settings": {"rounds": 20}}).json()["id"]
    stops = []
    for _ in range(50):
        query = client.get(f"/api/sessions/{sid}/query").json()
        assert query["recommended"] in [p["id"] for p in query["policies"]] or \
            query["recommended"] < query["candidate"]
        stops.append(query["stop"])
        response = client.post(f"/api/sessions/{sid}/answers",
                               json={"query_id": query["id"], "ranking": oracle_ranking(query)})
        assert response.status_code in (200, 201), response.text
    asked = [s for s in stops if s is not None]
    assert asked and all(0 <= s["chance"] <= 1 and s["few"] == 5 for s in asked)
    said = [s for s in asked if s["can_stop"]]
    assert said, "an oracle's 50 answers never reached the stop"
    assert said[-1]["text"].startswith("You can stop: the chance that the next 5 treatments ")
    assert all(not s["text"].startswith("You can stop") for s in asked if not s["can_stop"])
    best = client.get(f"/api/sessions/{sid}/best").json()
    assert 0 < best["confidence"] <= 1
    assert best["confidence_text"].startswith("From all your answers, the probability that "
                                              "this is the best of the ")


@pytest.mark.parametrize("value", [-0.1, 0.51, "wide"])
def test_a_tolerance_outside_its_range_is_a_422_naming_it(client, value):
    response = client.post("/api/sessions", json={"name": "x", "settings": {"tolerance": value}})
    assert response.status_code == 422
    assert "tolerance" in response.json()["detail"]
