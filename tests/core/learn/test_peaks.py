"""J_t on each patient's peak (features="peaks") and the patients the self-training
simulates (simulate): what a cohort session learns its policy on."""

import numpy as np
import pytest

from factories import oracle_session
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.core.sim.features import PEAK_LEVELS, PEAK_WIDTH, peak_features, peak_levels
from prefpolicy.core.sim.policy import N_PARAMS


def test_a_linear_utility_on_the_levels_is_the_mean_peak():
    rng = np.random.default_rng(0)
    peaks = rng.uniform(0, 12, (50, 16))
    x = peak_levels(peaks)
    assert x.shape == (50, PEAK_LEVELS)
    # Equal weights of one width each: the mean of the peaks (capped at the last level).
    np.testing.assert_allclose(x @ np.full(PEAK_LEVELS, PEAK_WIDTH),
                               np.minimum(peaks, PEAK_LEVELS * PEAK_WIDTH).mean(axis=1))
    # Each level is a share of the patients, falling with the level.
    assert (x >= 0).all() and (x <= 1).all() and (np.diff(x, axis=1) <= 0).all()


def test_peak_features_of_a_cohort_and_of_one_patient():
    cohort = LearnerConfig(cohort={"size": 8}).simulator(3)
    theta = np.random.default_rng(1).standard_normal((4, N_PARAMS))
    traj = cohort.rollout(theta)
    np.testing.assert_allclose(peak_features(traj) @ np.full(PEAK_LEVELS, PEAK_WIDTH),
                               np.minimum(traj.patient_scores(), 10).mean(axis=1))
    one = LearnerConfig().simulator(0).rollout(theta)
    assert peak_features(one).shape == (4, PEAK_LEVELS)


@pytest.mark.parametrize("settings, message", [
    ({"features": "cells"}, "features must be one of visitation, peaks"),
    ({"features": "peaks", "method": "ppl"}, "features=peaks needs ppl-ei"),
    ({"simulate": 0}, r"simulate must be an integer in \[1, 256\]"),
    ({"simulate": 257}, r"simulate must be an integer in \[1, 256\]"),
    ({"simulate": 32.5}, "simulate must be an integer"),
    ({"simulate": 32, "method": "ppl"}, "simulate=32 needs ppl-ei"),
    ({"simulate": 32, "cohort": {}}, "simulate needs a cohort drawn"),
    ({"simulate": 32, "cohort": {"patients": [{"tumor0": 1.0}]}}, "simulate needs a cohort drawn"),
])
def test_settings_are_checked(settings, message):
    base = {"method": "ppl-ei", "cohort": {"size": 8}}
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**{**base, **settings})


def test_a_stored_config_without_the_settings_reads_the_papers_features():
    stored = LearnerConfig(cohort={"size": 8}).to_dict()
    del stored["features"], stored["simulate"]
    config = LearnerConfig.from_dict(stored)
    assert config.features == "visitation" and config.simulate is None


def _session(config, calls, seed=4):
    return oracle_session(config, calls, seed)


def test_simulated_patients_are_drawn_apart_from_the_shown_ones():
    config = LearnerConfig(method="ppl-ei", cohort={"size": 8}, simulate=24)
    shown, simulated = config.simulator(7), config.self_training_simulator(7)
    assert simulated.cohort_size == 24
    assert not np.isin(simulated.coefficients()[0], shown.coefficients()[0]).any()
    # The same seed, the same patients; the shown cohort is the one without the setting.
    np.testing.assert_array_equal(simulated.coefficients(),
                                  config.self_training_simulator(7).coefficients())
    plain = LearnerConfig(method="ppl-ei", cohort={"size": 8})
    np.testing.assert_array_equal(plain.simulator(7).coefficients(), shown.coefficients())
    assert plain.self_training_simulator(7) is None


@pytest.mark.parametrize("settings", [
    {"features": "peaks", "prior_scale": 3.0, "simulate": 24, "tolerance": 0.02},
    {"features": "peaks"},
    {"simulate": 24},
])
def test_a_session_on_peaks_or_simulated_patients_is_a_function_of_its_seed(settings):
    config = LearnerConfig(method="ppl-ei", query_mode="archive", cohort={"size": 8},
                           rounds=20, **settings)
    a, b = _session(config, 8), _session(config, 8)
    np.testing.assert_array_equal(a.demos.params, b.demos.params)
    n_features = PEAK_LEVELS if settings.get("features") == "peaks" else 490
    assert a.utility_weights().shape == (n_features,)
    # J_t is fitted on the shown cohort's treatments.
    shown = a.treatments(range(a.n_calls))
    expected = peak_features(shown) if settings.get("features") == "peaks" else None
    if expected is not None:
        np.testing.assert_array_equal(a.demos.features[: a.n_calls], expected)


def test_the_compiled_peaks_give_the_trajectories_expected_improvement():
    config = LearnerConfig(method="ppl-ei", query_mode="archive", cohort={"size": 8},
                           rounds=20, features="peaks", simulate=24)
    learner = _session(config, 6)
    kids = learner.demos.params[learner.best] + 0.5 * np.random.default_rng(2).standard_normal(
        (50, N_PARAMS))
    value = learner.proposer.score(learner, kids)
    env = learner.proposer.simulated
    from prefpolicy.core.model.bayes import expected_improvement
    reference = peak_features(env.rollout(learner.demos.params[learner.best][None]))[0]
    mean, std = learner.utility_model.posterior_.difference_moments(peak_features(env.rollout(kids)),
                                                      reference)
    np.testing.assert_allclose(value, expected_improvement(mean, std), rtol=1e-12, atol=1e-15)
