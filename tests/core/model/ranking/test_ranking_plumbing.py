"""The exact solver's shortcuts that must change no bit: duplicate rows found
by projection, scipy's sparse kernels called straight, and the duality gap
over every pair skipped where the working set's already bounds it."""

import numpy as np
import pytest

from prefpolicy.core.model.ranking import exact as ranking_exact
from prefpolicy.core.model.ranking import ipm as ranking_ipm
from prefpolicy.core.model.ranking import pairs as ranking_pairs
from prefpolicy.core.model.ranking import rows as ranking_rows
from prefpolicy.core.model.ranking.estimators import _coordinates, pairs_from_levels
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.core.sim.features import BinLayout, visitation
from prefpolicy.core.sim.policy import random_params


def visitation_problem(size, seed=0, C=1000.0):
    traj = CancerTreatment().rollout(random_params(np.random.default_rng(seed), size))
    X = visitation(traj, BinLayout())
    distinct, local, weight = ranking_rows.distinct_pairs(X, pairs_from_levels(-traj.score()))
    Z, _ = _coordinates(distinct, 4)
    return X, Z, local, C * weight.astype(np.float64)


def same_labels(found, expected):
    return len(found) == len(expected) and all(
        np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(found, expected, strict=True))


def test_row_labels_by_projection_are_those_of_the_rows_bytes():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n, d = rng.integers(1, 40), rng.integers(1, 6)
        # Few values, so that many rows repeat; -0.0 must equal 0.0.
        X = rng.integers(-2, 3, size=(n, d)) * rng.choice([1.0, -0.0, 0.5], size=(n, d))
        expected = ranking_rows._hashed_labels(X)
        assert same_labels(ranking_rows.row_labels(X), expected)
        # Keys that every row shares: unequal rows in one group fall back.
        assert same_labels(ranking_rows._grouped_labels(X, np.zeros(n)), expected)
    X = visitation_problem(300)[0]
    labels, first = ranking_rows.row_labels(X)
    assert same_labels((labels, first), ranking_rows._hashed_labels(X))
    assert len(first) < len(X)  # policies that share a visitation vector


def test_the_direct_sparse_kernels_give_scipys_bits():
    rng = np.random.default_rng(1)
    Z = rng.random((50, 20)) * (rng.random((50, 20)) < 0.1)
    rows = ranking_pairs.SparseRows(Z)
    v, x = rng.normal(size=20), rng.normal(size=50)
    M = rng.normal(size=(50, 50))
    assert rows.times(v).tobytes() == (rows.rows @ v).tobytes()
    assert rows.transposed_times(x).tobytes() == (rows.columns @ x).tobytes()
    for other in (M, M.T):  # contiguous, and a transposed view
        assert rows.transposed_times(other).tobytes() == (rows.columns @ other).tobytes()


@pytest.mark.parametrize("size", [150, 300])
def test_the_working_sets_gap_bounds_the_gap_over_every_pair(size):
    _, Z, pairs, bound = visitation_problem(size, seed=size)
    rows = ranking_pairs.SparseRows.of(Z, 4)
    everything = ranking_pairs.PairDifferences(Z, pairs, bound, 4, rows)
    work = ranking_exact.squared_hinge(everything, ranking_exact.START_REACH)
    assert not work.all()
    ipm = ranking_ipm.InteriorPoint(Z, pairs, bound, work, 4, rows)
    bounded = 0
    for _ in range(25):
        alpha = ipm.alpha(len(bound))
        over_all = everything.relative_gap(ipm.v, alpha, everything.margins(ipm.v))
        lower = ipm.gap_bound()
        # To the rounding of a difference of sums of multipliers: far below the
        # 10 * GAP_TOL at which solve_exact trusts the bound.
        assert lower <= over_all + 1e-13
        bounded += lower > 0.0
        if not ipm.step():
            break
    assert bounded >= 10
    assert ranking_exact.BOUND_MARGIN * ranking_exact.GAP_TOL >= 1e3 * 1e-13


def test_the_compiled_sparse_products_give_scipys_bits():
    # Rows of a few nonzeros, as visitation vectors; vectors and matrices, empty rows.
    from scipy import sparse

    from prefpolicy.core.model.ranking.pairs import csr_times

    rng = np.random.default_rng(4)
    Z = rng.normal(size=(60, 90)) * (rng.random((60, 90)) < 0.1)
    Z[7] = 0.0
    A = sparse.csr_matrix(Z)
    for x in (rng.normal(size=90), rng.normal(size=(90, 3)), rng.normal(size=(90, 60)).T.T):
        ours = csr_times(A, x)
        assert ours.tobytes() == (A @ x).tobytes()
    assert csr_times(A.T.tocsr(), np.ones(60)).tobytes() == (A.T.tocsr() @ np.ones(60)).tobytes()
