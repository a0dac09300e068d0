"""Where the exact solver's working set of pairs starts (see
:mod:`prefpolicy.core.model.ranking.exact`): the pairs likely to end on or below
margin 1, the only ones that shape the solution."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numpy as np

from ...numerics.arithmetic import PORTABLE
from .pairs import PairDifferences

__all__ = ["near_neighbours", "squared_hinge"]

# Revision 4's line search steps at most this many times Newton's.
LONGEST = 64.0
# Revision 4's start stops after this many systems, converged or not: on 36
# problems (random visitation vectors of 100 to 400 policies, full orders and
# ties, C = 1, 1000 and 1e5) the fits took 859 systems in all, starts included,
# and 8 restarts of the interior point, against 1,040 and 14 with 12 systems.
START_SYSTEMS = 3


def near_neighbours(pairs: np.ndarray, bound: np.ndarray, size: int) -> np.ndarray:
    """Pairs between near neighbours of an order by wins, about ``size`` of them."""
    if len(pairs) <= size:
        return np.ones(len(pairs), dtype=bool)
    t = int(pairs.max()) + 1
    wins = np.bincount(pairs[:, 0], weights=bound, minlength=t)
    position = np.empty(t, dtype=np.intp)
    position[np.argsort(-wins, kind="stable")] = np.arange(t)
    distance = np.abs(position[pairs[:, 0]] - position[pairs[:, 1]])
    return cast(np.ndarray, distance <= np.partition(distance, size)[size])


def squared_hinge(everything: PairDifferences, reach: float,
                  max_iter: int | None = None) -> np.ndarray:
    """The pairs within ``reach`` of margin 1 at the squared hinge's optimum.

    min 1/2 ||v||^2 + sum_k b_k max(0, 1 - m_k)^2 is the same problem with a
    smooth loss, and its optimum is found by Newton's method: on the pairs A
    below margin 1, (I + 2 D_A.T B D_A) v = 2 D_A.T b, until A holds still
    (or ``max_iter`` systems: 12, from revision 4 on ``START_SYSTEMS``).  Its
    margins sort the pairs much like the hinge's: a working set that seldom
    needs to grow.  From revision 4 on, a Newton point that leaves A is not
    taken as such but through an exact line search (:func:`_line_search`),
    which halves the systems to convergence.
    """
    if max_iter is None:
        max_iter = 12 if everything.revision < 4 else START_SYSTEMS
    b = everything.b
    v = np.zeros(everything.r)
    m = everything.margins(v)
    below = None
    searched = everything.revision >= 4
    for _ in range(max_iter):
        now = m < 1.0
        if below is not None and np.array_equal(now, below):
            break
        below = now
        if searched:  # the pairs below once, for both products
            part = everything.subset(below)
            H, rhs = 2.0 * part.gram(part.b), 2.0 * part.transpose(part.b)
        else:
            H = 2.0 * everything.gram(b[below], below)
            rhs = 2.0 * everything.transpose(b[below], below)
        H.flat[:: H.shape[0] + 1] += 1.0
        try:
            point = everything.num.cho_solve(everything.num.cho_factor(H), rhs)
        except np.linalg.LinAlgError:
            break
        if not searched:
            v, m = point, everything.margins(point)
            continue
        reached = everything.margins(point)
        if np.array_equal(reached < 1.0, below):
            v, m = point, reached  # the optimum: its own active set
            break
        step = _line_search(v, point - v, m, reached - m, b, everything.num.matmul)
        v, m = v + step * (point - v), m + step * (reached - m)
    return m < 1.0 + reach


def _line_search(v: np.ndarray, p: np.ndarray, m: np.ndarray, q: np.ndarray, b: np.ndarray,
                 matmul: Callable[..., Any] = PORTABLE.matmul, max_iter: int = 10) -> float:
    """The step in (0, LONGEST] that minimises the squared hinge's objective along p.

    Its derivative, v.p + t p.p - 2 sum_k b_k (1 - m_k - t q_k)_+ q_k, is
    piecewise linear and increasing in t: Newton's method on it, kept inside
    a bracket of its root, ends when the pairs below margin 1 hold still.
    """
    vp, pp = matmul(v, p), matmul(p, p)
    bq = b * q
    bqq, bqm = bq * q, bq * (1.0 - m)

    def pieces(t: float) -> tuple[np.ndarray, float, float]:
        """The pairs below margin 1 at step t, and the derivative's line there."""
        on = (m + t * q < 1.0).astype(np.float64)
        return on, vp - 2.0 * matmul(on, bqm), pp + 2.0 * matmul(on, bqq)

    # Newton's points from a set A larger than the optimum's fall short of it:
    # the step may be longer than 1, up to LONGEST.
    low, high = 0.0, 1.0
    while True:
        on, offset, rate = pieces(high)
        if offset + high * rate >= 0.0:
            break
        if high >= LONGEST:
            return high
        low, high = high, 2.0 * high
    t = high
    for _ in range(max_iter):
        root = -offset / rate  # where the line of the pairs ``on`` meets 0
        if not low < root < high:
            root = 0.5 * (low + high)
        now, offset, rate = pieces(root)
        if np.array_equal(now, on):
            return root
        if offset + root * rate > 0.0:
            high = root
        else:
            low = root
        on, t = now, root
    return t
