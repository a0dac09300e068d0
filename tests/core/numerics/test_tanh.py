"""The vectorised tanh of ``rollout="fast"`` against numpy's, and the setting that uses it."""

import numpy as np
import pytest

from factories import oracle_session
from prefpolicy.core.learn.learner import LearnerConfig
from prefpolicy.core.numerics.tanh import MAX_ABS, MAX_ULPS, tanh
from prefpolicy.core.sim import compiled
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.core.sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients
from prefpolicy.core.sim.features import BinLayout


def _fast(values):
    out = np.array(values, dtype=float)
    tanh(out)
    return out


def test_within_a_few_ulp_of_numpys_on_a_million_values():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.standard_normal(400_000) * scale for scale in (0.05, 1.0, 4.0)]
                       + [rng.uniform(-25, 25, 100_000)])
    got, ref = _fast(x), np.tanh(x)
    assert np.abs(got - ref).max() <= MAX_ABS
    assert (np.abs(got - ref) / np.spacing(np.abs(ref))).max() <= MAX_ULPS
    assert (got != ref).any()  # not numpy's bits: why the setting is not the default


def test_the_edges():
    tiny = np.geomspace(1e-308, 1e-3, 2000)
    for x in (tiny, -tiny, np.linspace(18.0, 22.0, 4001), np.array([5e-324, 1e308, 710.0])):
        ref = np.tanh(x)
        assert (np.abs(_fast(x) - ref) <= MAX_ULPS * np.spacing(np.abs(ref))).all()
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 20.0, -20.0, 19.1])
    got = _fast(special)
    np.testing.assert_array_equal(got, np.tanh(special))  # nan == nan here
    assert np.signbit(got[1]) and not np.signbit(got[0])


def test_odd_and_in_place_on_any_length():
    x = np.random.default_rng(1).standard_normal(1001) * 3
    np.testing.assert_array_equal(_fast(-x), -_fast(x))
    for n in (0, 1, 3, 7):
        np.testing.assert_array_equal(_fast(x[:n]), _fast(x)[:n])


def _envs(rng):
    yield CancerTreatment()
    yield Cohort(draw_patients(16, DEFAULT_DISTRIBUTION, rng))


def test_a_fast_rollout_is_close_to_numpys():
    rng = np.random.default_rng(2)
    for env in _envs(rng):
        theta = rng.standard_normal((3000, 41)) * 1.5
        exact = compiled.rollout(env, theta, path=True, cells=BinLayout(), peaks=True)
        fast = compiled.rollout(env, theta, path=True, cells=BinLayout(), peaks=True, fast=True)
        for name in ("tumor", "toxicity", "dose", "peaks"):
            np.testing.assert_allclose(getattr(fast, name), getattr(exact, name),
                                       rtol=1e-9, atol=1e-12)
        # A cell changes only where a state lies within rounding of a bin's edge.
        assert (fast.cells != exact.cells).mean() < 1e-4


@pytest.mark.parametrize("settings, message", [
    ({"rollout": "quick"}, "rollout must be one of exact, fast"),
    ({"rollout": "fast", "method": "ppl"}, "rollout=fast needs ppl-ei"),
])
def test_the_setting_is_checked(settings, message):
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**{"method": "ppl-ei", **settings})


def test_a_stored_config_without_the_setting_is_exact():
    stored = LearnerConfig().to_dict()
    del stored["rollout"]
    assert LearnerConfig.from_dict(stored).rollout == "exact"


def _session(config, calls, seed=3):
    return oracle_session(config, calls, seed)


@pytest.mark.parametrize("cohort", [{}, {"size": 8}])
def test_a_fast_session_is_a_function_of_its_seed_and_shows_numpys_treatments(cohort):
    config = LearnerConfig(method="ppl-ei", query_mode="archive", rounds=30, rollout="fast",
                           cohort=cohort, tolerance=0.02)
    a, b = _session(config, 8), _session(config, 8)
    np.testing.assert_array_equal(a.demos.params, b.demos.params)
    # What the expert is shown is the numpy simulator's treatment of the chosen policies.
    shown = a.treatments(range(a.n_calls))
    ref = a.env.rollout_numpy(a.demos.params[: a.n_calls])
    np.testing.assert_array_equal(shown.tumor, ref.tumor)
