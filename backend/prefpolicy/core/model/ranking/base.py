"""What both RankSVMs share: the checks of their input and parameters, and the
scikit-learn plumbing (fit from levels or pairs, utility, pairwise accuracy)."""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING, Self, cast

import numpy as np
from numpy.typing import ArrayLike
from sklearn.utils.validation import check_is_fitted, validate_data

from ...numerics.arithmetic import Numerics, numerics
from .exact import REVISIONS
from .rows import row_labels

if TYPE_CHECKING:
    from sklearn.utils import Tags

SOLVERS = ("liblinear", "exact")


def _as_levels(y: ArrayLike, n_samples: int | None = None) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 1:
        raise ValueError(f"y must be a 1-d array of relevance levels, got shape {y.shape}.")
    if n_samples is not None and y.shape[0] != n_samples:
        raise ValueError(f"y has {y.shape[0]} levels but X has {n_samples} rows.")
    if y.dtype.kind not in "biuf":
        try:
            y = y.astype(np.float64)
        except (TypeError, ValueError):
            msg = f"Unknown label type: y must hold numeric relevance levels, got {y.dtype}."
            raise ValueError(msg) from None
    if not np.all(np.isfinite(y)):
        raise ValueError("y contains NaN or infinite relevance levels.")
    return y


def pairs_from_levels(y: ArrayLike) -> np.ndarray:
    """Every strictly ordered pair of a vector of relevance levels.

    Parameters
    ----------
    y : array-like of shape (n_samples,)
        Relevance levels; higher is better. Equal levels are ties and give no pair.

    Returns
    -------
    pairs : ndarray of shape (n_pairs, 2), dtype intp
        Rows ``(better, worse)`` with ``y[better] > y[worse]``.
    """
    y = _as_levels(y)
    better, worse = np.nonzero(y[:, None] > y[None, :])
    return np.column_stack((better, worse)).astype(np.intp, copy=False)


def _check_pairs(n_samples: int, y: ArrayLike | None, pairs: ArrayLike | None) -> np.ndarray:
    if y is None and pairs is None:
        raise ValueError("fit requires y to be passed, but the target y is None; give y or pairs.")
    if y is not None and pairs is not None:
        raise ValueError("Pass exactly one of y (relevance levels) or pairs, not both.")
    if pairs is None:
        return pairs_from_levels(_as_levels(cast(ArrayLike, y), n_samples))  # y given
    pairs = np.asarray(pairs)
    if pairs.size == 0:
        return np.empty((0, 2), dtype=np.intp)
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise ValueError(f"pairs must have shape (n_pairs, 2), got {pairs.shape}.")
    if pairs.dtype.kind not in "iu":
        raise ValueError(f"pairs must hold integer row indices, got dtype {pairs.dtype}.")
    if pairs.min() < 0 or pairs.max() >= n_samples:
        raise ValueError(f"pairs index out of range for X with {n_samples} rows.")
    if np.any(pairs[:, 0] == pairs[:, 1]):
        raise ValueError("pairs contains a pair (i, i) comparing a row with itself.")
    return pairs.astype(np.intp, copy=False)


def _check_params(est: RankerMixin) -> None:
    for name in ("C", "tol") + (("gamma",) if hasattr(est, "gamma") else ()):
        value = getattr(est, name)
        if not isinstance(value, numbers.Real) or not np.isfinite(cast(float, value)) \
                or value <= 0:
            raise ValueError(f"{name} must be a positive finite number, got {value!r}.")
    if not isinstance(est.max_iter, numbers.Integral) or est.max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {est.max_iter!r}.")
    if not isinstance(est.solver, str) or est.solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {est.solver!r}.")
    if isinstance(est.revision, bool) or est.revision not in REVISIONS:
        raise ValueError(f"revision must be one of {REVISIONS}, got {est.revision!r}.")


class RankerMixin:
    """Shared fit / predict / score plumbing; subclasses implement ``_fit`` and ``_utility``
    and take a ``numerics`` setting (:mod:`~prefpolicy.core.numerics.arithmetic`)."""

    numerics: str  # the subclass's parameters
    C: float
    tol: float
    max_iter: int
    solver: str
    revision: int

    if TYPE_CHECKING:
        # The subclass's: learn from the rows, the pairs and their labels (``row_labels``
        # and the pairs' ends'); the utility of rows.
        def _fit(self, X: np.ndarray, pairs: np.ndarray,
                 labels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None: ...

        def _utility(self, X: np.ndarray) -> np.ndarray: ...

    @property
    def _numerics(self) -> Numerics:
        """The functions of the estimator's ``numerics``."""
        return numerics(self.numerics)

    def __sklearn_tags__(self) -> Tags:
        # A mixin: BaseEstimator, after it in the estimators' bases, defines it.
        tags: Tags = super().__sklearn_tags__()  # type: ignore[misc]
        tags.target_tags.required = True
        tags.target_tags.one_d_labels = True
        return tags

    def fit(self, X: ArrayLike, y: ArrayLike | None = None, *,
            pairs: ArrayLike | None = None) -> Self:
        """Learn the utility from relevance levels ``y`` or from explicit ``pairs``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Feature vectors of the ranked items.
        y : array-like of shape (n_samples,), default=None
            Relevance levels, higher is better; every ``y[i] > y[j]`` is a pair.
        pairs : array-like of shape (n_pairs, 2), default=None
            Integer rows ``(better, worse)`` indexing ``X``.

        Returns
        -------
        self : object
            The fitted estimator.
        """
        _check_params(self)
        X = cast(np.ndarray, validate_data(self, X, dtype=np.float64))
        pairs = _check_pairs(X.shape[0], y, pairs)
        # Identical rows give a zero difference whose slack is the constant 1;
        # detected in input space, where equality is exact.
        labels = row_labels(X)
        ends = labels[0].take(pairs)
        keep = ends[:, 0] != ends[:, 1]
        if not keep.all():
            # compress, not a boolean index: the same rows, several times faster.
            pairs, ends = pairs.compress(keep, axis=0), ends.compress(keep, axis=0)
        self.n_pairs_ = int(pairs.shape[0])
        self._fit(X, pairs, (*labels, ends))
        return self

    def decision_function(self, X: ArrayLike) -> np.ndarray:
        """Learned utility of each row; higher is better.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Points to evaluate.

        Returns
        -------
        utility : ndarray of shape (n_samples,)
            Utility of each row.
        """
        check_is_fitted(self, "n_pairs_")
        return self._utility(validate_data(self, X, dtype=np.float64, reset=False))

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Same as :meth:`decision_function`: the utility, higher is better."""
        return self.decision_function(X)

    def score(self, X: ArrayLike, y: ArrayLike) -> float:
        """Pairwise accuracy of the utility on relevance levels ``y``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Points to rank.
        y : array-like of shape (n_samples,)
            True relevance levels; higher is better.

        Returns
        -------
        score : float
            Fraction of pairs with ``y[i] > y[j]`` whose utility is strictly
            greater for ``i``; 1.0 when there is no such pair.
        """
        utility = self.decision_function(X)
        pairs = pairs_from_levels(_as_levels(y, utility.shape[0]))
        if pairs.shape[0] == 0:
            return 1.0
        return float(np.mean(utility[pairs[:, 0]] > utility[pairs[:, 1]]))
