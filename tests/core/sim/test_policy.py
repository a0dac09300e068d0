"""The MLP keeps SPEC's parameter layout."""

import numpy as np
import pytest

from prefpolicy.core.sim import policy


def sigmoid(z):
    return 1 / (1 + np.exp(-z))


def test_layout_matches_the_spec():
    theta = np.zeros(41)
    theta[0:3] = [0.5, -0.25, 0.1]  # hidden unit 0: w_tumor, w_toxicity, w_bias
    theta[30] = 2.0  # output weight of unit 0
    theta[40] = -0.3  # output bias
    m, w = 1.3, 0.4
    expected = sigmoid(2.0 * np.tanh(0.5 * m - 0.25 * w + 0.1) - 0.3)
    assert policy.dose(theta, m, w) == pytest.approx(expected)
    hidden, out_w, out_b = policy.unpack(theta)
    assert hidden.shape == (10, 3) and hidden[0].tolist() == [0.5, -0.25, 0.1]
    assert out_w[0] == 2.0 and out_b == -0.3


def test_pack_inverts_unpack_for_batches():
    theta = np.random.default_rng(0).standard_normal((4, 41))
    np.testing.assert_array_equal(policy.pack(*policy.unpack(theta)), theta)


def test_doses_are_in_the_unit_interval_even_for_huge_weights():
    theta = np.random.default_rng(0).standard_normal((50, 41)) * 1e4
    d = policy.dose(theta, np.linspace(0, 10, 50), np.linspace(0, 10, 50))
    assert np.all((d >= 0) & (d <= 1)) and np.all(np.isfinite(d))


def test_dose_map_rows_follow_toxicity():
    theta = np.zeros(41)
    theta[0:3] = [0.0, 1.0, 0.0]  # unit 0 reads toxicity only
    theta[30] = 3.0
    tumor, tox = np.linspace(0, 6, 4), np.linspace(0, 6, 5)
    grid = policy.dose_map(theta, tumor, tox)
    assert grid.shape == (5, 4)
    assert np.allclose(grid[:, 0], grid[:, -1])  # constant along tumor
    assert np.all(np.diff(grid[:, 0]) > 0)  # increasing with toxicity


def test_random_params_requires_a_generator():
    with pytest.raises(TypeError, match="Generator"):
        policy.random_params(42)
