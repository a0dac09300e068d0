"""The RBF kernel without scikit-learn's input checks has scikit-learn's bits natively,
and within a few ulp of them in portable numerics."""

import numpy as np
import pytest
from sklearn.metrics.pairwise import rbf_kernel as sklearn_rbf

from prefpolicy.core.model.ranking.gram import rbf_kernel
from prefpolicy.core.numerics.arithmetic import NATIVE


@pytest.mark.parametrize("shape", [(1, 41), (7, 41), (60, 41), (33, 5)])
@pytest.mark.parametrize("gamma", [1e-3, 0.5])
def test_the_kernel_of_rows_with_themselves_is_scikit_learns_bit_for_bit(shape, gamma):
    X = np.random.default_rng(shape[0]).normal(size=shape) * 3
    ours = rbf_kernel(X, gamma=gamma, numerics=NATIVE)
    assert np.array_equal(ours, sklearn_rbf(X, gamma=gamma))
    assert np.array_equal(rbf_kernel(X, X, gamma=gamma, numerics=NATIVE),
                          sklearn_rbf(X, X, gamma=gamma))
    assert np.array_equal(np.diag(ours), np.ones(shape[0]))
    portable = rbf_kernel(X, gamma=gamma)
    # Other sums of the squared distances: ulps of them, times gamma, in the exponent.
    np.testing.assert_allclose(portable, ours, rtol=1e-12, atol=1e-300)
    assert np.array_equal(np.diag(portable), np.ones(shape[0]))


@pytest.mark.parametrize("n, m", [(1, 1), (4400, 12), (11, 60)])
def test_the_kernel_between_two_sets_is_scikit_learns_bit_for_bit(n, m):
    rng = np.random.default_rng(n + m)
    X, Y = rng.normal(size=(n, 41)), rng.normal(size=(m, 41))
    assert np.array_equal(rbf_kernel(X, Y, gamma=1e-3, numerics=NATIVE),
                          sklearn_rbf(X, Y, gamma=1e-3))


def test_a_row_far_from_the_others_has_a_kernel_of_zero_not_nan():
    X = np.array([[0.0, 0.0], [1e3, 1e3]])
    K = rbf_kernel(X, gamma=1.0)
    assert np.array_equal(K, [[1.0, 0.0], [0.0, 1.0]])
