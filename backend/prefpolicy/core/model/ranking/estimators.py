"""Pairwise ranking SVMs that learn the expert's utility J(x) = <w, x>.

Both estimators solve the primal problem (P) of the preference-based RL paper,

    min_w  1/2 ||w||^2 + C * sum_{(i, j) in pairs} xi_ij
    s.t.   <w, x_i - x_j> >= 1 - xi_ij,  xi_ij >= 0,

with no intercept (a constant offset cannot change any ranking).
"""

from __future__ import annotations

import functools
import warnings
from typing import cast

import numpy as np
from scipy import linalg
from sklearn.base import BaseEstimator
from sklearn.exceptions import ConvergenceWarning
from sklearn.svm import LinearSVC
from threadpoolctl import ThreadpoolController

from ...numerics.arithmetic import PORTABLE, Numerics
from .base import SOLVERS, RankerMixin, pairs_from_levels
from .exact import solve_exact
from .gram import rbf_kernel
from .rows import distinct_pairs

__all__ = ["LinearRankSVM", "KernelRankSVM", "pairs_from_levels", "SOLVERS"]

@functools.cache
def _threads() -> ThreadpoolController:
    """The process's thread pools, found once: finding them reads the loaded
    libraries, which costs milliseconds, more than a small fit."""
    return ThreadpoolController()


def _coordinates(distinct: np.ndarray, revision: int,
                 numerics: Numerics = PORTABLE) -> tuple[np.ndarray, np.ndarray]:
    """Z and its basis as :func:`_reduced_basis`, or, from revision 4 on, the
    features used themselves when there are no more of them than rows.

    The optimum of (P) is the same in any coordinates that keep ||w||: the
    features used are such coordinates, with w = 0 on the others.  They keep
    the rows' sparsity, which the solver's products use, and need no SVD.
    """
    if revision >= 4:
        used = np.flatnonzero(distinct.any(axis=0))
        if 0 < len(used) <= distinct.shape[0]:
            basis = np.zeros((distinct.shape[1], len(used)))
            basis[used, np.arange(len(used))] = 1.0
            return np.ascontiguousarray(distinct[:, used]), basis
    return _reduced_basis(distinct, numerics, revision)


def _reduced_basis(distinct: np.ndarray, numerics: Numerics = PORTABLE,
                   revision: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Z = coordinates of the rows in an orthonormal basis of their span, and that basis.

    From revision 3 on, the features that are 0 in every row are left out of
    the decomposition (their basis rows are 0 anyway): visitation vectors use
    a third of theirs, and the SVD costs in proportion to the square of them.
    """
    used = np.flatnonzero(distinct.any(axis=0)) if revision >= 3 else None
    if used is not None and 0 < len(used) < distinct.shape[1]:
        Z, part = _reduced_basis(distinct[:, used], numerics)
        basis = np.zeros((distinct.shape[1], part.shape[1]))
        basis[used] = part
        return Z, basis
    if numerics.portable:
        U, s, Vt = numerics.svd(distinct)
    else:
        U, s, Vt = linalg.svd(distinct, full_matrices=False, check_finite=False)
    keep = s > s[0] * max(distinct.shape) * np.finfo(np.float64).eps
    return U[:, keep] * s[keep], Vt[keep].T


class LinearRankSVM(RankerMixin, BaseEstimator):
    """Linear RankSVM solving problem (P).

    Parameters
    ----------
    C : float, default=1.0
        Weight of the summed pair slacks, exactly as in (P).
    tol : float, default=1e-4
        Stopping tolerance of the liblinear dual solver.
    max_iter : int, default=1000
        Maximum number of liblinear iterations.
    solver : {"liblinear", "exact"}, default="liblinear"
        How (P) is solved. ``"liblinear"`` hands a working set of pair
        differences to liblinear's dual coordinate descent, which stops at
        ``tol`` or ``max_iter``.  ``"exact"`` finds the partition of the
        pairs into margin > 1, = 1 and < 1 of the optimum and solves the
        linear system it implies (see :mod:`prefpolicy.core.model.ranking.exact`);
        its answer is certified by the optimality conditions of every pair,
        and ``tol`` and ``max_iter`` only matter if it falls back to
        liblinear.  Both solve the same problem; liblinear, being the
        default, keeps earlier fits reproducible bit for bit.
    revision : {1, 2, 3, 4}, default=4
        Revision of the ``"exact"`` solver
        (:func:`~prefpolicy.core.model.ranking.exact.solve_exact`):
        2 also accepts a duality gap of at most ``GAP_TOL`` (1e-10) of the
        objective over every pair, and needs far fewer iterations on large,
        degenerate problems; 3 starts a large problem's working set from the
        squared hinge's solution and leaves the features that are 0 in every
        row out of the reduced basis; 4 solves in the coordinates of the
        features used when there are no more of them than distinct rows (no
        SVD), multiplies sparse rows as such, takes the squared hinge's
        Newton points through a line search, and adds centrality correctors
        to the interior point on dense rows; 1, 2 and 3 replay fits made with
        them bit for bit.

    Attributes
    ----------
    coef_ : ndarray of shape (n_features,)
        Utility weights ``w``; the utility of ``x`` is ``x @ coef_``.
    n_features_in_ : int
        Number of features seen during fit.
    n_pairs_ : int
        Number of pairs of (P) (pairs of identical rows are dropped).
    n_active_pairs_ : int
        Pairs the working set finally handed to liblinear (``"exact"``: the
        pairs with a nonzero multiplier, all of margin ≤ 1); the others hold
        with margin ≥ 1 at the solution.
    n_rounds_ : int
        Solves of the working set (``"exact"``: interior-point iterations
        plus partition solves).
    converged_ : bool
        False when liblinear stopped at ``max_iter`` in some round
        (``"exact"``: when no certified solution was found).
    kkt_violation_ : float
        ``"exact"`` only, NaN for liblinear: the largest violation of an
        optimality condition of (P) at the solution, in units of its rounding
        tolerance (≤ 1 means certified by them).
    duality_gap_ : float
        ``"exact"`` revisions 2 and 3 only, else NaN: the relative duality gap
        (P(w) - D(alpha)) / P(w) over every pair, which bounds how far the
        objective lies above the optimum.
    fallback_ : bool
        True when ``"exact"`` could not certify a solution; the answer is
        then liblinear's at ``tol=1e-10`` within ``max_iter`` or the best
        uncertified candidate, whichever is lower on (P), and ``converged_``
        is liblinear's.
        Always False for liblinear.
    numerics : {"portable", "native"}, default="portable"
        The arithmetic of the fit (:mod:`~prefpolicy.core.numerics.arithmetic`).
    """

    def __init__(self, C: float = 1.0, tol: float = 1e-4, max_iter: int = 1000,
                 solver: str = "liblinear", revision: int = 4, numerics: str = "portable") -> None:
        self.C = C
        self.tol = tol
        self.max_iter = max_iter
        self.solver = solver
        self.revision = revision
        self.numerics = numerics

    def _fit(self, X: np.ndarray, pairs: np.ndarray,
             labels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        self.coef_ = np.zeros(X.shape[1])
        self.converged_, self.n_rounds_, self.n_active_pairs_ = True, 0, 0
        self.kkt_violation_ = 0.0 if self.solver == "exact" else np.nan
        self.duality_gap_ = 0.0 if self.solver == "exact" and self.revision >= 2 else np.nan
        self.fallback_ = False
        if self.n_pairs_ == 0:
            return

        # Exactness of the reduction: splitting w = w_par + w_perp with w_perp
        # orthogonal to every x_i - x_j leaves all constraints unchanged and
        # only adds ||w_perp||^2, so the optimum lies in the span of the
        # differences, a subspace of the row space of the rows used. With an
        # orthonormal basis B of that row space, w = B.T v gives ||w|| = ||v||
        # and <w, x_i - x_j> = <v, B x_i - B x_j>: the same problem in <= n dims.
        #
        # Policies often share a feature vector (the bins are coarse), so the
        # problem is posed on the distinct rows; pairs that become identical
        # have identical constraints and optimal slacks, so each distinct pair
        # enters once with its multiplicity as weight: again the same objective.
        if self.solver == "exact":
            # Many small dense products: threads cost more in handovers than
            # they gain, and far more on a busy machine.
            with _threads().limit(limits=1, user_api="blas"):
                distinct, local, weight = distinct_pairs(X, pairs, labels)
                Z, basis = _coordinates(distinct, self.revision, self._numerics)
                v = self._solve_exact(Z, local, weight.astype(np.float64))
        else:
            used = np.unique(pairs)
            distinct, inverse = np.unique(X[used], axis=0, return_inverse=True)
            row = np.empty(X.shape[0], dtype=np.intp)
            row[used] = inverse.ravel()
            local, weight = np.unique(row[pairs], axis=0, return_counts=True)
            Z, basis = _reduced_basis(distinct, self._numerics)
            v = self._solve_working_set(Z, local, weight.astype(np.float64))
        self.coef_ = self._numerics.matmul(basis, v)

    def _solve_exact(self, Z: np.ndarray, pairs: np.ndarray, weight: np.ndarray) -> np.ndarray:
        mm = self._numerics.matmul
        found = solve_exact(Z, pairs, self.C * weight, revision=self.revision,
                            numerics=self._numerics)
        self.n_rounds_ = found.n_steps
        self.kkt_violation_ = found.kkt_violation
        self.duality_gap_ = found.gap
        self.converged_ = found.certified
        if found.certified:
            self.n_active_pairs_ = int(weight[found.alpha > 0].sum())
            return found.v
        # Never a wrong answer: liblinear run to a tight tolerance, or the
        # best uncertified candidate where that is lower still on (P).
        self.fallback_ = True
        # Within max_iter, so that it costs no more than liblinear would.
        v = self._solve_working_set(Z, pairs, weight, tol=min(self.tol, 1e-10))

        def objective(v: np.ndarray) -> float:
            u = mm(Z, v)
            slack = np.maximum(0.0, 1.0 - (u[pairs[:, 0]] - u[pairs[:, 1]]))
            return cast(float, mm(0.5 * v, v) + mm(self.C * weight, slack))

        return found.v if objective(found.v) < objective(v) else v

    def _solve_working_set(self, Z: np.ndarray, pairs: np.ndarray, weight: np.ndarray,
                           tol: float | None = None,
                           max_iter: int | None = None) -> np.ndarray:
        """Solve (P) on the rows of Z, handing liblinear only the pairs that matter.

        A total order of t policies implies t(t-1)/2 pairs, but at the optimum
        most of them hold with margin > 1: their slack and multiplier are zero,
        so leaving them out changes nothing.  Start from the pairs of
        neighbours in the order, solve, add every left-out pair whose margin
        falls below 1, and repeat; when none is left, the solution satisfies
        the optimality conditions of the full problem, whose w is unique.
        Checking a margin costs two lookups in the utilities Z @ v, never a
        difference vector.
        """
        wins = np.bincount(pairs[:, 0], weights=weight, minlength=Z.shape[0])
        position = np.empty(Z.shape[0], dtype=np.intp)
        position[np.argsort(-wins, kind="stable")] = np.arange(Z.shape[0])
        active = np.abs(position[pairs[:, 0]] - position[pairs[:, 1]]) <= 1
        if not active.any():
            active[0] = True
        self.n_rounds_ = 0
        self.converged_ = True
        while True:
            self.n_rounds_ += 1
            v = self._solve(Z, pairs[active], weight[active], tol, max_iter)
            utility = self._numerics.matmul(Z, v)
            margin = utility[pairs[:, 0]] - utility[pairs[:, 1]]
            violated = ~active & (margin < 1.0 - self._margin_tol)
            if not violated.any():
                self.n_active_pairs_ = int(weight[active].sum())
                return v
            active |= violated

    # Left-out pairs must hold to this margin; liblinear's own tolerance is
    # looser than this on the pairs it sees.
    _margin_tol = 1e-6

    def _solve(self, Z: np.ndarray, pairs: np.ndarray, weight: np.ndarray,
               tol: float | None = None, max_iter: int | None = None) -> np.ndarray:
        if len(pairs) == 1:
            # One constraint of weight c: w = a d minimises
            # 1/2 a^2 ||d||^2 + C c max(0, 1 - a ||d||^2).
            d = Z[pairs[0, 0]] - Z[pairs[0, 1]]
            dd = self._numerics.matmul(d, d)  # 0 for two policies with the same features: w = 0
            return cast(np.ndarray,
                        (self.C * weight[0] if dd == 0 else min(self.C * weight[0], 1.0 / dd)) * d)
        # Negating both the difference and the label leaves y * <w, d>, so the
        # hinge objective is unchanged while liblinear gets two classes; the
        # negation is a swap of the two indices of every other pair.
        local = pairs.copy()
        local[1::2] = local[1::2, ::-1]
        labels = np.ones(len(local))
        labels[1::2] = -1.0
        D = np.take(Z, local[:, 0], axis=0)
        for start in range(0, len(local), 8192):  # no second (n_pairs, r) temporary
            D[start:start + 8192] -= Z[local[start:start + 8192, 1]]
        svc = LinearSVC(C=self.C, loss="hinge", dual=True, fit_intercept=False,
                        tol=self.tol if tol is None else tol,
                        max_iter=self.max_iter if max_iter is None else max_iter,
                        random_state=0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            v: np.ndarray = svc.fit(D, labels, sample_weight=weight).coef_.ravel()
        if any(issubclass(w.category, ConvergenceWarning) for w in caught):
            self.converged_ = False
        return v

    def _utility(self, X: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, self._numerics.matmul(X, self.coef_))


class KernelRankSVM(RankerMixin, BaseEstimator):
    """RankSVM of problem (P) in the RKHS of a Gaussian kernel.

    Parameters
    ----------
    C : float, default=1.0
        Weight of the summed pair slacks, exactly as in (P).
    gamma : float, default=1e-3
        Kernel width in ``k(x, y) = exp(-gamma ||x - y||^2)``.
    tol : float, default=1e-4
        Stopping tolerance of the liblinear dual solver.
    max_iter : int, default=1000
        Maximum number of liblinear iterations.
    solver : {"liblinear", "exact"}, default="liblinear"
        Solver of the linear problem on the empirical kernel map, see
        :class:`LinearRankSVM`.
    revision : {1, 2, 3, 4}, default=4
        Revision of the ``"exact"`` solver, see :class:`LinearRankSVM`.
    numerics : {"portable", "native"}, default="portable"
        The arithmetic of the kernel (:mod:`~prefpolicy.core.numerics.arithmetic`).

    Attributes
    ----------
    X_fit_ : ndarray of shape (n_samples, n_features)
        Training points, the kernel expansion centres.
    components_ : ndarray of shape (n_samples, n_components)
        Empirical kernel map ``Phi(x) = k(x, X_fit_) @ components_``.
    linear_ : LinearRankSVM
        The linear ranker fitted on ``Phi(X_fit_)``.
    alpha_ : ndarray of shape (n_samples,)
        Expansion weights: the utility is ``k(x, X_fit_) @ alpha_``.
    n_features_in_ : int
        Number of features seen during fit.
    n_pairs_ : int
        Number of pairs handed to the solver (pairs of identical rows are dropped).
    """

    def __init__(self, C: float = 1.0, gamma: float = 1e-3, tol: float = 1e-4,
                 max_iter: int = 1000, solver: str = "liblinear", revision: int = 4,
                 numerics: str = "portable") -> None:
        self.C = C
        self.gamma = gamma
        self.tol = tol
        self.max_iter = max_iter
        self.solver = solver
        self.revision = revision
        self.numerics = numerics

    def _fit(self, X: np.ndarray, pairs: np.ndarray,
             labels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        # Representer theorem: the optimal f is a combination of k(., x_i) over
        # the training points. With K = U diag(lam) U.T, the map
        # Phi(x) = k(x, X) U diag(lam)^-1/2 turns f = Phi(.) @ v into
        # alpha = U diag(lam)^-1/2 v with ||f||_H^2 = alpha.T K alpha = ||v||^2
        # and f(x_i) = Phi(x_i) @ v, so the linear problem on Phi(X) is the
        # kernel problem; dropped eigenvalues are at rounding-noise level.
        K = rbf_kernel(X, gamma=self.gamma, numerics=self._numerics)
        if self._numerics.portable:
            lam, U = self._numerics.eigh(K)
        else:
            lam, U = linalg.eigh(K, check_finite=False)
        keep = lam > lam[-1] * X.shape[0] * np.finfo(np.float64).eps
        lam, U = lam[keep], U[:, keep]
        # A copy, so that refilling the caller's archive buffer cannot move the utility.
        self.X_fit_ = X.copy()
        self.components_ = U / np.sqrt(lam)
        self.linear_ = LinearRankSVM(C=self.C, tol=self.tol, max_iter=self.max_iter,
                                     solver=self.solver, revision=self.revision,
                                     numerics=self.numerics)
        # On the training set Phi(X) = K U diag(lam)^-1/2 = U diag(lam)^1/2.
        self.linear_.fit(U * np.sqrt(lam), pairs=pairs)
        self.alpha_ = self._numerics.matmul(self.components_, self.linear_.coef_)

    def _utility(self, X: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, self._numerics.matmul(rbf_kernel(X, self.X_fit_, gamma=self.gamma,
                                                                 numerics=self._numerics),
                                                      self.alpha_))
