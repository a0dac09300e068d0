"""Exact duplicate detection for the ranking problem, without sorting rows."""

from __future__ import annotations

import functools
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["distinct_pairs", "row_labels"]


def row_labels(X: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Label rows so that two labels are equal exactly when the rows are.

    Returns the labels, numbered in the order of each label's first row, and
    the first row of each label.  Rows are grouped by a key that equal rows
    share, and each group is checked entry by entry: much faster than sorting
    or hashing whole rows.  The key sums the entries' bits times fixed odd
    weights in integers modulo 2^63, exact in any order of summation; -0.0
    differs from 0.0 in the top bit alone, which the modulus drops, so equal
    floats give equal keys (X is finite).  A group whose rows are not all
    equal, which such keys make unlikely but possible, sends the whole matrix
    to :func:`_hashed_labels`.
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.shape[0] == 0 or X.shape[1] == 0:
        return _hashed_labels(X)
    key = (X.view(np.uint64) @ _weights(X.shape[1])) & np.uint64(2**63 - 1)
    return _grouped_labels(X, key)


@functools.lru_cache(maxsize=8)
def _weights(n_features: int) -> np.ndarray:
    """Fixed odd 64-bit weights, irregular enough that unequal rows seldom share a key."""
    weights = np.random.default_rng(0x5eed).integers(0, 2**63, n_features, dtype=np.uint64)
    return weights * np.uint64(2) + np.uint64(1)


def _grouped_labels(X: np.ndarray, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`row_labels` from keys that equal rows share."""
    order = np.argsort(key, kind="stable")
    same = key[order[1:]] == key[order[:-1]]
    if same.any():
        # A run of equal keys is one label when each row equals the one before.
        left, right = order[:-1][same], order[1:][same]
        if not (X[left] == X[right]).all():
            return _hashed_labels(X)
    # Each run's first row (the smallest index: the sort is stable) names it.
    new = np.concatenate(([True], ~same))
    starts = np.flatnonzero(new)
    run = np.cumsum(new) - 1
    owner = np.empty(len(key), dtype=np.intp)
    owner[order] = order[starts][run]
    first = np.sort(order[starts])
    return np.searchsorted(first, owner), first


def _hashed_labels(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`row_labels` by hashing the bytes of each row; adding 0.0 turns
    -0.0 into 0.0, so that byte equality is float equality (X is finite)."""
    seen: dict[bytes, int] = {}
    labels = np.fromiter((seen.setdefault(row.tobytes(), k) for k, row in
                          enumerate(np.ascontiguousarray(X + 0.0))),
                         dtype=np.intp, count=X.shape[0])
    first = np.fromiter(seen.values(), dtype=np.intp, count=len(seen))
    return np.searchsorted(first, labels), first


def distinct_pairs(X: np.ndarray, pairs: np.ndarray,
                   labels: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct rows used by ``pairs``, the pairs on them and their counts.

    The same reduction as np.unique on rows and on pairs, in no particular
    order, without sorting rows.  ``labels``, if given, is ``row_labels(X)``
    and the labels of the pairs' ends, ``labels[pairs]``.
    """
    # The parameter, rebound to the row labels themselves.
    labels, first, ends = (*row_labels(X), None) if labels is None else labels  # type: ignore[assignment]
    if ends is None:
        ends = cast(np.ndarray, labels).take(pairs)
    # np.unique(labels[pairs], return_inverse=True) without sorting the pairs:
    # the labels in use, in order, and each pair's positions among them.
    in_use = np.bincount(ends.ravel(), minlength=len(first)).astype(bool)
    used = np.flatnonzero(in_use)
    # Every label in use (the usual case): the positions are the labels.
    local = ends if len(used) == len(first) else (np.cumsum(in_use) - 1).take(ends)
    t = len(used)
    code = local[:, 0] * t
    code += local[:, 1]
    if t * t <= 4 * len(code) + 1024:
        counts = np.bincount(code, minlength=t * t)
        code = np.flatnonzero(counts)
        counts = counts.take(code)
    else:
        code, counts = np.unique(code, return_counts=True)
    # Written in place: np.column_stack(np.divmod(code, t)) costs twice as much.
    local = np.empty((len(code), 2), dtype=code.dtype)
    np.divmod(code, t, out=(local[:, 0], local[:, 1]))
    return X.take(first[used], axis=0), local, counts
