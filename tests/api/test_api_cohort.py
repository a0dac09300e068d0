"""Cohort sessions through the API: the patients, the fan of every treatment, the
cohort's figures, replay and export → import, and refusals that name the field."""

import numpy as np
import pytest

from factories import answer_open, make_session
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.service.errors import Invalid
from prefpolicy.service.records import _check_finite


def _ranked(query):
    return [[p["id"]] for p in sorted(query["policies"], key=lambda p: p["outcome"]["score"])]


def test_a_cohort_session_shows_every_treatment_as_a_fan_over_its_patients(client):
    session = make_session(client, cohort={"size": 6})
    cohort = session["cohort"]
    assert cohort["size"] == 6 and cohort["spec"] == {"size": 6}
    assert all(0 <= p["tumor0"] <= 2 and 0 <= p["toxicity0"] <= 2 for p in cohort["patients"])
    query = client.get(f"/api/sessions/{session['id']}/query").json()
    for shown in query["policies"]:
        fan, out = shown["cohort"], shown["outcome"]
        assert fan["size"] == 6 and len(fan["patients"]) == 6
        for name in ("tumor", "toxicity", "survival"):
            low, mid, high = (np.array(fan["band"][name][k]) for k in ("p10", "p50", "p90"))
            assert np.all(low <= mid) and np.all(mid <= high)
            assert mid.tolist() == shown["trajectory"][name]  # the line drawn is the median
        # Each patient's course is that patient's own treatment by this policy.
        params = client.get(f"/api/sessions/{session['id']}/policies/{shown['id']}").json()
        for patient, given in zip(fan["patients"], cohort["patients"], strict=True):
            own = CancerTreatment(**given).rollout(np.array(params["params"]))
            assert patient["trajectory"]["tumor"] == own.tumor.tolist()
            assert patient["outcome"]["score"] == float(own.score())
        scores = [p["outcome"]["score"] for p in fan["patients"]]
        assert out["patients"] == 6
        assert out["score"] == pytest.approx(np.mean(scores), rel=1e-12)
        assert out["worst_score"] == max(scores) == scores[fan["worst"]]
        assert out["worst_patient"] == fan["worst"]
        assert out["tail_score"] == pytest.approx(np.mean(sorted(scores)[-2:]), rel=1e-12)
        assert "over 6 patients" in out["summary"] and "worst patient" in out["summary"]
    reference = query["reference"]
    assert reference["cohort"]["size"] == 6 and reference["outcome"]["patients"] == 6


def test_a_cohort_session_replays_exports_and_imports_bit_for_bit(client):
    sid = make_session(client, cohort={"size": 4, "distribution": {"tumor0": [0.5, 1.5],
                                                                    "a2": [0.1, 0.2]}})["id"]
    for _ in range(4):
        answer_open(client, sid, _ranked)
    assert client.get(f"/api/sessions/{sid}/replay").json()["identical"] is True
    doc = client.get(f"/api/sessions/{sid}/export").json()
    assert doc["session"]["config"]["cohort"]["distribution"]["a2"] == [0.1, 0.2]
    copy = client.post("/api/sessions/import", json=doc)
    assert copy.status_code == 201, copy.text
    copy = copy.json()
    assert copy["cohort"]["patients"] == client.get(f"/api/sessions/{sid}").json()[
        "cohort"]["patients"]
    best = client.get(f"/api/sessions/{sid}/best").json()
    assert best["cohort"]["size"] == 4 and "mean peak" in best["comparison"]
    out, ref = best["outcome"], best["reference"]["outcome"]
    assert (f"worst fifth {out['tail_score']:.2f} vs {ref['tail_score']:.2f}; worst patient "
            f"{out['worst_score']:.2f} vs {ref['worst_score']:.2f}") in best["comparison"]
    assert client.get(f"/api/sessions/{copy['id']}/best").json()["params"] == best["params"]
    # The policy file names the cohort it was learned for.
    policy = client.get(f"/api/sessions/{sid}/policies/{best['id']}/export").json()
    assert len(policy["cohort"]["patients"]) == 4


def test_a_cohort_of_the_sessions_patient_is_the_single_patient_session(client):
    alone = make_session(client)
    cohort = make_session(client, cohort={"patients": [{}]})
    for sid in (alone["id"], cohort["id"]):
        for _ in range(3):
            answer_open(client, sid, _ranked)
    a, c = (client.get(f"/api/sessions/{s['id']}/best").json() for s in (alone, cohort))
    assert a["params"] == c["params"] and a["trajectory"] == c["trajectory"]


@pytest.mark.parametrize("cohort, fragment", [
    ({"size": 0}, "cohort.size"),
    ({"size": 65}, "cohort.size"),
    ({"size": 3, "distribution": {"tumor0": [2, 1]}}, "cohort.distribution.tumor0: low 2"),
    ({"size": 3, "distribution": {"tumor0": [1]}}, "cohort.distribution.tumor0"),
    ({"size": 3, "distribution": {"weight": [0, 1]}}, "cohort.distribution.weight"),
    ({"size": 3, "distribution": {"a2": [0, 1000]}}, "cohort.distribution.a2 (high)"),
    ({"patients": [{"tumor0": 500}]}, "cohort.patients[0].tumor0"),
    ({"patients": [{}] * 65}, "cohort.patients"),
    ({"size": 2, "patients": [{}]}, "cohort.size is 2 but 1"),
])
def test_a_malformed_cohort_is_a_422_naming_the_field(client, cohort, fragment):
    response = client.post("/api/sessions", json={"name": "x", "cohort": cohort})
    assert response.status_code == 422
    assert fragment in str(response.json()["detail"])
    assert client.get("/api/sessions").json() == []


def test_settings_cannot_carry_the_cohort(client):
    response = client.post("/api/sessions", json={"name": "x", "settings": {"cohort": {}}})
    assert response.status_code == 422


def test_a_patient_of_the_cohort_whose_model_diverges_is_named():
    finite = {"tumor": [1.0, 2.0], "toxicity": [0.0, 0.1], "survival": [1.0, 0.9]}
    diverging = {"tumor": [1.0, float("inf")], "toxicity": [0.0, 0.1], "survival": [1.0, 0.0]}
    traj = {"patients": 2, **{k: [finite[k], diverging[k]] for k in finite}}
    with pytest.raises(Invalid, match="the model of cohort patient 1 diverges under policy 3"):
        _check_finite([{"pid": 3, "score": 1.0, "trajectory": traj}])


def test_a_cohort_whose_proposals_would_cost_too_much_is_refused_at_creation(client):
    response = client.post("/api/sessions", json={
        "name": "x", "horizon": 120, "cohort": {"size": 64},
        "settings": {"rounds": 500, "offspring": 10}})
    assert response.status_code == 422
    # A drawn cohort's offspring are scored on 128 patients simulated apart, and the 64 shown.
    assert ("settings.simulate (128 simulated patients and the 64 shown (the tolerance's check)) "
            "× rounds × offspring × horizon is 115,200,000") in response.json()["detail"]
    response = client.post("/api/sessions", json={
        "name": "x", "horizon": 120, "cohort": {"size": 64},
        "settings": {"rounds": 500, "offspring": 10, "simulate": None}})
    assert response.status_code == 422
    assert "cohort.size" in response.json()["detail"]
    assert "64 patients × rounds × offspring × horizon is 38,400,000" in response.json()["detail"]


def test_an_emulated_expert_judges_a_cohort_by_the_criterion_the_session_sets(client):
    criteria = {"mean": "score", "worst": "worst_score", "cvar20": "tail_score"}
    for criterion, figure in criteria.items():
        sid = make_session(client, cohort={"size": 6}, query_mode="ranking", seed=3,
                           expert={"kind": "emulated",
                                   "noise": {"kind": "oracle", "criterion": criterion}})["id"]
        assert client.get(f"/api/sessions/{sid}").json()["expert"]["noise"]["criterion"] == \
            criterion
        for _ in range(3):
            query = client.get(f"/api/sessions/{sid}/query").json()
            figures = {p["id"]: p["outcome"][figure] for p in query["policies"]}
            response = client.post(f"/api/sessions/{sid}/auto", json={"n": 1})
            assert response.status_code == 200, response.text
            ranking = client.get(f"/api/sessions/{sid}/history").json()["entries"][-1]["ranking"]
            ordered = [figures[level[0]] for level in ranking]
            assert ordered == sorted(ordered), (criterion, ranking, figures)
        assert client.get(f"/api/sessions/{sid}/replay").json()["identical"] is True


def test_an_unknown_criterion_is_refused_naming_the_choices(client):
    response = client.post("/api/sessions", json={
        "name": "x", "cohort": {"size": 4},
        "expert": {"kind": "emulated", "noise": {"kind": "oracle", "criterion": "median"}}})
    assert response.status_code == 422
    text = response.text
    assert "criterion" in text and all(c in text for c in ("mean", "worst", "cvar20")), text


def test_a_cohort_session_on_peaks_and_simulated_patients_replays_and_imports(client):
    settings = {"features": "peaks", "simulate": 12, "rounds": 20}
    sid = make_session(client, cohort={"size": 4}, settings=settings)["id"]
    for _ in range(4):
        answer_open(client, sid, _ranked)
    config = client.get(f"/api/sessions/{sid}").json()["config"]
    assert (config["features"], config["simulate"]) == ("peaks", 12)
    assert client.get(f"/api/sessions/{sid}/replay").json()["identical"] is True
    copy = client.post("/api/sessions/import", json=client.get(f"/api/sessions/{sid}/export").json())
    assert copy.status_code == 201, copy.text
    best = client.get(f"/api/sessions/{sid}/best").json()
    assert client.get(f"/api/sessions/{copy.json()['id']}/best").json()["params"] == best["params"]
    # J_t weighs peak levels, not the cells the visitation view draws: it says so.
    utility = client.get(f"/api/sessions/{sid}/utility").json()
    assert utility["weights"] is None and "peak" in utility["reason"]


@pytest.mark.parametrize("body, fragment", [
    ({"cohort": {"size": 4}, "settings": {"simulate": 257}}, "simulate"),
    ({"cohort": {"size": 4}, "settings": {"simulate": 0}}, "simulate"),
    ({"settings": {"simulate": 32}}, "simulate needs a cohort drawn"),
    ({"cohort": {"size": 4}, "settings": {"features": "cells"}},
     "features must be one of visitation, peaks"),
    ({"cohort": {"size": 4}, "method": "ppl", "settings": {"features": "peaks"}},
     "features=peaks needs ppl-ei"),
    ({"cohort": {"size": 64}, "settings": {"simulate": 256, "rounds": 3000}},
     "settings.simulate (256 simulated patients and the 64 shown (the tolerance's check)) × "),
])
def test_bad_cohort_learning_settings_are_a_422_naming_them(client, body, fragment):
    response = client.post("/api/sessions", json={"name": "x", **body})
    assert response.status_code == 422
    assert fragment in str(response.json()["detail"])
    assert client.get("/api/sessions").json() == []
