"""Exact duplicate detection for the ranking problem, without sorting rows."""

import functools

import numpy as np

__all__ = ["distinct_pairs", "row_labels"]


def row_labels(X):
    """Label rows so that two labels are equal exactly when the rows are.

    Returns the labels, numbered in the order of each label's first row, and
    the first row of each label.  Rows are grouped by a fixed projection of
    theirs, which equal rows share, and each group is checked entry by entry
    (float equality: -0.0 equals 0.0; X is finite): much faster than sorting
    or hashing whole rows.  A group whose rows are not all equal, which a
    projection makes unlikely but possible, sends the whole matrix to
    :func:`_hashed_labels`.
    """
    X = np.asarray(X)
    if X.shape[0] == 0 or X.shape[1] == 0:
        return _hashed_labels(X)
    # einsum sums every row in the same order, so equal rows get equal keys.
    return _grouped_labels(X, np.einsum("ij,j->i", X, _projection(X.shape[1])))


@functools.lru_cache(maxsize=8)
def _projection(n_features):
    """Fixed weights, irregular enough that unequal rows seldom share a key."""
    return np.random.default_rng(0x5eed).uniform(0.5, 1.5, n_features)


def _grouped_labels(X, key):
    """:func:`row_labels` from keys that equal rows share."""
    order = np.argsort(key, kind="stable")
    same = key[order[1:]] == key[order[:-1]]
    if same.any():
        # A run of equal keys is one label when each row equals the one before.
        left, right = order[:-1][same], order[1:][same]
        if not (X[left] == X[right]).all():
            return _hashed_labels(X)
    # Each run's first row (the smallest index: the sort is stable) names it.
    starts = np.flatnonzero(np.concatenate(([True], ~same)))
    run = np.cumsum(np.concatenate(([True], ~same))) - 1
    owner = np.empty(len(key), dtype=np.intp)
    owner[order] = order[starts][run]
    first = np.sort(order[starts])
    return np.searchsorted(first, owner), first


def _hashed_labels(X):
    """:func:`row_labels` by hashing the bytes of each row; adding 0.0 turns
    -0.0 into 0.0, so that byte equality is float equality (X is finite)."""
    seen = {}
    labels = np.fromiter((seen.setdefault(row.tobytes(), k) for k, row in
                          enumerate(np.ascontiguousarray(X + 0.0))),
                         dtype=np.intp, count=X.shape[0])
    first = np.fromiter(seen.values(), dtype=np.intp, count=len(seen))
    return np.searchsorted(first, labels), first


def distinct_pairs(X, pairs, labels=None):
    """The distinct rows used by ``pairs``, the pairs on them and their counts.

    The same reduction as np.unique on rows and on pairs, in no particular
    order, without sorting rows.  ``labels``, if given, is ``row_labels(X)``
    and the labels of the pairs' ends, ``labels[pairs]``.
    """
    labels, first, ends = (*row_labels(X), None) if labels is None else labels
    if ends is None:
        ends = labels.take(pairs)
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
