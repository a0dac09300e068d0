"""Where the exact solver's working set of pairs starts (see
:mod:`prefpolicy.core.ranking_exact`): the pairs likely to end on or below
margin 1, the only ones that shape the solution."""

import numpy as np
from scipy import linalg

from .ranking_pairs import PairDifferences, cho_factor, cho_solve

__all__ = ["near_neighbours", "squared_hinge"]


def near_neighbours(pairs, bound, size):
    """Pairs between near neighbours of an order by wins, about ``size`` of them."""
    if len(pairs) <= size:
        return np.ones(len(pairs), dtype=bool)
    t = int(pairs.max()) + 1
    wins = np.bincount(pairs[:, 0], weights=bound, minlength=t)
    position = np.empty(t, dtype=np.intp)
    position[np.argsort(-wins, kind="stable")] = np.arange(t)
    distance = np.abs(position[pairs[:, 0]] - position[pairs[:, 1]])
    return distance <= np.partition(distance, size)[size]


def squared_hinge(everything: PairDifferences, reach, max_iter=12):
    """The pairs within ``reach`` of margin 1 at the squared hinge's optimum.

    min 1/2 ||v||^2 + sum_k b_k max(0, 1 - m_k)^2 is the same problem with a
    smooth loss, and its optimum is found by Newton's method: on the pairs A
    below margin 1, (I + 2 D_A.T B D_A) v = 2 D_A.T b, until A holds still
    (or ``max_iter`` systems).  Its margins sort the pairs much like the
    hinge's: a working set that seldom needs to grow.
    """
    b = everything.b
    v = np.zeros(everything.r)
    below = None
    for _ in range(max_iter):
        now = everything.margins(v) < 1.0
        if below is not None and np.array_equal(now, below):
            break
        below = now
        H = 2.0 * everything.gram(b[below], below)
        H.flat[:: H.shape[0] + 1] += 1.0
        try:
            v = cho_solve(cho_factor(H), 2.0 * everything.transpose(b[below], below))
        except linalg.LinAlgError:
            break
    return everything.margins(v) < 1.0 + reach
