"""The Bayesian utility of ppl-ei: Laplace posterior and expected improvement."""

import numpy as np
import pytest
from scipy import special

from prefpolicy.core.model.bayes import BradleyTerryRanker, expected_improvement


def _bt_pairs(X, w, rng, n_pairs):
    """Pairs sampled from a Bradley–Terry expert with utility ⟨w, x⟩."""
    i, j = rng.integers(0, len(X), (2, n_pairs))
    keep = i != j
    i, j = i[keep], j[keep]
    prefer_i = rng.random(len(i)) < special.expit(X[i] @ w - X[j] @ w)
    return np.column_stack([np.where(prefer_i, i, j), np.where(prefer_i, j, i)])


def test_posterior_recovers_a_known_linear_utility():
    rng = np.random.default_rng(0)
    w_true = np.array([2.0, -1.0, 0.5, 0.0, 1.5])
    X = rng.standard_normal((300, 5))
    model = BradleyTerryRanker(prior_scale=3.0).fit(X, pairs=_bt_pairs(X, w_true, rng, 4000))
    cosine = model.coef_ @ w_true / np.linalg.norm(model.coef_) / np.linalg.norm(w_true)
    assert cosine > 0.99
    # With this much data the scale is learned too, not only the direction.
    assert np.linalg.norm(model.coef_) == pytest.approx(np.linalg.norm(w_true), rel=0.15)
    # The true weights lie within a few posterior standard deviations.
    cov = model.basis_ @ model.span_cov_ @ model.basis_.T
    z = (model.coef_ - w_true) / np.sqrt(np.diag(cov))
    assert np.abs(z).max() < 4


def test_span_posterior_equals_the_full_laplace_posterior():
    rng = np.random.default_rng(1)
    d, n, s = 12, 6, 2.0  # fewer points than features: most directions are unseen
    X = rng.random((n, d))
    pairs = np.array([[0, 1], [1, 2], [0, 3], [4, 5], [2, 5], [3, 4]])
    model = BradleyTerryRanker(prior_scale=s).fit(X, pairs=pairs)
    w = model.coef_
    diffs = X[pairs[:, 0]] - X[pairs[:, 1]]
    p = special.expit(diffs @ w)
    grad = w / s**2 - diffs.T @ (1 - p)
    assert np.abs(grad).max() < 1e-8  # the mode of the full problem
    full_cov = np.linalg.inv(np.eye(d) / s**2 + diffs.T @ (diffs * (p * (1 - p))[:, None]))
    Y = rng.random((7, d))
    ref = rng.random(d)
    mean, std = model.difference_moments(Y, ref)
    delta = Y - ref
    np.testing.assert_allclose(mean, delta @ w, atol=1e-10)
    np.testing.assert_allclose(std, np.sqrt(np.einsum("ij,jk,ik->i", delta, full_cov, delta)),
                               rtol=1e-8)


def test_unseen_directions_keep_the_prior_variance():
    X = np.eye(6)[:3]  # data reach the first three coordinates only
    model = BradleyTerryRanker(prior_scale=3.0).fit(X, pairs=[[0, 1], [1, 2]])
    unseen = np.eye(6)[[4]]
    mean, std = model.difference_moments(unseen, np.zeros(6))
    assert mean[0] == 0.0 and std[0] == pytest.approx(3.0)
    _, seen_std = model.difference_moments(X[[0]], np.zeros(6))
    assert seen_std[0] < 3.0


def test_no_pairs_is_the_prior():
    X = np.random.default_rng(2).random((4, 5))
    model = BradleyTerryRanker(prior_scale=0.5).fit(X)
    assert not model.coef_.any()
    Y = np.random.default_rng(3).random((3, 5))
    _, std = model.difference_moments(Y, X[0])
    np.testing.assert_allclose(std, 0.5 * np.linalg.norm(Y - X[0], axis=1))


def test_ties_pull_two_utilities_together():
    X = np.eye(3)
    pairs = [[0, 2], [1, 2]]
    free = BradleyTerryRanker().fit(X, pairs=pairs + [[0, 1]])
    tied = BradleyTerryRanker(tie_scale=0.1).fit(X, pairs=pairs + [[0, 1]], ties=[[0, 1]])
    gap = lambda m: abs(m.coef_[0] - m.coef_[1])  # noqa: E731
    assert gap(tied) < gap(free) / 5


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf, np.nan])
def test_bad_prior_scale_is_refused(bad):
    with pytest.raises(ValueError, match="prior_scale"):
        BradleyTerryRanker(prior_scale=bad).fit(np.eye(2), pairs=[[0, 1]])


def test_expected_improvement_closed_form_matches_monte_carlo():
    rng = np.random.default_rng(4)
    mean = np.array([-2.0, -0.3, 0.0, 0.4, 1.5])
    std = np.array([0.5, 1.0, 2.0, 0.1, 1.0])
    samples = mean + std * rng.standard_normal((400_000, len(mean)))
    mc = np.maximum(samples, 0).mean(axis=0)
    se = np.maximum(samples, 0).std(axis=0) / np.sqrt(len(samples))
    np.testing.assert_array_less(np.abs(expected_improvement(mean, std) - mc), 5 * se + 1e-12)


def test_expected_improvement_without_uncertainty_is_the_gain():
    np.testing.assert_array_equal(expected_improvement([-1.0, 0.0, 2.5], [0.0, 0.0, 0.0]),
                                  [0.0, 0.0, 2.5])


def test_moments_from_visited_cells_equal_those_from_the_features():
    from prefpolicy.core.sim.cancer import CancerTreatment
    from prefpolicy.core.sim.features import visitation, visited_cells
    from prefpolicy.core.sim.policy import random_params

    rng = np.random.default_rng(5)
    traj = CancerTreatment().rollout(random_params(rng, 40))
    X = visitation(traj)
    model = BradleyTerryRanker().fit(X[:10], pairs=[[0, 1], [1, 2], [3, 2], [4, 5], [6, 9]])
    dense = model.difference_moments(X[10:], X[0])
    sparse = model.visit_difference_moments(visited_cells(traj)[10:], X[0])
    np.testing.assert_allclose(sparse[0], dense[0], atol=1e-12)
    np.testing.assert_allclose(sparse[1], dense[1], atol=1e-9)
