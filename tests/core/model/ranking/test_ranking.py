import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from sklearn.base import clone
from sklearn.metrics.pairwise import rbf_kernel
from sklearn.svm import LinearSVC
from sklearn.utils.estimator_checks import parametrize_with_checks

from prefpolicy.core.model.ranking.estimators import KernelRankSVM, LinearRankSVM, pairs_from_levels

# Tight solver settings so that solutions from different routes agree closely.
TIGHT = dict(tol=1e-10, max_iter=1_000_000)


def primal_objective(w, X, pairs, C):
    margins = (X[pairs[:, 0]] - X[pairs[:, 1]]) @ w
    return 0.5 * w @ w + C * np.maximum(0.0, 1.0 - margins).sum()


def dual_coefficients(Q, C):
    # Independent of liblinear: the box-constrained dual of (P),
    # max sum(a) - 1/2 a.T Q a with 0 <= a <= C, Q the Gram matrix of the differences.
    res = minimize(
        lambda a: (0.5 * a @ Q @ a - a.sum(), Q @ a - 1.0),
        np.zeros(len(Q)),
        jac=True,
        method="L-BFGS-B",
        bounds=[(0.0, C)] * len(Q),
        options=dict(ftol=1e-15, gtol=1e-12, maxiter=100_000),
    )
    return res.x


def dual_solution(D, C):
    return D.T @ dual_coefficients(D @ D.T, C)


def svc_coef(D, labels, C):
    svc = LinearSVC(C=C, loss="hinge", dual=True, fit_intercept=False, random_state=0, **TIGHT)
    return svc.fit(D, labels).coef_.ravel()


def simplex_mixture(rng, n, d=490, k=5):
    # Visitation frequencies of related policies: mixtures of a few base distributions.
    return rng.dirichlet(np.ones(k), n) @ rng.dirichlet(np.ones(d), k)


def cosine(a, b):
    return a @ b / (np.linalg.norm(a) * np.linalg.norm(b))


def test_pairs_from_levels_with_ties():
    pairs = pairs_from_levels([2, 0, 2, 1])
    expected = {(0, 1), (0, 3), (2, 1), (2, 3), (3, 1)}
    assert pairs.shape == (5, 2) and pairs.dtype == np.intp
    assert set(map(tuple, pairs.tolist())) == expected
    assert pairs_from_levels([3.0, 3.0]).shape == (0, 2)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(-3, 3), min_size=0, max_size=12))
def test_pairs_from_levels_matches_brute_force(levels):
    brute = {(i, j) for i, a in enumerate(levels) for j, b in enumerate(levels) if a > b}
    assert set(map(tuple, pairs_from_levels(np.array(levels, dtype=int)).tolist())) == brute


def test_linear_recovers_gaussian_utility():
    rng = np.random.default_rng(0)
    w_star = rng.standard_normal(30)
    X, X_test = rng.standard_normal((60, 30)), rng.standard_normal((300, 30))
    model = LinearRankSVM().fit(X, X @ w_star)
    assert model.score(X_test, X_test @ w_star) > 0.95
    assert cosine(model.coef_, w_star) > 0.99
    assert model.n_features_in_ == 30 and model.n_pairs_ == 60 * 59 // 2


def test_linear_recovers_simplex_utility():
    rng = np.random.default_rng(1)
    X_all = simplex_mixture(rng, 360)
    X, X_test = X_all[:60], X_all[60:]
    w_star = rng.standard_normal(490)
    model = LinearRankSVM(C=100.0).fit(X, X @ w_star)
    assert model.score(X_test, X_test @ w_star) > 0.9
    # Only the part of w* seen by the data can be recovered.
    basis = np.linalg.svd(X_all - X_all.mean(0), full_matrices=False)[2][:4]
    assert cosine(basis @ model.coef_, basis @ w_star) > 0.9


def test_pairs_and_levels_give_same_solution():
    rng = np.random.default_rng(2)
    X = rng.standard_normal((25, 8))
    y = rng.integers(0, 4, size=25)
    from_levels = LinearRankSVM(**TIGHT).fit(X, y)
    pairs = pairs_from_levels(y)
    same_order = LinearRankSVM(**TIGHT).fit(X, pairs=pairs)
    np.testing.assert_array_equal(from_levels.coef_, same_order.coef_)
    shuffled = LinearRankSVM(**TIGHT).fit(X, pairs=rng.permutation(pairs))
    np.testing.assert_allclose(shuffled.coef_, from_levels.coef_, rtol=1e-6, atol=1e-8)
    assert from_levels.n_pairs_ == shuffled.n_pairs_ == len(pairs)


@pytest.mark.parametrize("C", [0.05, 1.0, 20.0])
def test_sign_flip_keeps_the_scaling_of_P(C):
    rng = np.random.default_rng(3)
    X = rng.standard_normal((20, 6))
    pairs = pairs_from_levels(X @ rng.standard_normal(6) + 0.7 * rng.standard_normal(20))
    model = LinearRankSVM(C=C, **TIGHT).fit(X, pairs=pairs)
    D = X[pairs[:, 0]] - X[pairs[:, 1]]
    m = len(D)
    # Every pair twice with opposite signs and half the weight is (P) again.
    doubled = svc_coef(np.vstack([D, -D]), np.r_[np.ones(m), -np.ones(m)], C / 2)
    np.testing.assert_allclose(model.coef_, doubled, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(model.coef_, dual_solution(D, C), rtol=1e-4, atol=1e-6)
    objective = primal_objective(model.coef_, X, pairs, C)
    assert objective <= primal_objective(doubled, X, pairs, C) + 1e-8 * (1 + objective)


def test_reduced_solve_equals_full_dimension_solve():
    rng = np.random.default_rng(4)
    # Singular values down to 1e-7: small but genuine directions must be kept.
    left = np.linalg.qr(rng.standard_normal((15, 15)))[0]
    right = np.linalg.qr(rng.standard_normal((40, 15)))[0]
    X = (left * np.logspace(0, -7, 15)) @ right.T
    pairs = pairs_from_levels(rng.permutation(15))
    model = LinearRankSVM(C=50.0, **TIGHT).fit(X, pairs=pairs)
    D = X[pairs[:, 0]] - X[pairs[:, 1]]
    signs = np.where(np.arange(len(D)) % 2 == 0, 1.0, -1.0)
    full = svc_coef(D * signs[:, None], signs, 50.0)
    np.testing.assert_allclose(model.coef_, full, rtol=0, atol=1e-9 * np.abs(full).max())


def test_working_set_hands_the_solver_few_pairs_and_loses_nothing():
    rng = np.random.default_rng(8)
    X = rng.standard_normal((60, 20))
    pairs = pairs_from_levels(X @ rng.standard_normal(20))  # a total order: 1770 pairs
    model = LinearRankSVM(C=100.0, **TIGHT).fit(X, pairs=pairs)
    assert model.n_active_pairs_ < len(pairs) / 5
    D = X[pairs[:, 0]] - X[pairs[:, 1]]
    signs = np.where(np.arange(len(D)) % 2 == 0, 1.0, -1.0)
    full = svc_coef(D * signs[:, None], signs, 100.0)
    np.testing.assert_allclose(model.coef_, full, rtol=0, atol=1e-5 * np.abs(full).max())
    assert primal_objective(model.coef_, X, pairs, 100.0) == pytest.approx(
        primal_objective(full, X, pairs, 100.0), rel=1e-4)


def test_single_pair_closed_form():
    X = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0], [3.0, 3.0, 3.0]])
    for C in (0.01, 10.0):
        model = LinearRankSVM(C=C).fit(X, pairs=[[0, 1]])
        d = X[0] - X[1]
        np.testing.assert_allclose(model.coef_, min(C, 1 / (d @ d)) * d)
        assert model.n_pairs_ == 1


@pytest.mark.parametrize("Estimator", [LinearRankSVM, KernelRankSVM])
def test_zero_pairs_give_zero_utility(Estimator):
    rng = np.random.default_rng(5)
    X = rng.standard_normal((6, 4))
    X_dup = np.vstack([X[:1], X[:1], X[1:]])
    for fitted in (
        Estimator().fit(X, np.ones(6)),
        Estimator().fit(X, pairs=np.empty((0, 2), dtype=int)),
        Estimator().fit(X, pairs=[]),
        Estimator().fit(X_dup, pairs=[[0, 1], [1, 0]]),  # identical rows: constant slack
    ):
        assert fitted.n_pairs_ == 0
        np.testing.assert_array_equal(fitted.decision_function(X), np.zeros(6))
        if Estimator is LinearRankSVM:
            np.testing.assert_array_equal(fitted.coef_, np.zeros(4))
    # A zero-difference pair is dropped without changing the solution.
    pairs = np.array([[2, 3], [4, 5], [0, 1]])
    kept = Estimator(**TIGHT).fit(X_dup, pairs=pairs[:2])
    with_zero = Estimator(**TIGHT).fit(X_dup, pairs=pairs)
    assert with_zero.n_pairs_ == 2
    np.testing.assert_allclose(with_zero.decision_function(X), kept.decision_function(X))


X_OK = np.arange(12.0).reshape(4, 3)


@pytest.mark.parametrize(
    "X, y, pairs, match",
    [
        (np.where(X_OK == 4, np.nan, X_OK), None, [[0, 1]], "NaN"),
        (np.where(X_OK == 4, np.inf, X_OK), None, [[0, 1]], "infinity"),
        (X_OK, None, [[0, 4]], "out of range"),
        (X_OK, None, [[-1, 0]], "out of range"),
        (X_OK, None, [[2, 2]], r"\(i, i\)"),
        (X_OK, [0, 1, 2, 3], [[0, 1]], "exactly one of y"),
        (X_OK, None, None, "requires y"),
        (X_OK, None, [[0, 1, 2]], "shape"),
        (X_OK, None, [0, 1], "shape"),
        (X_OK, None, [[0.0, 1.0]], "integer"),
        (X_OK, [0, 1, 2], None, "levels but X has 4 rows"),
        (X_OK, [[0, 1, 2, 3]], None, "1-d"),
        (X_OK, [0, np.nan, 1, 2], None, "NaN"),
        (X_OK, ["a", "b", "c", "d"], None, "Unknown label type"),
        (X_OK[0], [0, 1, 2], None, "2D array"),
    ],
)
@pytest.mark.parametrize("Estimator", [LinearRankSVM, KernelRankSVM])
def test_bad_input_raises(Estimator, X, y, pairs, match):
    with pytest.raises(ValueError, match=match):
        Estimator().fit(X, y, pairs=pairs)


@pytest.mark.parametrize(
    "params", [dict(C=0.0), dict(C=-1.0), dict(tol=0.0), dict(max_iter=0), dict(gamma=0.0)]
)
def test_bad_parameters_raise(params):
    Estimator = KernelRankSVM if "gamma" in params else LinearRankSVM
    name = next(iter(params))
    with pytest.raises(ValueError, match=name):
        Estimator(**params).fit(X_OK, [0, 1, 2, 3])


def test_predict_wrong_width_raises():
    model = LinearRankSVM().fit(X_OK, [0, 1, 2, 3])
    with pytest.raises(ValueError, match="features"):
        model.decision_function(np.ones((2, 5)))


def test_score_is_pairwise_accuracy():
    model = LinearRankSVM().fit(X_OK, pairs=[[1, 0]])
    u = model.decision_function(X_OK)
    assert np.all(np.diff(u) > 0)
    assert model.score(X_OK, [0, 1, 2, 3]) == 1.0
    assert model.score(X_OK, [3, 2, 1, 0]) == 0.0
    assert model.score(X_OK, [0, 2, 1, 1]) == pytest.approx(3 / 5)
    assert model.score(X_OK, [1, 1, 1, 1]) == 1.0
    assert np.array_equal(model.predict(X_OK), u)
    # Equal utilities do not count as correctly ordered.
    assert LinearRankSVM().fit(X_OK, np.zeros(4)).score(X_OK, [0, 1, 2, 3]) == 0.0


def test_kernel_recovers_nonlinear_utility():
    rng = np.random.default_rng(6)
    centre = rng.standard_normal(41)

    def utility(Z):
        return -((Z - centre) ** 2).sum(axis=1)

    X, X_test = rng.standard_normal((80, 41)), rng.standard_normal((300, 41))
    model = KernelRankSVM(C=10.0).fit(X, utility(X))
    assert model.score(X_test, utility(X_test)) > 0.75
    assert model.alpha_.shape == (80,) and model.n_features_in_ == 41


def test_kernel_is_the_linear_problem_on_the_empirical_map():
    rng = np.random.default_rng(7)
    X = rng.standard_normal((30, 41))
    y = rng.standard_normal(30)
    model = KernelRankSVM(gamma=1e-3, C=3.0, **TIGHT).fit(X, y)
    K = rbf_kernel(X, gamma=1e-3)
    phi = K @ model.components_
    v = model.linear_.coef_
    np.testing.assert_allclose(model.decision_function(X), phi @ v, rtol=1e-8, atol=1e-10)
    # The RKHS norm of f equals the Euclidean norm of v.
    np.testing.assert_allclose(model.alpha_ @ K @ model.alpha_, v @ v, rtol=1e-8)
    # The map is the linear problem: fitting LinearRankSVM on Phi gives the same utility.
    direct = LinearRankSVM(C=3.0, **TIGHT).fit(phi, y)
    np.testing.assert_allclose(phi @ direct.coef_, model.decision_function(X), rtol=1e-5)
    # And it is the kernel (P): its dual, written with K alone, gives the same f.
    pairs = pairs_from_levels(y)
    E = np.zeros((len(pairs), 30))
    E[np.arange(len(pairs)), pairs[:, 0]] = 1.0
    E[np.arange(len(pairs)), pairs[:, 1]] = -1.0
    a = dual_coefficients(E @ K @ E.T, 3.0)
    np.testing.assert_allclose(model.decision_function(X), K @ E.T @ a, rtol=1e-4, atol=1e-6)


def test_kernel_keeps_a_copy_of_the_training_points():
    rng = np.random.default_rng(8)
    X, X_test = rng.standard_normal((10, 3)), rng.standard_normal((5, 3))
    model = KernelRankSVM().fit(X, np.arange(10))
    before = model.decision_function(X_test)
    X[:] = 0.0  # the caller reuses its archive buffer
    np.testing.assert_array_equal(model.decision_function(X_test), before)


def test_clone_and_refit_are_deterministic():
    rng = np.random.default_rng(9)
    X, y = rng.standard_normal((40, 5)), rng.permutation(40)
    first = LinearRankSVM().fit(X, y)
    np.testing.assert_array_equal(clone(first).fit(X, y).coef_, first.coef_)


# On the blob data of a few checks the pair differences are large for C=1 and
# liblinear stops at max_iter; the solution is still valid for those checks.
@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@parametrize_with_checks([LinearRankSVM(), KernelRankSVM()])
def test_sklearn_compatible(estimator, check):
    check(estimator)
