"""Virtual cohorts: each patient's course is that patient's own, μ and the score are the
cohort's means, and a cohort of the session's own patient is today's session exactly."""

import numpy as np
import pytest

from prefpolicy.core import CancerTreatment, random_params
from prefpolicy.core.answers.experts import OracleExpert
from prefpolicy.core.learn.learner import Learner, LearnerConfig
from prefpolicy.core.sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients
from prefpolicy.core.sim.features import BinLayout, visitation

FIELDS = ("tumor", "toxicity", "dose", "survival")
FAST = {"rounds": 3, "offspring": 5}


def _patients(n=6, seed=1, **extra):
    return draw_patients(n, {**DEFAULT_DISTRIBUTION, **extra}, np.random.default_rng(seed))


def test_each_patient_of_a_cohort_gets_exactly_their_own_rollout():
    theta = random_params(np.random.default_rng(0), 40)
    patients = _patients(a2=(0.1, 0.2), mu1=(0.5, 1.5))
    cohort = Cohort(patients).rollout(theta)
    assert cohort.tumor.shape == (40, 6, 13) and cohort.cohort and len(cohort) == 40
    for k, patient in enumerate(patients):
        own = CancerTreatment(**patient).rollout(theta)
        for name in FIELDS:
            assert np.array_equal(getattr(cohort.patient(k), name), getattr(own, name)), name
    schedule = np.linspace(0, 1, 12)
    by_dose = Cohort(patients).rollout_doses(schedule)
    assert np.array_equal(by_dose.patient(3).tumor,
                          CancerTreatment(**patients[3]).rollout_doses(schedule).tumor)


def test_the_cohort_score_is_the_mean_of_the_patients_and_the_worst_is_their_max():
    theta = random_params(np.random.default_rng(2), 10)
    patients = _patients()
    traj = Cohort(patients).rollout(theta)
    each = np.stack([CancerTreatment(**p).rollout(theta).score() for p in patients], axis=1)
    np.testing.assert_allclose(traj.score(), each.mean(axis=1), rtol=1e-15)
    assert np.array_equal(traj.worst_score(), each.max(axis=1))
    assert np.array_equal(traj[4].patient_scores(), each[4])


def test_cohort_visitation_is_the_mean_of_the_patients_visitation():
    theta = random_params(np.random.default_rng(3), 25)
    patients = _patients(n=9)
    layout = BinLayout()
    mu = visitation(Cohort(patients).rollout(theta), layout)
    each = np.mean([visitation(CancerTreatment(**p).rollout(theta), layout) for p in patients],
                   axis=0)
    assert mu.shape == (25, layout.n_features)
    np.testing.assert_allclose(mu, each, atol=1e-15)
    np.testing.assert_allclose(mu.sum(axis=1), 1.0)


@pytest.mark.parametrize("method", ["ppl-ei", "ppl", "ppl-parametric", "es"])
def test_a_cohort_of_the_sessions_own_patient_is_todays_session_bit_for_bit(method):
    def run(cohort):
        learner = Learner(LearnerConfig(method=method, cohort=cohort, **FAST), seed=5)
        oracle = OracleExpert()
        for _ in range(6):
            learner.tell(oracle.answer(learner.ask()))
        return learner

    alone, cohort = run({}), run({"patients": [{}]})
    assert np.array_equal(alone.demos.params, cohort.demos.params)
    assert (alone.best, alone.sigma, alone.alpha) == (cohort.best, cohort.sigma, cohort.alpha)
    assert np.array_equal(alone.trajectory(alone.best).score(),
                          cohort.trajectory(cohort.best).score())


def test_a_drawn_cohort_is_a_pure_function_of_config_and_seed():
    config = LearnerConfig(cohort={"size": 8}, **FAST)
    assert config.cohort_patients(4) == config.cohort_patients(4)
    assert config.cohort_patients(4) != config.cohort_patients(5)
    patients = config.cohort_patients(4)
    assert all(0 <= p["tumor0"] <= 2 and 0 <= p["toxicity0"] <= 2 for p in patients)
    # The patients' draws come from their own generator: the learner's first policy is the
    # same with and without a cohort.
    assert np.array_equal(Learner(config, seed=4).params(0), Learner(LearnerConfig(**FAST),
                                                                       seed=4).params(0))


def test_a_cohort_learner_restores_from_its_state_and_continues_identically():
    config = LearnerConfig(cohort={"size": 4, "distribution": {"tumor0": [0.5, 1.5]}}, **FAST)
    learner, oracle = Learner(config, seed=2), OracleExpert()
    for _ in range(3):
        learner.tell(oracle.answer(learner.ask()))
    copy = Learner.from_state(learner.state_dict())
    for _ in range(3):
        answer = oracle.answer(learner.ask())
        learner.tell(answer)
        copy.tell(answer)
    assert np.array_equal(learner.demos.params, copy.demos.params)
    assert learner.trajectory(learner.best).n_patients == 4


@pytest.mark.parametrize("cohort, fragment", [
    ({"size": 0}, "cohort.size must be an integer in [1, 64]"),
    ({"size": 65}, "cohort.size must be an integer in [1, 64]"),
    ({"distribution": {"tumor0": [0, 1]}}, "cohort.size is required"),
    ({"size": 3, "distribution": {"tumor0": [2, 1]}}, "low 2 is above high 1"),
    ({"size": 3, "distribution": {"tumor0": [1]}}, "must be [low, high]"),
    ({"size": 3, "distribution": {"weight": [0, 1]}}, "not a patient setting"),
    ({"size": 3, "distribution": {"toxicity0": [-1, 1]}}, "an initial state is ≥ 0"),
    ({"patients": [{"tumor0": 1.0}, {"a9": 1.0}]}, "cohort.patients[1]: unknown model"),
    ({"patients": [{"horizon": 5}]}, "the horizon is the session's"),
    ({"size": 2, "patients": [{}]}, "cohort.size is 2 but 1 patients are given"),
    ({"seed": 1, "size": 2}, "unknown cohort setting(s): seed"),
])
def test_a_malformed_cohort_is_refused_naming_it(cohort, fragment):
    with pytest.raises(ValueError) as caught:
        LearnerConfig(cohort=cohort)
    assert fragment in str(caught.value)


def test_a_large_cohort_simulated_in_blocks_gives_every_patient_their_own_course():
    theta = random_params(np.random.default_rng(4), 150)  # 150 × 64 lanes: several blocks
    patients = _patients(n=64, seed=9)
    traj = Cohort(patients).rollout(theta)
    assert traj.tumor.shape == (150, 64, 13)
    for k in (0, 31, 63):
        own = CancerTreatment(**patients[k]).rollout(theta)
        for name in FIELDS:
            assert np.array_equal(getattr(traj.patient(k), name), getattr(own, name)), name


@pytest.mark.parametrize("method", ["ppl-ei", "ppl"])
def test_a_cohort_learner_restores_from_its_compact_state(method):
    config = LearnerConfig(method=method, cohort={"size": 3}, **FAST)
    learner, oracle = Learner(config, seed=8), OracleExpert()
    for _ in range(4):
        learner.tell(oracle.answer(learner.ask()))
    compact = learner.compact_state()
    full = learner.state_dict()
    resumed = Learner.from_state(compact, params=full["params"], answers=full["answers"])
    assert resumed.state_dict() == full
    answer = oracle.answer(learner.ask())
    learner.tell(answer)
    resumed.tell(answer)
    assert resumed.state_dict() == learner.state_dict()
