"""A Bayesian pairwise-logistic (Bradley–Terry) utility and expected improvement.

The model of ``ppl-ei``: the expert prefers x_i to x_j with probability

    P(i ≻ j | w) = σ(⟨w, x_i − x_j⟩),      prior  w ~ N(0, s²·I),

and the posterior over w is replaced by its Laplace approximation
N(w_MAP, H⁻¹), H the Hessian of the negative log posterior at its mode.

Why the fit lives in the span of the data: the likelihood depends on w only
through its projection on span{x_i}, so with an isotropic prior the mode lies
in that span and H is (1/s²)·I on its orthogonal complement.  Writing
w = U·v with U an orthonormal basis of the rows of X (r ≤ n columns), the
exact Laplace posterior is

    Cov(w) = U·A⁻¹·Uᵀ + s²·(I − U·Uᵀ),    A = I/s² + Uᵀ·Dᵀ·Λ·D·U,

so a direction no demonstrated policy reaches keeps the prior variance s².
That is what makes the model explore: a policy visiting cells that were never
visited has an uncertain utility, hence a large expected improvement.  Every
step costs O(pairs + n²·r), never the 490-dimensional inverse.

Ties (optional) enter as a Gaussian likelihood on the difference,
⟨w, x_i − x_j⟩ ~ N(0, τ²): "these two are about equally good".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import cast

import numpy as np
from numpy.typing import ArrayLike
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from ..numerics.arithmetic import PORTABLE, Numerics, numerics

__all__ = ["BradleyTerryRanker", "backtrack", "expected_improvement", "laplacian"]

_SQRT_2PI = math.sqrt(2.0 * math.pi)


def backtrack(objective: Callable[[np.ndarray], float], v: np.ndarray, value: float,
              step: np.ndarray, decrement: float) -> tuple[np.ndarray, float]:
    """One damped Newton step v − t·step, t halved from 1 until the objective falls by
    at least a quarter of what the decrement promises (or t < 1e-8): every step is then
    a descent.  The new point and its objective."""
    t = 1.0
    while True:
        trial = v - t * step
        trial_value = objective(trial)
        if trial_value <= value - 0.25 * t * decrement or t < 1e-8:
            return trial, trial_value
        t *= 0.5


def _pair_array(pairs: ArrayLike | None, n: int, name: str) -> np.ndarray:
    rows = np.asarray(pairs if pairs is not None else np.empty((0, 2)), dtype=np.intp)
    if rows.size == 0:
        return np.empty((0, 2), dtype=np.intp)
    if rows.ndim != 2 or rows.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n_pairs, 2), got {rows.shape}")
    if rows.min() < 0 or rows.max() >= n:
        raise ValueError(f"{name} index out of range for X with {n} rows")
    return rows


def laplacian(pairs: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Σ_k weights_k·(e_i − e_j)(e_i − e_j)ᵀ over pairs (i, j), as a dense n×n matrix."""
    i, j = pairs[:, 0], pairs[:, 1]
    flat = np.bincount(i * n + i, weights, n * n) + np.bincount(j * n + j, weights, n * n)
    flat -= np.bincount(i * n + j, weights, n * n) + np.bincount(j * n + i, weights, n * n)
    return flat.reshape(n, n)


class BradleyTerryRanker(BaseEstimator):
    """Linear utility J(x) = ⟨w, x⟩ with a Laplace posterior from pairwise preferences.

    Parameters
    ----------
    prior_scale : float, default=3.0
        s, the prior standard deviation of every weight.
    tie_scale : float or None, default=None
        τ of the Gaussian tie likelihood; None ignores ties.
    max_iter : int, default=100
        Newton iterations at most.
    tol : float, default=1e-10
        Stop when the Newton decrement falls below it.
    numerics : {"portable", "native"}, default="portable"
        The arithmetic of the fit (:mod:`~prefpolicy.core.numerics.arithmetic`).

    Attributes
    ----------
    coef_ : ndarray of shape (n_features,)
        w_MAP, the posterior mean of the weights.
    basis_ : ndarray of shape (n_features, rank)
        Orthonormal basis U of the rows of the training X.
    span_cov_ : ndarray of shape (rank, rank)
        A⁻¹, the posterior covariance of the coordinates in that basis.
    n_iter_ : int
    """

    def __init__(self, prior_scale: float = 3.0, tie_scale: float | None = None,
                 max_iter: int = 100, tol: float = 1e-10, numerics: str = "portable"):
        self.prior_scale = prior_scale
        self.tie_scale = tie_scale
        self.max_iter = max_iter
        self.tol = tol
        self.numerics = numerics

    def fit(self, X: ArrayLike, pairs: ArrayLike | None = None,
            ties: ArrayLike | None = None) -> BradleyTerryRanker:
        """Fit on rows of ``X`` and ``pairs`` (better, worse) of row indices.

        ``ties`` (pairs of row indices) are used only when ``tie_scale`` is set.
        """
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or not np.all(np.isfinite(X)):
            raise ValueError("X must be a finite 2-d array")
        s = float(self.prior_scale)
        if not (math.isfinite(s) and s > 0):
            raise ValueError(f"prior_scale must be a positive number, got {self.prior_scale!r}")
        num = numerics(self.numerics)
        n, d = X.shape
        pairs = _pair_array(pairs, n, "pairs")
        ties = _pair_array(ties if self.tie_scale is not None else None, n, "ties")
        if n == 0:
            basis = np.zeros((d, 0))
        else:
            u, sv, _ = num.svd(X.T)
            cutoff = sv[0] * max(n, d) * np.finfo(float).eps if sv.size else 0.0
            basis = u[:, sv > cutoff]
        mm = num.matmul
        Z = mm(X, basis)
        r = Z.shape[1]
        prior_prec = 1.0 / (s * s)
        tie_lap = np.zeros((n, n))
        if len(ties):
            tau = float(cast(float, self.tie_scale))
            tie_lap = laplacian(ties, np.full(len(ties), 1.0 / (tau * tau)), n)
        i, j = (pairs[:, 0], pairs[:, 1]) if len(pairs) else (np.empty(0, np.intp),) * 2

        def neg_log_post(v: np.ndarray) -> float:
            # Margins from the utilities, never the (pairs, rank) rows Z[i].
            f = mm(Z, v)
            m = f[i] - f[j]
            # Python's order: ((0.5·prior_prec)·v) @ v and ((0.5·f) @ tie_lap) @ f.
            return cast(float, mm(0.5 * prior_prec * v, v) + num.logaddexp0(-m).sum()
                        + mm(mm(0.5 * f, tie_lap), f))

        v = np.zeros(r)
        value = neg_log_post(v)
        self.n_iter_ = 0
        for it in range(1, int(self.max_iter) + 1):
            self.n_iter_ = it
            f = mm(Z, v)
            m = f[i] - f[j]
            p_wrong = num.expit(-m)  # σ(−m): the gradient weight of each pair
            coeff = np.bincount(i, p_wrong, n) - np.bincount(j, p_wrong, n)
            grad = prior_prec * v - mm(Z.T, coeff) + mm(Z.T, mm(tie_lap, f))
            lap = laplacian(pairs, p_wrong * (1.0 - p_wrong), n) + tie_lap
            hess = prior_prec * np.eye(r) + mm(mm(Z.T, lap), Z)
            step = num.solve(hess, grad)
            decrement = float(mm(grad, step))
            if decrement < self.tol:
                break
            v, value = backtrack(neg_log_post, v, value, step, decrement)
        f = mm(Z, v)
        p = num.expit(f[i] - f[j])
        lap = laplacian(pairs, p * (1.0 - p), n) + tie_lap
        hess = prior_prec * np.eye(r) + mm(mm(Z.T, lap), Z)
        self.basis_ = basis
        self.span_cov_ = num.inv(hess)
        self.span_cov_ = 0.5 * (self.span_cov_ + self.span_cov_.T)
        self.coef_ = mm(basis, v)
        self.n_features_in_ = d
        return self

    @property
    def _numerics(self) -> Numerics:
        return numerics(self.numerics)

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Posterior mean utility ⟨w_MAP, x⟩ of each row."""
        check_is_fitted(self)
        return cast(np.ndarray, self._numerics.matmul(np.asarray(X, dtype=float), self.coef_))

    def difference_moments(self, X: ArrayLike,
                           reference: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and standard deviation of J(x) − J(reference) for each row x."""
        check_is_fitted(self)
        num = self._numerics
        diff = np.asarray(X, dtype=float) - np.asarray(reference, dtype=float)[None, :]
        mean = num.matmul(diff, self.coef_)
        z = num.matmul(diff, self.basis_)
        outside = np.maximum(num.rowdots(diff, diff) - num.rowdots(z, z), 0.0)
        inside = num.rowdots(num.matmul(z, self.span_cov_), z)
        var = float(self.prior_scale) ** 2 * outside + np.maximum(inside, 0.0)
        return mean, np.sqrt(var)


    def visit_difference_moments(self, cells: np.ndarray,
                                 reference: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`difference_moments` for rows x that average one-hot vectors.

        Row k of ``cells`` (shape (n, H), feature indices) stands for
        x_k = (1/H)·Σ_t e_{cells[k, t]}, the visitation features of a
        trajectory; every product with x_k is a sum over H cells, so the
        n × n_features matrix is never built.
        """
        check_is_fitted(self)
        cells = np.asarray(cells, dtype=np.intp)
        reference = np.asarray(reference, dtype=float)
        n, h = cells.shape
        total = np.zeros(n)
        z = np.zeros((n, self.basis_.shape[1]))
        cross = np.zeros(n)
        for t in range(h):
            total += self.coef_[cells[:, t]]
            z += self.basis_[cells[:, t]]
            cross += reference[cells[:, t]]
        return self.visit_moments((total, z, cross, _equal_pairs(cells)), h, reference)

    def visit_moments(self, sums: tuple[np.ndarray, ...], h: int,
                      reference: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`visit_difference_moments` from its sums over each row's ``h`` cells:
        (Σ coef_, Σ basis_ rows, Σ reference, Σ (cells' counts)²), as they come from
        the loop above or from the compiled rollout
        (:func:`~prefpolicy.core.sim.compiled.visit_sums`)."""
        num = self._numerics
        reference = np.asarray(reference, dtype=float)
        if num.portable and self.basis_.shape[1]:
            from ..sim import compiled  # numba comes with the first rollout, not the package

            moments = compiled.visit_moments(sums, h, num.matmul(reference, self.coef_),
                                             num.matmul(reference, self.basis_),
                                             num.matmul(reference, reference), self.span_cov_,
                                             float(self.prior_scale) ** 2)
            return cast(tuple[np.ndarray, np.ndarray], moments)
        return self._visit_moments_numpy(sums, h, reference)

    def _visit_moments_numpy(self, sums: tuple[np.ndarray, ...], h: int,
                             reference: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`visit_moments` in numpy (native numerics, an empty span; portable
        numerics give the same bits compiled, row by row)."""
        total, z, cross, same = sums
        num = self._numerics
        reference = np.asarray(reference, dtype=float)
        mean = total / h - num.matmul(reference, self.coef_)
        z = z / h - num.matmul(reference, self.basis_)
        # ‖x‖² = Σ_cells (months in the cell / H)²: count equal pairs of months.
        norm2 = same / (h * h) - 2.0 * cross / h + num.matmul(reference, reference)
        outside = norm2 - num.rowdots(z, z)
        # Below 1e-12 it is rounding (a one-month difference in one cell is ≥ 2/H²).
        outside[outside < 1e-12] = 0.0
        inside = num.rowdots(num.matmul(z, self.span_cov_), z)
        var = float(self.prior_scale) ** 2 * outside + np.maximum(inside, 0.0)
        return mean, np.sqrt(var)


def _equal_pairs(cells: np.ndarray) -> np.ndarray:
    """Per row, the ordered pairs (s, t) of positions holding the same cell: Σ counts².

    Compared all against all for a patient's H months; for a cohort's n·H
    patient-months, counted on the sorted row instead (the same integers).
    """
    n, h = cells.shape
    if h <= 32:
        return cast(np.ndarray, (cells[:, :, None] == cells[:, None, :]).sum(axis=(1, 2)))
    ordered = np.sort(cells, axis=1)
    starts = np.ones((n, h), dtype=bool)
    starts[:, 1:] = ordered[:, 1:] != ordered[:, :-1]
    run = np.cumsum(starts, axis=1) - 1 + (np.arange(n) * h)[:, None]
    counts = np.bincount(run.ravel(), minlength=n * h)
    return cast(np.ndarray, (counts * counts).reshape(n, h).sum(axis=1))


def expected_improvement(mean: ArrayLike, std: ArrayLike,
                         numerics: Numerics = PORTABLE) -> np.ndarray:
    """E[max(0, Y)] for Y ~ N(mean, std²), elementwise (max(0, mean) where std = 0), in
    ``numerics``' arithmetic."""
    mean = np.asarray(mean, dtype=float)
    std = np.asarray(std, dtype=float)
    out = np.maximum(mean, 0.0)
    pos = std > 0
    z = mean[pos] / std[pos]
    out[pos] = (mean[pos] * numerics.ndtr(z)
                + std[pos] * numerics.exp(-0.5 * z * z) / _SQRT_2PI)
    return cast(np.ndarray, out)
