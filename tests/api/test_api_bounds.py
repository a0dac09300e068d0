"""Every number a user can send has a range; out of it is a 422 that names the field and
the range, and nothing is written.  One test per defect found by driving the server."""

import json

import numpy as np
import pytest

from factories import FAST, finished, make_session, oracle_ranking, run_jobs
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.service import bounds
from prefpolicy.service.sessions import Invalid, learner_errors


def refused(client, body, fragment):
    before = client.get("/api/sessions").json()
    response = client.post("/api/sessions", json={"name": "bounds", **body})
    assert response.status_code == 422, response.text
    assert fragment in response.json()["detail"], response.json()["detail"]
    assert client.get("/api/sessions").json() == before
    return response.json()["detail"]


@pytest.mark.parametrize("bins, fragment", [
    ({"tumor_bins": 1_000_000, "toxicity_bins": 1_000_000},
     "settings.bins.tumor_bins must be an integer in [1, 50], got 1000000"),
    ({"dose_bins": 10**12}, "settings.bins.dose_bins must be an integer in [1, 100]"),
    ({"dose_bins": 1000}, "settings.bins.dose_bins must be an integer in [1, 100], got 1000"),
    ({"tumor_bins": 50, "toxicity_bins": 50, "dose_bins": 10},
     "settings.bins gives 25000 features"),
    ({"tumor_width": 1e-300}, "settings.bins.tumor_width must be a number in [0.001, 1000]"),
])
def test_bins_that_would_cost_memory_or_minutes_are_refused(client, bins, fragment):
    refused(client, {"settings": {**FAST, "bins": bins}}, fragment)


@pytest.mark.parametrize("settings, fragment", [
    ({"sigma0": 1e308}, "settings.sigma0 must be a number in [1e-06, 100], got 1e+308"),
    ({"sigma_failures": 1e-4}, "settings.sigma_failures must be a number in [0.25, 100]"),
    ({"alpha_failures": 1e-4}, "settings.alpha_failures must be a number in [0.25, 100]"),
    ({"increase": 1e6}, "settings.increase must be a number in (1, 10]"),
    ({"alpha0": 1e300}, "settings.alpha0 must be a number in [1e-06, 1e+06]"),
    ({"C": 1e300}, "settings.C must be a number in [1e-06, 1e+06]"),
    ({"gamma": 1e300}, "settings.gamma must be a number in [1e-09, 1e+07]"),
    ({"prior_scale": 1e9}, "settings.prior_scale must be a number in [0.001, 1000]"),
    ({"tie_scale": 1e-9}, "settings.tie_scale must be a number in [0.001, 1000]"),
    ({"offspring": 10**9}, "settings.offspring must be an integer in [1, 1000]"),
    ({"initial_params": [1e200] + [0.0] * 40},
     "settings.initial_params[0] must be a number in [-1000, 1000]"),
])
def test_learner_settings_out_of_range_are_refused(client, settings, fragment):
    refused(client, {"settings": {**FAST, **settings}}, fragment)


@pytest.mark.parametrize("patient, fragment", [
    ({"a2": 1e300}, "patient.a2 must be a number in [-10, 10]"),
    ({"tumor0": 1e9}, "patient.tumor0 must be a number in [0, 100]"),
    ({"mu0": -1e9}, "patient.mu0 must be a number in [-100, 100]"),
])
def test_patients_out_of_range_are_refused(client, patient, fragment):
    refused(client, {"patient": patient, "settings": FAST}, fragment)


def test_a_session_with_the_widest_settings_can_be_answered(client):
    # The ranges are safe: a session at their edges learns without a 500.
    settings = {"rounds": 4, "offspring": 5, "sigma0": 100.0, "increase": 10.0,
                "sigma_failures": 0.25, "alpha_failures": 0.25, "alpha0": 1e6}
    sid = make_session(client, settings=settings, query_mode="archive")["id"]
    response = client.post(f"/api/sessions/{sid}/auto", json={"n": 10})
    assert response.status_code == 200, response.text


def test_auto_is_held_to_the_work_of_one_request(client):
    # Three patients × 40,000 offspring × 120 months: one proposal fits in a request, two
    # do not; auto gives the one answer and says why it stopped, as for a refit.
    # The 3 shown only, all the offspring sampled at once (a CMA-ES adds its generations).
    settings = {"rounds": 3636, "offspring": 11, "simulate": None, "search": "sample"}
    sid = make_session(client, horizon=120, cohort={"size": 3}, settings=settings)["id"]
    config = LearnerConfig(patient={"horizon": 120}, cohort={"size": 3}, **settings)
    assert bounds.max_proposals(config) == 1
    # A CMA-ES spends the same offspring in 909 generations of 44, each priced besides.
    cma = LearnerConfig(patient={"horizon": 120}, cohort={"size": 3}, **{**settings,
                                                                       "search": "cma"})
    assert bounds.proposal_ns(cma) - bounds.proposal_ns(config) == 909 * bounds.GENERATION_NS
    response = client.post(f"/api/sessions/{sid}/auto", json={"n": 5})
    assert response.status_code == 200, response.text
    assert response.json()["n_answers"] == 1
    assert response.headers["Prefpolicy-Auto-Stopped"].startswith(
        "after 1 of 5 answers: the next would take the request past the 5 s it may take (4.")
    assert response.headers["Prefpolicy-Auto-Stopped"].endswith(
        f"and its proposal simulates {bounds.proposal_work(config):,} policy-months "
        f"(about {bounds.proposal_ns(config) / 1e9:.2f} s)")


def _auto(client, sid, n):
    response = client.post(f"/api/sessions/{sid}/auto", json={"n": n})
    assert response.status_code == 200, response.text
    return response


def test_auto_budgets_each_answer_so_a_larger_n_never_gives_fewer(client):
    # Two sessions of the default settings (35,200 offspring a proposal) at the same
    # state: asking for 39 once reserved 39 proposals up front, left room for one
    # answer's refits and gave 1 answer where asking for 20 gave 20.
    sessions = [make_session(client, settings={})["id"] for _ in range(2)]
    few, many = (_auto(client, sid, n) for sid, n in zip(sessions, (20, 39), strict=True))
    assert few.json()["n_answers"] == 20 and "Prefpolicy-Auto-Stopped" not in few.headers
    given = many.json()["n_answers"]
    assert 20 < given < 39
    assert many.headers["Prefpolicy-Auto-Stopped"].startswith(
        f"after {given} of 39 answers: the next would ")


def _answers_that_fit(config, n, refits):
    """The answers an ``auto`` of ``n`` gives under the work model when each answer
    refits J_t at ``refits``' (policies, pairs)."""
    meter = bounds.AnswerMeter(config, "n")
    for given in range(n):
        try:
            meter.next_answer()
            for archive, pairs in refits:
                meter(archive, pairs)
        except bounds.OutOfBounds:
            return given
    return n


def test_a_long_default_session_gives_the_answers_that_fit_for_any_n(client):
    # After 113 answers of the default settings (some 115 policies), the refit priced
    # on top of 39 proposals reserved up front refused the first answer (a 422 for
    # n=39 where n=10 gave 10).
    sid = make_session(client, settings={})["id"]
    config = LearnerConfig.from_dict(
        client.get(f"/api/sessions/{sid}/export").json()["session"]["config"])
    assert bounds.max_proposals(config) == 39
    refits = [(115, 1), (115, 1)]
    given = [_answers_that_fit(config, n, refits) for n in (1, 10, 39, 200)]
    assert given[:2] == [1, 10] and given[2] == given[3] > 10
    assert given == sorted(given)


@pytest.mark.parametrize("cohort", [None, {"size": 16}, {"size": 64}])
def test_a_default_session_answers_its_first_auto(client, cohort):
    # As the browser app creates them (default settings) and asks (10 queries): a cohort
    # of 16 was refused, two proposals reserved up front leaving no room for its refit.
    sid = make_session(client, settings={}, **({"cohort": cohort} if cohort else {}))["id"]
    response = _auto(client, sid, 10)
    assert response.json()["n_answers"] >= 1
    if response.json()["n_answers"] < 10:
        assert response.headers["Prefpolicy-Auto-Stopped"].startswith(
            f"after {response.json()['n_answers']} of 10 answers: the next would ")


def test_the_first_auto_answer_is_allowed_where_a_ranking_of_it_is(client):
    # 4 patients × 39,864 offspring × 104 months: one proposal, 4.98 s, and its refits
    # fit a request, but not with an answer's storage and views (27 ms) on top, which
    # /answers does not count either.
    settings = {"rounds": 3624, "offspring": 11, "simulate": None, "search": "sample"}
    body = {"horizon": 104, "cohort": {"size": 4}, "settings": settings}
    config = LearnerConfig(patient={"horizon": 104}, cohort={"size": 4}, **settings)
    assert bounds.proposal_ns(config) + bounds.ANSWER_NS > bounds.MAX_REQUEST_NS
    ranked, auto = (make_session(client, **body)["id"] for _ in range(2))
    query = client.get(f"/api/sessions/{ranked}/query").json()
    response = client.post(f"/api/sessions/{ranked}/answers", json={
        "query_id": query["id"], "ranking": [[p["id"]] for p in query["policies"]]})
    assert response.status_code == 200, response.text
    assert _auto(client, auto, 3).json()["n_answers"] == 1


def exported(client, **overrides):
    sid = make_session(client, **overrides)["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 3})
    return client.get(f"/api/sessions/{sid}/export").json()


@pytest.mark.parametrize("noise", ["x", 5, [1], {"kind": "mistake", "epsilon": "x"}])
def test_import_with_a_malformed_expert_is_a_422(client, noise):
    doc = exported(client)
    doc["session"]["expert"] = {"kind": "emulated", "noise": noise}
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 422, response.text
    assert response.json()["detail"].startswith("session.expert noise")


def test_import_of_an_expert_that_is_not_an_object_is_a_422(client):
    doc = exported(client)
    doc["session"]["expert"] = ["emulated"]
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 422
    assert response.json()["detail"] == "session.expert: Input should be a valid dictionary"


@pytest.mark.parametrize("method, horizon", [("es", 1000), ("ppl", 100_000), ("ppl", 10**6)])
def test_import_is_held_to_the_creation_limits(client, method, horizon):
    # An ES export still "reproduces" at any horizon (its proposals do not depend on it),
    # and a PPL one would be re-run at that horizon before being refused: both are
    # refused by the bounds, before anything is simulated.
    doc = exported(client, method=method, settings=FAST)
    doc["session"]["config"]["patient"]["horizon"] = horizon
    before = client.get("/api/sessions").json()
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 422
    assert response.json()["detail"] == (f"session.config.patient.horizon must be an integer "
                                         f"in [1, 120], got {horizon}")
    assert client.get("/api/sessions").json() == before


def test_an_imports_simulation_is_bounded_by_its_answers_alone(client):
    doc = exported(client, horizon=120, settings={"rounds": 454, "offspring": 11})
    # More proposals than one request could simulate (their content never matters: the
    # work is counted before the log is read): a job re-runs them, each within what an
    # answer may take, so the simulation refuses only what the answer limit does.
    per_proposal = 454 * 11 * 120
    config = LearnerConfig(patient={"horizon": 120}, rounds=454, offspring=11)
    assert bounds.proposal_work(config) == per_proposal
    n = bounds.max_work(config) // per_proposal + 1
    bounds.check_work(config, bounds.MAX_IMPORT_ANSWERS + 1, "answers",
                      bounds.MAX_IMPORT_SIMULATION_NS)
    doc["answers"] = [dict(doc["answers"][0], seq=k, query_id=k) for k in range(n)]
    doc["queries"] = [dict(doc["queries"][0], id=k) for k in range(n + 1)]
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 202, response.text
    run_jobs(client)
    job = client.get(response.headers["Location"]).json()
    assert job["state"] == "failed"  # its answers were copies: query 1 differs
    assert job["error"].startswith("This file does not reproduce its session at query 1")


def test_an_arithmetic_failure_of_the_learner_is_a_refusal_naming_it():
    with pytest.raises(Invalid, match="FloatingPointError: overflow"):
        with learner_errors(), np.errstate(over="raise"):
            np.exp(np.array([1000.0]))


def test_the_readme_lists_every_range():
    readme = (bounds.__file__.rsplit("/backend/", 1)[0] + "/docs/learner.md")  # the ranges table
    text = open(readme, encoding="utf-8").read()
    for name, where in bounds.table():
        assert f"| `{name}` | {where} |" in text, name


def test_every_learner_setting_has_a_range():
    from dataclasses import fields

    from prefpolicy.core.learn.config import LearnerConfig
    from prefpolicy.core.learn.table import specs

    # Every number of the table (the names, choices and structures have no range).
    kinds = {name: s.kind for name, s in specs(LearnerConfig).items()}
    assert set(kinds) == {f.name for f in fields(LearnerConfig)}
    numeric = {name for name, kind in kinds.items() if kind in ("integer", "number")}
    assert numeric == set(bounds.SETTINGS)
    assert json.dumps(bounds.table())  # plain data


# A ppl session whose refits the work model prices high: 5,000 visitation features, and
# every pair of the archive in C after each answer.
COSTLY_FITS = {"method": "ppl", "query_mode": "archive",
               "settings": {**FAST, "solver": "liblinear",
                            "bins": {"tumor_bins": 50, "toxicity_bins": 10, "dose_bins": 10}}}


def test_auto_stops_before_a_refit_beyond_the_work_of_one_request(client):
    sid = make_session(client, **COSTLY_FITS)["id"]
    response = client.post(f"/api/sessions/{sid}/auto", json={"n": 200})
    assert response.status_code == 200, response.text
    given = response.json()["n_answers"]
    assert 10 < given < 200
    stopped = response.headers["Prefpolicy-Auto-Stopped"]
    assert stopped.startswith(f"after {given} of 200 answers: the next would refit the utility")
    assert "beyond the 5 s one request may take" in stopped
    # What was given is whole: the session answers on, in a new request.
    replayed = finished(client, client.get(f"/api/sessions/{sid}/replay"), 200)
    assert replayed["identical"] is True
    assert client.post(f"/api/sessions/{sid}/auto", json={"n": 1}).status_code == 200


def test_a_session_grown_past_one_requests_refits_imports_back(client):
    sid = make_session(client, **COSTLY_FITS)["id"]
    for _ in range(3):  # each request has its own budget; together they exceed one
        client.post(f"/api/sessions/{sid}/auto", json={"n": 200})
    doc = client.get(f"/api/sessions/{sid}/export").json()
    response = client.post("/api/sessions/import", json=doc)
    # Re-run as a job, each answer within what it took when given: the server's own
    # export imports back, whatever its length.
    assert response.status_code == 202, response.text
    copy = finished(client, response)
    assert copy["n_answers"] == len(doc["answers"])
    assert client.get(f"/api/sessions/{copy['id']}/query").json()["policies"] == \
        client.get(f"/api/sessions/{sid}/query").json()["policies"]


def test_the_work_model_counts_every_refit():
    config = bounds.LearnerConfig(method="ppl", solver="liblinear")
    meter = bounds.FitMeter(config, "answers", reserved_ns=1_000)
    meter(10, 45)
    meter(11, 55)
    assert meter.fits == 2
    assert meter.ns == 1_000 + bounds.fit_ns(config, 10, 45) + bounds.fit_ns(config, 11, 55)
    assert bounds.fit_ns(config, 11, 55) == bounds.FIT_NS_FIXED + 150 * 55 * 490
    assert bounds.fit_ns(bounds.LearnerConfig(method="es"), 100, 4950) == 0
    with pytest.raises(bounds.OutOfBounds, match="on 400 policies and 79,800 pairs"):
        bounds.FitMeter(bounds.LearnerConfig(method="ppl-parametric", solver="liblinear"),
                        "ranking")(400, 79_800)


def test_the_exact_solver_is_priced_by_its_own_model_and_its_fallback_above_certain_c():
    exact = bounds.LearnerConfig(method="ppl")
    assert exact.solver == "exact"
    assert bounds.fit_ns(exact, 400, 79_800) == (
        bounds.FIT_NS_FIXED + bounds.FIT_NS_EXACT_PAIR * 79_800 + 2 * 400 ** 3)
    # Far below liblinear's model on a full order of 400: the archive can grow further.
    assert bounds.fit_ns(exact, 400, 79_800) < bounds.fit_ns(
        bounds.LearnerConfig(method="ppl", solver="liblinear"), 400, 79_800) / 10
    # A C where certification may fail costs the liblinear fallback on top.
    huge_c = bounds.LearnerConfig(method="ppl", C=1e6)
    assert bounds.fit_ns(huge_c, 400, 79_800) == bounds.fit_ns(exact, 400, 79_800) + (
        150 * 79_800 * 490)
    first = bounds.LearnerConfig(method="ppl-parametric", solver_revision=1)
    bounds.FitMeter(first, "ranking")(300, 44_850)
    with pytest.raises(bounds.OutOfBounds, match="on 400 policies"):
        bounds.FitMeter(first, "ranking")(400, 79_800)
    # Revisions 2, 3 and 4 are priced by their own, lower model: 400 fits, 700 does not.
    latest = bounds.LearnerConfig(method="ppl-parametric")
    assert latest.solver_revision == 4
    bounds.FitMeter(latest, "ranking")(400, 79_800)
    with pytest.raises(bounds.OutOfBounds, match="on 700 policies"):
        bounds.FitMeter(latest, "ranking")(700, 244_650)


def test_auto_counts_each_answers_own_cost_and_stops_before_five_seconds_of_them(client):
    # Binary placement: a loser's further answers refit nothing, so that the answers' own
    # cost is most of what stops the run (with placement="confirm" nearly every answer
    # refits J_t, and the refits stop it at about 125).
    sid = make_session(client, settings={"rounds": 1, "offspring": 1,
                                         "placement": "binary"})["id"]
    response = client.post(f"/api/sessions/{sid}/auto", json={"n": 200})
    assert response.status_code == 200, response.text
    per_answer = bounds.ANSWER_NS + bounds.PATIENT_ANSWER_NS
    # The answers' own cost alone allows 196; the refits of J_t take some more.
    assert 150 < response.json()["n_answers"] <= bounds.MAX_REQUEST_NS // per_answer < 200
    assert "each answer costs about 25 ms" in response.headers["Prefpolicy-Auto-Stopped"]


def test_a_new_session_gets_the_latest_solver_revision_and_may_ask_for_the_first(client):
    latest = make_session(client, method="ppl", settings=FAST)
    doc = client.get(f"/api/sessions/{latest['id']}/export").json()
    assert doc["session"]["config"]["solver"] == "exact"
    assert doc["session"]["config"]["solver_revision"] == 4
    first = make_session(client, method="ppl", settings={**FAST, "solver_revision": 1})
    doc = client.get(f"/api/sessions/{first['id']}/export").json()
    assert doc["session"]["config"]["solver_revision"] == 1
    refused(client, {"method": "ppl", "settings": {**FAST, "solver_revision": 5}},
            "solver_revision")


def test_a_session_holds_at_most_the_answers_an_import_takes(client, monkeypatch):
    # The cap (10,000) is what keeps every export importable; at 3 it is reached here.
    from prefpolicy.service import sessions

    monkeypatch.setattr(sessions, "MAX_SESSION_ANSWERS", 3)
    sid = make_session(client)["id"]
    response = client.post(f"/api/sessions/{sid}/auto", json={"n": 5})
    assert response.status_code == 200 and response.json()["n_answers"] == 3
    assert "holds 3 answers, the most a session may" in response.headers[
        "Prefpolicy-Auto-Stopped"]
    query = response.json()
    refused = client.post(f"/api/sessions/{sid}/answers",
                          json={"query_id": query["id"], "ranking": oracle_ranking(query)})
    assert refused.status_code == 409 and "the most a session may" in refused.json()["detail"]
    assert client.post(f"/api/sessions/{sid}/auto", json={"n": 1}).status_code == 409
    assert len(client.get(f"/api/sessions/{sid}/history").json()["entries"]) == 3
