"""Exact duplicate detection for the ranking problem, by hashing rows instead of sorting them."""

import numpy as np

__all__ = ["distinct_pairs", "row_labels"]


def row_labels(X):
    """Label rows so that two labels are equal exactly when the rows are.

    Returns the labels and the first row of each label.  Hashing the bytes
    is much faster than sorting rows; adding 0.0 turns -0.0 into 0.0, so
    that byte equality is float equality (X is finite).
    """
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
        ends = labels[pairs]
    # np.unique(labels[pairs], return_inverse=True) without sorting the pairs:
    # the labels in use, in order, and each pair's positions among them.
    in_use = np.zeros(len(first), dtype=bool)
    in_use[ends.ravel()] = True
    used = np.flatnonzero(in_use)
    # Every label in use (the usual case): the positions are the labels.
    local = ends if len(used) == len(first) else (np.cumsum(in_use) - 1)[ends]
    t = len(used)
    code = local[:, 0] * t + local[:, 1]
    if t * t <= 4 * len(code) + 1024:
        counts = np.bincount(code, minlength=t * t)
        code = np.flatnonzero(counts)
        counts = counts[code]
    else:
        code, counts = np.unique(code, return_counts=True)
    return X[first[used]], np.column_stack(np.divmod(code, t)), counts
