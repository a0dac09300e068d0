"""ppl-ei: the Bayesian utility with expected-improvement selection, and starting policies."""

import json
from pathlib import Path

import numpy as np
import pytest

from floats import assert_replayed
from prefpolicy.core.answers.experts import OracleExpert
from prefpolicy.core.learn.config import constant_dose_params
from prefpolicy.core.learn.defaults import DEFAULT_ROUNDS
from prefpolicy.core.learn.learner import Learner, LearnerConfig
from prefpolicy.core.model.bayes import BradleyTerryRanker
from prefpolicy.core.sim.cancer import CancerTreatment

FAST = dict(rounds=4, offspring=5)
FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "sessions-before-ppl-ei.json"


def drive(learner, expert, calls):
    while learner.n_calls < calls:
        learner.tell(expert.answer(learner.ask()))
    return learner


def test_ppl_ei_is_the_default_and_searches_wider_than_the_paper():
    assert LearnerConfig().method == "ppl-ei"
    assert LearnerConfig().budget == DEFAULT_ROUNDS["ppl-ei"] * 11 == 4400
    assert LearnerConfig(method="ppl").budget == 220  # the paper's 20 × 11
    stored = LearnerConfig(method="ppl").resolved().to_dict()
    assert (stored["rounds"], stored["C"]) == (20, 1000.0)


def test_ppl_ei_finds_the_cure_basin_where_the_paper_does_not():
    # A user relies on this: with the oracle, 20 calls of ppl-ei recommend a better
    # treatment than the constant dose 0.5 in every one of these runs.
    reference = float(CancerTreatment().rollout_doses([0.5] * 12).score())
    for seed in range(3):
        learner = drive(Learner(LearnerConfig(query_mode="archive"), seed=seed), OracleExpert(), 20)
        assert float(learner.trajectory(learner.best).score()) < reference


def test_utility_is_the_posterior_mean_of_the_bradley_terry_model():
    learner = drive(Learner(LearnerConfig(query_mode="archive", **FAST), seed=2), OracleExpert(), 6)
    n = learner.n_calls
    model = BradleyTerryRanker(prior_scale=3.0).fit(learner.demos.features[:n],
                                                    pairs=learner.constraints())
    np.testing.assert_allclose(learner.utility_weights(), model.coef_, atol=1e-10)
    np.testing.assert_allclose(learner.utility(range(n)), learner.demos.features[:n] @ model.coef_,
                               atol=1e-10)


def test_before_any_answer_the_utility_is_zero():
    learner = Learner(LearnerConfig(**FAST), seed=0)
    assert not learner.utility_weights().any()


@pytest.mark.parametrize("dose", [0.5, 0.2, 0.85])
def test_a_constant_start_gives_that_dose_every_month(dose):
    config = LearnerConfig(initial_params=constant_dose_params(dose).tolist(), **FAST)
    learner = Learner(config, seed=0)
    np.testing.assert_allclose(learner.trajectory(0).dose, dose)
    np.testing.assert_array_equal(learner.params(0), constant_dose_params(dose))


def test_theta_zero_is_the_constant_dose_one_half():
    learner = Learner(LearnerConfig(initial_params=[0.0] * 41, **FAST), seed=0)
    np.testing.assert_allclose(learner.trajectory(0).dose, 0.5)


def test_with_the_oracle_the_recommendation_never_falls_below_the_start():
    start = constant_dose_params(0.5).tolist()
    for method in ("ppl-ei", "ppl", "es"):
        learner = Learner(LearnerConfig(method=method, initial_params=start, **FAST), seed=1)
        first = float(learner.trajectory(0).score())
        drive(learner, OracleExpert(), 8)
        assert float(learner.trajectory(learner.best).score()) <= first


def test_the_start_is_kept_through_save_and_restore():
    config = LearnerConfig(initial_params=constant_dose_params(0.3).tolist(), **FAST)
    state = json.loads(json.dumps(Learner(config, seed=4).state_dict()))
    restored = Learner.from_state(state)
    assert restored.config == config
    np.testing.assert_array_equal(restored.params(0), constant_dose_params(0.3))


@pytest.mark.parametrize("kwargs, message", [
    (dict(prior_scale=0.0), "prior_scale"),
    (dict(prior_scale=-3.0), "prior_scale"),
    (dict(prior_scale=float("inf")), "prior_scale"),
    (dict(restart_share=1.5), "restart_share"),
    (dict(restart_share=-0.1), "restart_share"),
    (dict(initial_params=[0.0] * 40), "initial_params must hold 41 numbers, got 40"),
    (dict(initial_params=[0.0] * 40 + [float("nan")]), r"initial_params\[40\] must be finite"),
    (dict(initial_params=[0.0] * 40 + ["x"]), r"initial_params\[40\] must be a number"),
    (dict(initial_params="zeros"), "initial_params must be a list"),
    (dict(rounds=0), "rounds"),
])
def test_bad_ppl_ei_settings_are_refused_naming_the_setting(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**kwargs)


@pytest.mark.parametrize("dose", [0.0, 1.0, -0.2, 5e-324, 0.9999, float("nan"), True])
def test_a_constant_dose_lies_inside_zero_one(dose):
    with pytest.raises(ValueError, match=r"a constant dose lies in \[0.001, 0.999\]"):
        constant_dose_params(dose)


# ---------------------------------------------------------------- sessions recorded before ppl-ei
OLD = json.loads(FIXTURE.read_text())


@pytest.mark.parametrize("method", sorted(OLD))
def test_a_run_recorded_before_ppl_ei_replays_exactly(method):
    doc = OLD[method]
    config = LearnerConfig.from_dict(doc["session"]["config"])
    learner = Learner(config, doc["session"]["seed"])
    stored = {p["id"]: np.asarray(p["params"]) for p in doc["policies"]}
    for answer in doc["answers"]:
        learner.tell(answer["ranking"])
    assert len(learner.demos.params) == len(stored)
    for pid, params in stored.items():
        assert learner.params(pid).tobytes() == params.tobytes()


@pytest.mark.parametrize("method", sorted(OLD))
def test_a_snapshot_stored_before_ppl_ei_restores_and_continues_exactly(method):
    doc = OLD[method]
    learner = Learner.from_state(doc["learner_state_after_2"])
    for answer in doc["answers"][2:]:
        learner.tell(answer["ranking"])
    for p in doc["policies"]:
        assert learner.params(p["id"]).tobytes() == np.asarray(p["params"]).tobytes()


BEFORE_EXACT = Path(__file__).resolve().parents[2] / "fixtures" / "ppl-ei-before-exact-solver.json"


@pytest.mark.parametrize("case", json.loads(BEFORE_EXACT.read_text())["cases"],
                         ids=lambda c: c["config"]["query_mode"])
def test_ppl_ei_runs_recorded_before_the_faster_line_search_replay_bit_for_bit(case):
    learner = Learner(LearnerConfig.from_dict(case["config"]), seed=case["seed"])
    for answer in case["answers"]:
        learner.tell(answer)
    assert [[x.hex() for x in row] for row in learner.demos.params.tolist()] == case["params"]
    assert_replayed(learner.utility_weights(), case["utility"])
    assert learner.best == case["best"]
