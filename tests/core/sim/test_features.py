"""μ(π): the state-action visitation features."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from prefpolicy.core import BinLayout, CancerTreatment, random_params, visitation


def test_default_layout_has_490_features_with_readable_ranges():
    layout = BinLayout()
    assert layout.n_features == 490 and layout.shape == (7, 7, 10)
    assert layout.labels("tumor")[0] == "0–1" and layout.labels("tumor")[-1] == "≥ 6"
    assert layout.labels("dose")[3] == "0.3–0.4"
    assert layout.edges("dose")[-1] == (0.9, 1.0)


def test_months_land_in_the_right_cells():
    traj = CancerTreatment(horizon=4).rollout_doses([1.0, 1.0, 1.0, 0.3])
    # states at months 0..3: (1.3, 0), (0.7, 0.73), (0.2095, 1.46), (0, 2.19)
    mu = visitation(traj)
    layout = BinLayout()
    expected = np.zeros(490)
    for cell in [(1, 0, 9), (0, 0, 9), (0, 1, 9), (0, 2, 3)]:
        expected[layout.index(*cell)] += 0.25
    np.testing.assert_array_equal(mu, expected)
    assert layout.cell(layout.index(0, 2, 3)) == (0, 2, 3)


def test_large_states_fall_in_the_open_last_bin():
    layout = BinLayout()
    t, w, d = layout.bins([0.0, 0.999, 6.0, 42.0], [7.5, 0.0, 1.0, 3.2], [0.0, 0.3, 0.99, 1.0])
    assert t.tolist() == [0, 0, 6, 6]
    assert w.tolist() == [6, 0, 1, 3]
    assert d.tolist() == [0, 3, 9, 9]


def test_bin_layout_is_a_parameter():
    layout = BinLayout(tumor_width=0.5, tumor_bins=4, toxicity_bins=2, dose_bins=4)
    traj = CancerTreatment(horizon=3).rollout_doses([0.1, 0.6, 0.9])
    mu = visitation(traj, layout)
    assert mu.shape == (4 * 2 * 4,) and mu.sum() == pytest.approx(1.0)


def test_batch_features_sum_to_one_and_match_single():
    env = CancerTreatment()
    theta = random_params(np.random.default_rng(3), 30)
    batch = visitation(env.rollout(theta))
    assert batch.shape == (30, 490)
    np.testing.assert_allclose(batch.sum(axis=1), 1.0)
    np.testing.assert_array_equal(batch[4], visitation(env.rollout(theta[4])))


@pytest.mark.parametrize("bad", [{"tumor_width": 0}, {"dose_bins": 0}, {"toxicity_bins": 2.5}])
def test_bad_layouts_are_refused(bad):
    with pytest.raises(ValueError):
        BinLayout(**bad)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 5), st.integers(1, 20)),
              elements=st.floats(0.0, 1.0)))
def test_features_of_any_schedule_are_a_distribution(doses):
    traj = CancerTreatment(horizon=doses.shape[1]).rollout_doses(doses)
    mu = visitation(traj)
    assert np.all(mu >= 0)
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0)
    # every visited cell's dose bin agrees with the doses given
    _, _, dose_bin = np.unravel_index(np.nonzero(mu[0])[0], BinLayout().shape)
    assert set(dose_bin) == set(np.minimum(np.floor(np.round(doses[0] * 10, 9)), 9).astype(int))
