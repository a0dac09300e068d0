import json
from pathlib import Path

import numpy as np
import pytest
from scipy import linalg
from scipy.optimize import lsq_linear
from sklearn.metrics.pairwise import rbf_kernel
from sklearn.utils.estimator_checks import parametrize_with_checks

from floats import assert_replayed
from prefpolicy.core.model.ranking import estimators as ranking
from prefpolicy.core.model.ranking import exact as ranking_exact
from prefpolicy.core.model.ranking import ipm as ranking_ipm
from prefpolicy.core.model.ranking import pairs as ranking_pairs
from prefpolicy.core.model.ranking.estimators import KernelRankSVM, LinearRankSVM, pairs_from_levels
from prefpolicy.core.numerics.arithmetic import NATIVE, PORTABLE
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.core.sim.features import BinLayout, visitation
from prefpolicy.core.sim.policy import random_params

# liblinear run to convergence: the reference on small problems.
TIGHT = dict(tol=1e-10, max_iter=1_000_000)
C_VALUES = [1e-3, 1.0, 1e3, 1e6]


def objective(w, X, pairs, C):
    u = X @ w
    return 0.5 * w @ w + C * np.maximum(0.0, 1.0 - (u[pairs[:, 0]] - u[pairs[:, 1]])).sum()


def certificate(w, X, pairs, C, tol=1e-7):
    """Optimality of w for (P), checked without the solver's multipliers.

    Pairs with margin clearly below 1 must carry alpha = C, those above 1
    alpha = 0; multipliers in [0, C] for the pairs on the margin must then
    make w = sum alpha (x_i - x_j).  Returns the relative residual of the
    best such multipliers and the duality gap they give.
    """
    # In an orthonormal basis of the row space, where w must lie.
    _, s, Vt = np.linalg.svd(X, full_matrices=False)
    basis = Vt[s > s[0] * max(X.shape) * np.finfo(float).eps].T
    outside = np.linalg.norm(w - basis @ (basis.T @ w)) / max(np.linalg.norm(w), 1e-300)
    X, w = X @ basis, basis.T @ w
    D = X[pairs[:, 0]] - X[pairs[:, 1]]
    keep = np.abs(D).sum(axis=1) > 0  # a pair of identical rows has a constant slack
    D = D[keep]
    m = D @ w
    scale = 1.0 + np.abs(D).max() * np.linalg.norm(w)
    upper = m < 1.0 - tol * scale
    free = np.abs(m - 1.0) <= tol * scale
    alpha = np.where(upper, C, 0.0)
    target = w - D.T @ alpha
    if free.any():
        fit = lsq_linear(D[free].T, target, bounds=(0.0, C), method="bvls", tol=1e-14)
        alpha[free] = fit.x
    residual = np.linalg.norm(D.T @ alpha - w) / max(np.linalg.norm(w), 1e-300) + outside
    primal = 0.5 * w @ w + C * np.maximum(0.0, 1.0 - m).sum()
    dual = alpha.sum() - 0.5 * np.sum((D.T @ alpha) ** 2)
    return residual, (primal - dual) / max(1.0, abs(primal))


def total_order(rng):
    X = rng.standard_normal((14, 5))
    return X, pairs_from_levels(X @ rng.standard_normal(5) + 0.5 * rng.standard_normal(14))


def with_ties(rng):
    X = rng.standard_normal((16, 4))
    return X, pairs_from_levels(rng.integers(0, 4, 16))


def partial_order(rng):
    X = rng.standard_normal((15, 6))
    pairs = pairs_from_levels(rng.permutation(15))
    return X, pairs[rng.random(len(pairs)) < 0.3]


def duplicate_rows(rng):
    base = rng.standard_normal((7, 3))
    X = base[rng.integers(0, 7, 18)]
    return X, pairs_from_levels(rng.permutation(18))


def single_pair(rng):
    return rng.standard_normal((5, 3)), np.array([[3, 1]])


def multiplicities(rng):
    X = rng.standard_normal((10, 4))
    pairs = pairs_from_levels(rng.permutation(10))
    return X, pairs[rng.integers(0, len(pairs), 60)]


def low_rank(rng):
    # 20 items in a 3-d subspace: many dependent differences, a non-unique dual.
    X = rng.standard_normal((20, 3)) @ rng.standard_normal((3, 8))
    return X, pairs_from_levels(rng.integers(0, 6, 20))


def lattice(rng):
    # Visitation-like counts: repeated difference vectors, exact ties in margins.
    X = rng.multinomial(6, np.ones(5) / 5, size=18) / 6.0
    return X, pairs_from_levels(rng.permutation(18))


CASES = [total_order, with_ties, partial_order, duplicate_rows, single_pair,
         multiplicities, low_rank, lattice]


@pytest.mark.parametrize("revision", ranking_exact.REVISIONS)
@pytest.mark.parametrize("C", C_VALUES)
@pytest.mark.parametrize("case", CASES)
def test_exact_is_optimal(case, C, revision):
    rng = np.random.default_rng(CASES.index(case))
    X, pairs = case(rng)
    exact = LinearRankSVM(C=C, solver="exact", revision=revision).fit(X, pairs=pairs)
    assert exact.converged_ and not exact.fallback_ and exact.kkt_violation_ <= 1.0
    residual, gap = certificate(exact.coef_, X, pairs, C)
    assert residual < 1e-6 and gap < 1e-8
    # Near the hard margin liblinear crawls; capped, it is still an upper bound.
    reference = LinearRankSVM(C=C, **(TIGHT if C < 1e5 else dict(tol=1e-10, max_iter=20_000)))
    reference.fit(X, pairs=pairs)
    ours, theirs = objective(exact.coef_, X, pairs, C), objective(reference.coef_, X, pairs, C)
    assert ours <= theirs + 1e-6 * abs(theirs)
    if reference.converged_:
        # The same ranking of the training rows, wherever liblinear's is clear.
        u, r = X @ exact.coef_, X @ reference.coef_
        clear = np.abs(r[:, None] - r[None, :]) > 1e-4 * (1.0 + np.abs(r).max())
        assert np.array_equal(np.sign(u[:, None] - u[None, :])[clear],
                              np.sign(r[:, None] - r[None, :])[clear])


@pytest.mark.parametrize("C", [1.0, 1000.0])
@pytest.mark.parametrize("partial", [False, True])
def test_exact_on_visitation_vectors(C, partial):
    traj = CancerTreatment().rollout(random_params(np.random.default_rng(0), 80))
    X = visitation(traj, BinLayout())
    pairs = pairs_from_levels(-traj.score())
    if partial:
        pairs = pairs[np.random.default_rng(1).random(len(pairs)) < 0.1]
    model = LinearRankSVM(C=C, solver="exact").fit(X, pairs=pairs)
    assert model.converged_ and not model.fallback_
    residual, gap = certificate(model.coef_, X, pairs, C)
    assert residual < 1e-6 and gap < 1e-8
    assert 0 < model.n_active_pairs_ <= len(pairs) and model.n_rounds_ > 0


def test_exact_matches_the_single_pair_closed_form():
    X = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0], [3.0, 3.0, 3.0]])
    for C in (0.01, 10.0):
        model = LinearRankSVM(C=C, solver="exact").fit(X, pairs=[[0, 1]])
        d = X[0] - X[1]
        np.testing.assert_allclose(model.coef_, min(C, 1 / (d @ d)) * d, rtol=1e-12)


@pytest.mark.parametrize("Estimator", [LinearRankSVM, KernelRankSVM])
def test_exact_without_pairs_gives_zero_utility(Estimator):
    X = np.random.default_rng(5).standard_normal((6, 4))
    for fitted in (Estimator(solver="exact").fit(X, np.ones(6)),
                   Estimator(solver="exact").fit(X, pairs=np.empty((0, 2), dtype=int))):
        assert fitted.n_pairs_ == 0
        np.testing.assert_array_equal(fitted.decision_function(X), np.zeros(6))


@pytest.mark.parametrize("Estimator", [LinearRankSVM, KernelRankSVM])
@pytest.mark.parametrize("solver", ["fast", "", None, 1])
def test_unknown_solver_raises(Estimator, solver):
    with pytest.raises(ValueError, match="solver"):
        Estimator(solver=solver).fit(np.eye(3), [0, 1, 2])


def test_liblinear_reports_no_certificate():
    model = LinearRankSVM().fit(np.eye(3), [0, 1, 2])
    assert np.isnan(model.kkt_violation_) and not model.fallback_


def test_uncertified_exact_falls_back_to_tight_liblinear(monkeypatch):
    rng = np.random.default_rng(11)
    X, pairs = total_order(rng)

    solve = ranking.solve_exact

    def give_up(Z, local, bound, **options):
        found = solve(Z, local, bound, **options)
        return found._replace(certified=False, kkt_violation=np.inf)

    monkeypatch.setattr(ranking, "solve_exact", give_up)
    # The fallback runs liblinear at tol=1e-10 within the estimator's max_iter.
    model = LinearRankSVM(C=10.0, solver="exact", max_iter=1_000_000).fit(X, pairs=pairs)
    assert model.fallback_ and model.converged_
    reference = LinearRankSVM(C=10.0, **TIGHT).fit(X, pairs=pairs)
    np.testing.assert_allclose(model.coef_, reference.coef_, rtol=1e-6, atol=1e-9)


def kernel_objective(model, X, pairs, C):
    K = rbf_kernel(X, gamma=model.gamma)
    f = K @ model.alpha_
    return 0.5 * model.alpha_ @ K @ model.alpha_ + C * np.maximum(
        0.0, 1.0 - (f[pairs[:, 0]] - f[pairs[:, 1]])).sum()


@pytest.mark.parametrize("C", [0.1, 10.0, 1e4])
def test_kernel_exact_is_optimal_in_the_rkhs(C):
    rng = np.random.default_rng(12)
    X = rng.standard_normal((18, 5))
    pairs = pairs_from_levels(rng.integers(0, 5, 18))
    exact = KernelRankSVM(C=C, gamma=0.1, solver="exact").fit(X, pairs=pairs)
    reference = KernelRankSVM(C=C, gamma=0.1, **TIGHT).fit(X, pairs=pairs)
    assert exact.linear_.solver == "exact" and exact.linear_.converged_
    ours, theirs = kernel_objective(exact, X, pairs, C), kernel_objective(reference, X, pairs, C)
    assert ours <= theirs + 1e-6 * abs(theirs)
    phi = rbf_kernel(X, gamma=0.1) @ exact.components_
    residual, gap = certificate(exact.linear_.coef_, phi, pairs, C)
    assert residual < 1e-6 and gap < 1e-8


@parametrize_with_checks([LinearRankSVM(solver="exact"), KernelRankSVM(solver="exact")])
def test_sklearn_compatible_exact(estimator, check):
    check(estimator)


def drifting_policies(t=210, seed=5):
    """Policy parameters along a random walk, fully ordered by a noisy score: the
    kernel problem of PPL-Parametric, where most of the 21,945 pairs end at C."""
    rng = np.random.default_rng(seed)
    theta = np.cumsum(rng.normal(scale=0.15, size=(t, 41)), axis=0)
    score = theta[:, 0] + 0.3 * np.sin(theta[:, 1]) + 0.5 * rng.normal(size=t)
    return theta, pairs_from_levels(score)


def test_revision_2_certifies_a_large_degenerate_fit_by_its_duality_gap():
    X, pairs = drifting_policies()
    assert len(pairs) >= ranking_exact.SHRINK_ABOVE  # large enough to shrink
    first = KernelRankSVM(C=10.0, gamma=1e-3, solver="exact", revision=1).fit(X, pairs=pairs)
    second = KernelRankSVM(C=10.0, gamma=1e-3, solver="exact", revision=2).fit(X, pairs=pairs)
    assert first.linear_.kkt_violation_ <= 1.0 and np.isnan(first.linear_.duality_gap_)
    fit = second.linear_
    assert fit.converged_ and not fit.fallback_
    # No partition passed here: the certificate is the gap.
    assert fit.kkt_violation_ > 1.0 and 0.0 <= fit.duality_gap_ <= ranking_exact.GAP_TOL
    best = kernel_objective(first, X, pairs, 10.0)
    ours = kernel_objective(second, X, pairs, 10.0)
    # Within the gap of the optimum, and never below it beyond rounding.
    assert best * (1 - 1e-12) <= ours <= best * (1 + ranking_exact.GAP_TOL)
    u, r = second.decision_function(X), first.decision_function(X)
    clear = np.abs(r[:, None] - r[None, :]) > 1e-4 * (1.0 + np.abs(r).max())
    assert np.array_equal(np.sign(u[:, None] - u[None, :])[clear],
                          np.sign(r[:, None] - r[None, :])[clear])


def test_pairs_frozen_wrongly_by_shrinking_still_give_the_optimum(monkeypatch):
    X, pairs = drifting_policies()
    reference = KernelRankSVM(C=10.0, gamma=1e-3, solver="exact", revision=1).fit(X, pairs=pairs)
    runs = []
    start, shrink = ranking_ipm.InteriorPoint.__init__, ranking_ipm.InteriorPoint.shrink

    def counted(self, *args, **kwargs):
        runs.append(1)
        start(self, *args, **kwargs)

    monkeypatch.setattr(ranking_ipm.InteriorPoint, "__init__", counted)
    # Revision 2: revision 3 starts this problem from a working set too small to shrink.
    KernelRankSVM(C=10.0, gamma=1e-3, solver="exact", revision=2).fit(X, pairs=pairs)
    normal = len(runs)
    # Freezing early and on a loose test: some pairs land at the wrong bound.
    monkeypatch.setattr(ranking_exact, "SHRINK_GAP", 1.0)
    monkeypatch.setattr(ranking_ipm.InteriorPoint, "shrink",
                        lambda self, ratio=1e-3: shrink(self, ratio=3.0))
    runs.clear()
    rash = KernelRankSVM(C=10.0, gamma=1e-3, solver="exact", revision=2).fit(X, pairs=pairs)
    assert len(runs) > normal  # the gap stayed open, and the solver started again
    assert rash.linear_.converged_ and not rash.linear_.fallback_
    best = kernel_objective(reference, X, pairs, 10.0)
    assert kernel_objective(rash, X, pairs, 10.0) <= best * (1 + ranking_exact.GAP_TOL)


def test_unknown_revision_raises():
    with pytest.raises(ValueError, match="revision must be one of"):
        LinearRankSVM(solver="exact", revision=5).fit(np.eye(3), pairs=[[0, 1]])


def random_policies(seed, t, numerics=PORTABLE):
    """The visitation vectors of ``t`` random policies and their true scores."""
    traj = CancerTreatment().using(numerics).rollout(random_params(np.random.default_rng(seed), t))
    return visitation(traj, BinLayout()), traj.score()


def test_revision_3_starts_a_large_fit_from_the_squared_hinge(monkeypatch):
    # 150 random policies under the order of their scores: 11,175 pairs, more
    # than revision 2 takes in at once, in a space of fewer dimensions than pairs.
    X, score = random_policies(2, 150)
    pairs = pairs_from_levels(-score)
    assert len(pairs) > ranking_exact.SMALL
    working_sets = []
    start = ranking_ipm.InteriorPoint.__init__

    def counted(self, *args, **kwargs):
        start(self, *args, **kwargs)
        working_sets.append(len(self.index))

    monkeypatch.setattr(ranking_ipm.InteriorPoint, "__init__", counted)
    fits = {}
    for revision in ranking_exact.REVISIONS:
        working_sets.clear()
        fits[revision] = LinearRankSVM(C=1000.0, solver="exact", revision=revision).fit(
            X, pairs=pairs), list(working_sets)
    best = objective(fits[1][0].coef_, X, pairs, 1000.0)
    unused = ~(X != 0).any(axis=0)
    for revision in (3, 4):
        later, sets = fits[revision]
        assert later.converged_ and not later.fallback_
        # One working set, where revision 2 starts over as its set grows.
        assert len(sets) == 1 < len(fits[2][1])
        assert best * (1 - 1e-12) <= objective(later.coef_, X, pairs, 1000.0) <= best * (
            1 + ranking_exact.GAP_TOL)
        residual, gap = certificate(later.coef_, X, pairs, 1000.0)
        assert residual < 1e-6 and gap < 1e-8
        # A feature no policy visits is left out of the basis: its weight is exactly 0.
        assert unused.sum() > X.shape[1] // 2 and np.all(later.coef_[unused] == 0.0)


@pytest.mark.parametrize("revision", [3, 4])
@pytest.mark.parametrize("C", [1e-3, 1.0, 1e6])
@pytest.mark.parametrize("order", ["full", "ties", "partial", "duplicated"])
def test_later_revisions_find_revision_1s_optimum_on_large_orders(order, C, revision):
    X, score = random_policies(7, 160)
    rng = np.random.default_rng(1)
    full = pairs_from_levels(-score)
    pairs = {"full": full, "ties": pairs_from_levels(np.round(-score, 1)),
             "partial": full[rng.random(len(full)) < 0.6],
             "duplicated": full[rng.integers(0, len(full), 3 * len(full))]}[order]
    assert len(pairs) > ranking_exact.SMALL
    first = LinearRankSVM(C=C, solver="exact", revision=1).fit(X, pairs=pairs)
    later = LinearRankSVM(C=C, solver="exact", revision=revision).fit(X, pairs=pairs)
    assert later.converged_ and not later.fallback_
    best = objective(first.coef_, X, pairs, C)
    assert abs(objective(later.coef_, X, pairs, C) - best) <= ranking_exact.GAP_TOL * best


def test_revision_4_solves_in_the_features_used_and_multiplies_sparse_rows(monkeypatch):
    # 200 random policies: 128 features used by 156 distinct rows, a twentieth
    # of their entries nonzero.
    X, score = random_policies(3, 200)
    pairs = pairs_from_levels(-score)
    seen = []
    solve = ranking_exact.solve_exact

    def recorded(Z, *args, **kwargs):
        seen.append((Z, ranking_pairs.SparseRows.of(Z, kwargs["revision"])))
        return solve(Z, *args, **kwargs)

    monkeypatch.setattr(ranking, "solve_exact", recorded)
    fourth = LinearRankSVM(C=1000.0, solver="exact", revision=4).fit(X, pairs=pairs)
    third = LinearRankSVM(C=1000.0, solver="exact", revision=3).fit(X, pairs=pairs)
    (Z4, rows4), (Z3, rows3) = seen
    used = (X != 0).any(axis=0)
    # The features used themselves, not an SVD basis of fewer dimensions.
    assert Z4.shape[1] == used.sum() <= Z4.shape[0] and Z3.shape[1] < Z4.shape[1]
    assert rows4 is not None and rows3 is None
    assert np.array_equal(rows4.rows.toarray(), Z4)
    assert fourth.converged_ and not fourth.fallback_
    best = objective(third.coef_, X, pairs, 1000.0)
    assert abs(objective(fourth.coef_, X, pairs, 1000.0) - best) <= ranking_exact.GAP_TOL * best
    # More features than distinct rows: the SVD basis, of at most as many dimensions as rows.
    small, small_score = random_policies(3, 40)
    seen.clear()
    LinearRankSVM(C=1000.0, solver="exact", revision=4).fit(small, pairs=pairs_from_levels(
        -small_score))
    assert seen[0][0].shape[1] <= seen[0][0].shape[0] < (small != 0).any(axis=0).sum()


def test_sparse_rows_give_the_dense_products():
    rng = np.random.default_rng(5)
    Z = rng.random((30, 12)) * (rng.random((30, 12)) < 0.1)
    pairs = np.array([(i, j) for i in range(30) for j in range(i)])
    values = rng.random(len(pairs))
    dense = ranking_pairs.PairDifferences(Z, pairs, values, revision=4)
    rows = ranking_pairs.SparseRows.of(Z, 4)
    assert rows is not None and ranking_pairs.SparseRows.of(Z, 3) is None
    assert ranking_pairs.SparseRows.of(rng.random((30, 12)), 4) is None  # dense rows
    sparse = ranking_pairs.PairDifferences(Z, pairs, values, revision=4, rows=rows)
    v = rng.normal(size=12)
    np.testing.assert_allclose(sparse.margins(v), dense.margins(v), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(sparse.transpose(values), dense.transpose(values), rtol=1e-13)
    np.testing.assert_allclose(sparse.gram(values), dense.gram(values), rtol=1e-12, atol=1e-12)
    half = np.arange(len(pairs)) % 2 == 0
    np.testing.assert_allclose(sparse.subset(half).gram(values[half]),
                               dense.gram(values[half], half), rtol=1e-12, atol=1e-12)


def test_the_direct_cholesky_calls_give_scipys_bits():
    rng = np.random.default_rng(6)
    A = rng.normal(size=(40, 40))
    H = A @ A.T + np.eye(40)
    b = rng.normal(size=40)
    factor = NATIVE.cho_factor(H)
    assert factor.tobytes() == linalg.cho_factor(H, check_finite=False)[0].tobytes()
    assert NATIVE.cho_solve(factor, b).tobytes() == linalg.cho_solve(
        (factor, False), b, check_finite=False).tobytes()
    with pytest.raises(linalg.LinAlgError):
        NATIVE.cho_factor(-H)


FOURTH = json.loads((Path(__file__).resolve().parents[3] / "fixtures" / "exact-solver-v4.json").read_text())


@pytest.mark.parametrize("fit", FOURTH["fits"], ids=lambda f: f"{f['kind']}-{f['policies']}-{f['order']}")
def test_revision_4_fits_recorded_replay_bit_for_bit(fit):
    # Large enough for the paths the learner's small fixtures never reach: the
    # sparse rows and the squared-hinge start, and the kernel's correctors.
    X, score = random_policies(fit["seed"], fit["policies"], NATIVE)  # recorded so
    full = pairs_from_levels(-score)
    pairs = {"full": full, "ties": pairs_from_levels(np.round(-score, 1)),
             "partial": full[np.random.default_rng(fit["seed"]).random(len(full)) < 0.5]}[
        fit["order"]]
    assert len(pairs) > ranking_exact.SMALL
    model = (LinearRankSVM(C=fit["C"], solver="exact", revision=4, numerics="native")
             if fit["kind"] == "linear" else
             KernelRankSVM(C=fit["C"], gamma=1e-3, solver="exact", revision=4, numerics="native"))
    model.fit(X, pairs=pairs)
    assert_replayed(model.decision_function(X), fit["utility"], FOURTH["environment"])
