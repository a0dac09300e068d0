"""The simulator against hand-computed months of SPEC's equations."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from prefpolicy.core import CancerTreatment, random_params


def test_growth_without_dose_and_clipping_of_toxicity():
    traj = CancerTreatment(horizon=2).rollout_doses([0.0, 0.0])
    # W1 = max(0, 0 + 0.1·1.3 + 1.2·(0 − 0.5)) = max(0, −0.47) = 0
    # M1 = 1.3 + 0.15·0 − 1.2·(0 − 0.5) = 1.9 ; M2 = 1.9 + 0.6 = 2.5
    np.testing.assert_allclose(traj.tumor, [1.3, 1.9, 2.5])
    np.testing.assert_allclose(traj.toxicity, [0.0, 0.0, 0.0])
    assert traj.score() == pytest.approx(2.5)


def test_cure_is_absorbing_and_toxicity_still_grows_with_initial_tumor():
    traj = CancerTreatment(horizon=4).rollout_doses([1.0, 1.0, 1.0, 0.0])
    # M1 = 1.3 − 0.6 = 0.7;  W1 = 0.13 + 0.6 = 0.73
    # M2 = 0.7 + 0.15·0.73 − 0.6 = 0.2095;  W2 = 0.73 + 0.1·max(0.7, 1.3) + 0.6 = 1.46
    # M3 = max(0, 0.2095 + 0.219 − 0.6) = 0 (cured);  W3 = 2.19
    # M4 = 0 although a zero dose would make a living tumor grow;
    # W4 = 2.19 + 0.1·max(0, 1.3) − 0.6 = 1.72
    np.testing.assert_allclose(traj.tumor, [1.3, 0.7, 0.2095, 0.0, 0.0])
    np.testing.assert_allclose(traj.toxicity, [0.0, 0.73, 1.46, 2.19, 1.72])
    assert traj.score() == pytest.approx(2.19)


def test_initial_toxicity_floors_tumor_growth():
    traj = CancerTreatment(tumor0=1.0, toxicity0=0.5, horizon=2).rollout_doses([0.0, 0.0])
    # W1 = max(0, 0.5 + 0.1 − 0.6) = 0 ; M1 = 1 + 0.15·0.5 + 0.6 = 1.675
    # M2 uses max(W1, W0) = 0.5: 1.675 + 0.675 = 2.35
    np.testing.assert_allclose(traj.toxicity, [0.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(traj.tumor, [1.0, 1.675, 2.35])


def test_survival_follows_the_hazard_model():
    traj = CancerTreatment(horizon=2).rollout_doses([1.0, 1.0])
    lam = np.exp(-4.0 + traj.toxicity[1:] + traj.tumor[1:])
    np.testing.assert_allclose(traj.survival, [1.0, math.exp(-lam[0]), math.exp(-lam.sum())])


def test_model_parameters_are_configurable():
    env = CancerTreatment(horizon=1, b2=0.0, a1=0.0, b1=0.0)
    traj = env.rollout_doses([1.0])
    assert traj.tumor[1] == pytest.approx(1.3)
    assert traj.toxicity[1] == pytest.approx(0.0)
    assert CancerTreatment(**env.config()).config() == env.config()


def test_batch_equals_one_by_one_for_schedules_and_policies():
    env = CancerTreatment()
    rng = np.random.default_rng(7)
    doses = rng.uniform(size=(9, 12))
    batch = env.rollout_doses(doses)
    theta = random_params(rng, 9)
    closed = env.rollout(theta)
    for i in range(9):
        one = env.rollout_doses(doses[i])
        np.testing.assert_array_equal(batch.tumor[i], one.tumor)
        np.testing.assert_array_equal(batch.survival[i], one.survival)
        np.testing.assert_array_equal(closed[i].dose, env.rollout(theta[i]).dose)
    assert batch.score().shape == (9,)


def test_rollout_is_deterministic_and_draws_nothing():
    env = CancerTreatment()
    theta = random_params(np.random.default_rng(1), 5)
    first = env.rollout(theta)
    np.random.seed(123)  # noqa: NPY002 (numpy's legacy global seed must not matter)
    second = env.rollout(theta)
    for name in ("tumor", "toxicity", "dose", "survival"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


def test_random_params_are_seeded():
    a = random_params(np.random.default_rng(5), 3)
    b = random_params(np.random.default_rng(5), 3)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3, 41)


def test_trajectory_to_dict_has_month_columns():
    d = CancerTreatment(horizon=3).rollout_doses([0.1, 0.2, 0.3]).to_dict()
    assert d["month"] == [0, 1, 2, 3]
    assert d["dose"] == [0.1, 0.2, 0.3, None]
    assert len(d["tumor"]) == len(d["survival"]) == 4


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"horizon": -1}, "horizon"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": 2.5}, "horizon"),
        ({"tumor0": -0.1}, "tumor0"),
        ({"toxicity0": float("nan")}, "toxicity0"),
        ({"a3": 1.0}, "unknown model parameter"),
        ({"b1": float("inf")}, "b1"),
    ],
)
def test_bad_configuration_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CancerTreatment(**kwargs)


@pytest.mark.parametrize(
    "doses, message",
    [
        (np.full(11, 0.5), "shape"),
        (np.full((2, 3, 12), 0.5), "shape"),
        (np.r_[np.full(11, 0.5), np.nan], "NaN"),
        (np.r_[np.full(11, 0.5), 1.01], r"\[0, 1\]"),
        (np.r_[np.full(11, 0.5), -0.01], r"\[0, 1\]"),
    ],
)
def test_bad_schedules_are_refused(doses, message):
    with pytest.raises(ValueError, match=message):
        CancerTreatment().rollout_doses(doses)


@pytest.mark.parametrize("params", [np.zeros(40), np.zeros((2, 42)), np.full(41, np.nan)])
def test_bad_policy_parameters_are_refused(params):
    with pytest.raises(ValueError, match="policy parameters"):
        CancerTreatment().rollout(params)


schedules = arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 24)),
                   elements=st.floats(0.0, 1.0))


@settings(max_examples=60, deadline=None)
@given(doses=schedules, tumor0=st.floats(0.0, 5.0), toxicity0=st.floats(0.0, 5.0))
def test_properties_over_random_schedules(doses, tumor0, toxicity0):
    env = CancerTreatment(tumor0=tumor0, toxicity0=toxicity0, horizon=doses.shape[1])
    traj = env.rollout_doses(doses)
    assert np.all(traj.tumor >= 0) and np.all(traj.toxicity >= 0)
    assert np.all(np.diff(traj.survival, axis=-1) <= 0)
    assert np.all((traj.survival >= 0) & (traj.survival <= 1))  # may underflow to 0
    assert np.all(traj.score() >= max(tumor0, toxicity0))
    # once cured, always cured
    cured = traj.tumor == 0
    assert np.all(np.cumsum(cured, axis=-1)[cured] >= 1)
    assert np.all(~cured[:, :-1] | cured[:, 1:])
    for i in range(doses.shape[0]):
        np.testing.assert_array_equal(env.rollout_doses(doses[i]).toxicity, traj.toxicity[i])
