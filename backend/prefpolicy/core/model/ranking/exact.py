"""An exact solver of the pairwise hinge problem (P) in a reduced basis.

The problem, on the rows z_i of Z and pairs k = (i_k, j_k) with bounds
b_k = C * weight_k, is

    min_v  1/2 ||v||^2 + sum_k b_k max(0, 1 - m_k),   m_k = <v, z_i - z_j>,

and a v is optimal if and only if there are multipliers alpha_k in [0, b_k]
with v = sum_k alpha_k (z_i - z_j) and

    alpha_k = 0 where m_k > 1,   alpha_k = b_k where m_k < 1.

So the solution is fixed by the partition of the pairs into L (m > 1),
F (m = 1) and U (m < 1): v = v_U + D_F.T alpha_F with D_F v = 1, a linear
system on the free pairs only.  The partition is read off the iterates of a
primal-dual interior-point method on the dual box QP, whose iterates approach
the optimal face from inside, so that which bound a multiplier tends to is
plain long before convergence; the linear system is then solved on that
partition ("crossover") and the answer is accepted only when every pair
satisfies its condition, to rounding.  The interior point runs on a working
set of pairs, grown from those whose margin comes near 1.

Revision 2 has a second certificate: the duality gap.  For v = D.T alpha with
alpha in [0, b], P(v) - P* <= P(v) - D(alpha), so an iterate whose gap over
every pair is at most GAP_TOL of P(v) is that close to the optimum in
objective, whatever its partition.  That is what ends the large, degenerate
fits of PPL-Parametric (most pairs at C, thousands on the margin in a space of
a few hundred dimensions), whose partitions rarely pass; their working sets
also shrink, the pairs whose multiplier has settled at a bound being frozen
there, and a gap that does not close undoes it.

Revision 3 starts a large problem's working set where it will end: with the
pairs near margin 1 at the optimum of the same problem with the squared hinge,
which Newton's method finds in a few linear systems
(:mod:`prefpolicy.core.model.ranking.start`).  Revision 2's working sets, grown from
near neighbours, start over two or three times on a full order of a few
hundred items.

Revision 4 makes each iteration cheaper and takes fewer of them: the rows are
the features used themselves where that is no larger a system (the visitation
vectors' dozen nonzeros then multiply as a sparse matrix, and no SVD is
needed); the squared hinge's Newton points go through an exact line search
(half the systems); on dense rows, where a factorisation costs many solves, the
interior point adds Gondzio's centrality correctors, two more solves with the
factor it already has; and a partition of dependent free pairs is solved with
their differences formed.

Nothing of size n_pairs x rank is formed: margins are differences of the
utilities Z v, sums over pairs land on the items with bincount, and the
interior-point systems are rank x rank through the item Laplacian.
"""

from __future__ import annotations

from typing import NamedTuple, cast

import numpy as np

from ...numerics.arithmetic import PORTABLE, Numerics
from .ipm import InteriorPoint
from .pairs import PairDifferences, SparseRows
from .start import near_neighbours, squared_hinge

__all__ = ["ExactSolution", "solve_exact", "GAP_TOL", "REVISIONS"]


class ExactSolution(NamedTuple):
    """What :func:`solve_exact` found.

    Attributes
    ----------
    v : ndarray of shape (rank,)
        The solution in the reduced basis.
    alpha : ndarray of shape (n_pairs,)
        Dual multipliers, within [0, b].
    certified : bool
        Whether every pair satisfies its optimality condition.
    kkt_violation : float
        Largest violation of those conditions in units of their rounding
        tolerance; at most 1 when certified.
    n_steps : int
        Interior-point iterations plus partition solves.
    gap : float
        Relative duality gap of (v, alpha) over every pair, (P(v) - D(alpha))
        / P(v): an upper bound on v's relative distance from the optimum of (P).
    """

    v: np.ndarray
    alpha: np.ndarray
    certified: bool
    kkt_violation: float
    n_steps: int
    gap: float = float("nan")


def _corrected(everything: PairDifferences, free: np.ndarray, upper: np.ndarray,
               alpha0: np.ndarray, tries: int = 8,
               solved: tuple[np.ndarray, np.ndarray] | None = None,
               ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
    """Re-solve a partition after moving the pairs that break their condition.

    Meant for an almost right partition, where a few moves finish the job.
    ``solved``, if given, is this partition's solution already (v, alpha).
    Returns v, alpha, the worst violation and the margins, or None.
    """
    for _ in range(tries):
        v, alpha = everything.solve_partition(free, upper, alpha0) if solved is None else solved
        solved = None
        m = everything.margins(v)
        viol = everything.violations(v, alpha, m)
        if viol.max() <= 1.0:
            return v, alpha, float(viol.max()), m
        # Only the worst offenders move: an inconsistent system spreads its
        # residual over many pairs that are right.
        bad = viol >= 0.5 * viol.max()
        lower = ~free & ~upper
        # A free pair off margin 1 means the system had no solution: it
        # belongs to the bound on its side.
        to_lower = bad & free & ((alpha < 0.0) | (m > 1.0))
        to_upper = bad & free & ((alpha > everything.b) | (m < 1.0)) & ~to_lower
        to_free = bad & ((lower & (m < 1.0)) | (upper & (m > 1.0)))
        free = (free & ~to_lower & ~to_upper) | to_free
        upper = (upper & ~to_free) | to_upper
        alpha0 = np.clip(alpha, 0.0, everything.b)
    return None


# Revision 2 accepts an iterate whose duality gap over every pair is below
# this share of the objective; revision 1 only a partition's exact solution.
GAP_TOL = 1e-10
# Revision 2 tries no crossover with more than this many free pairs per dimension.
DEGENERATE = 10
# Revision 2 shrinks working sets of at least this many pairs, first at this gap.
SHRINK_ABOVE = 20_000
SHRINK_GAP = 1e-4
# Revision 2's working set starts with every pair when there are at most this many.
SMALL = 5_000
# Revision 3 starts a large problem's working set from the squared hinge's
# margins, with the pairs below 1 + this.
START_REACH = 0.5
REVISIONS = (1, 2, 3, 4)
# The duality gap over every pair is computed only where the working set's own,
# a lower bound of it, is at most this many times GAP_TOL: far above the
# rounding of either, so that the answer is the same as without the shortcut.
BOUND_MARGIN = 10.0


def solve_exact(Z: np.ndarray, pairs: np.ndarray, bound: np.ndarray, *, max_iter: int = 400,
                loose_gap: float = 0.01, reach: float = 1.0, revision: int = 4,
                numerics: Numerics = PORTABLE) -> ExactSolution:
    """Solve (P) on the rows of ``Z`` exactly, certified by its KKT conditions.

    Parameters
    ----------
    Z : ndarray of shape (n_items, rank)
        The items in an orthonormal basis of their span.
    pairs : ndarray of shape (n_pairs, 2)
        Rows (better, worse) indexing ``Z``.
    bound : ndarray of shape (n_pairs,)
        ``C`` times the weight of each pair: the bound on its multiplier.
    max_iter : int, default=400
        Interior-point iterations at most, over all working sets.
    loose_gap : float, default=0.01
        Relative duality gap at which a working set is first checked against
        the pairs left out.
    reach : float, default=1.0
        Left-out pairs with a margin below ``1 + reach`` join the working set.
    revision : {1, 2, 3, 4}, default=4
        1: the solution of a partition, certified by every pair's optimality
        condition, is the only answer.  2 (fewer iterations on large,
        degenerate problems): also an iterate whose duality gap over every
        pair is at most ``GAP_TOL`` of the objective, which bounds its
        objective within that share of the optimum; a partition is tried
        again only once the gap fell tenfold since the last one failed, and
        not at all with more than ``DEGENERATE`` free pairs per dimension; a
        problem of at most ``SMALL`` pairs starts with all of them; a working
        set grows only for pairs below margin 1, and to every pair once it
        would hold half of them; one of at least ``SHRINK_ABOVE`` pairs
        freezes the pairs whose multiplier settled at a bound (undone if the
        gap then stays open).  3: as 2, and a problem of more than ``SMALL``
        pairs starts its working set with the pairs below margin 1 +
        ``START_REACH`` at the squared hinge's optimum
        (:func:`~prefpolicy.core.model.ranking.start.squared_hinge`), which seldom
        needs to grow, where 2 starts it from near neighbours in an order by
        wins and grows it two or three times, each time starting over.
        4: as 3, and rows of few nonzeros multiply as a sparse matrix
        (:class:`~prefpolicy.core.model.ranking.pairs.SparseRows`), the squared
        hinge's start takes a line search, and the interior point of a problem
        of dense rows and at least ``CORRECT_FROM`` dimensions takes up to
        ``CORRECTORS`` centrality correctors per iteration
        (:mod:`prefpolicy.core.model.ranking.ipm`).  Revisions 1, 2 and 3 are kept
        so that fits made with them replay bit for bit.
    numerics : Numerics, default PORTABLE
        The arithmetic of every product and factorisation
        (:mod:`~prefpolicy.core.numerics.arithmetic`).

    Returns
    -------
    solution : ExactSolution
        The solution; ``certified`` is False when no partition passed.
    """
    if revision not in REVISIONS:
        raise ValueError(f"revision must be one of {REVISIONS}, got {revision!r}")
    late = revision >= 2
    rows = SparseRows.of(Z, revision)
    everything = PairDifferences(Z, pairs, bound, revision, rows, numerics)
    # Most pairs of a total order end with margins far above 1 and multiplier
    # 0: the interior point runs on a working set, restarted with the pairs
    # whose margin came near 1, and the answer is checked on every pair.
    # Revision 2 takes every pair of a small problem at once: the steps cost
    # about the same, and no restart is needed.
    if late and len(pairs) <= SMALL:
        work = np.ones(len(pairs), dtype=bool)
    elif revision >= 3:
        work = squared_hinge(everything, START_REACH)
    else:
        work = near_neighbours(pairs, bound, 4 * Z.shape[0])
    steps = 0
    best = (np.zeros(Z.shape[1]), np.zeros(len(bound)), np.inf)

    def check(v: np.ndarray, alpha_sub: np.ndarray,
              index: np.ndarray) -> tuple[ExactSolution | None, np.ndarray | None]:
        """A certified solution from a crossover, or None and the margins."""
        nonlocal best
        alpha = np.zeros(len(bound))
        alpha[index] = alpha_sub
        upper = alpha >= bound
        # Revision 4: multipliers within their bounds make the working set's
        # solution that of the same partition of every pair, the pairs left
        # out at 0: it is checked as it is, not solved for again.
        inside = revision >= 4 and bool(np.all((alpha_sub >= 0.0) & (alpha_sub <= bound[index])))
        found = _corrected(everything, (alpha > 0.0) & ~upper, upper, alpha,
                           solved=(v, alpha) if inside else None)
        if found is not None:
            v, alpha, worst, m = found
            alpha = np.clip(alpha, 0.0, bound)
            gap = everything.relative_gap(v, alpha, m) if late else np.nan
            return ExactSolution(v, alpha, True, worst, steps, gap), None
        m = everything.margins(v)
        worst = float(everything.violations(v, alpha, m).max())
        if worst < best[2]:
            best = (v, alpha, worst)
        return None, m

    def small_gap(ipm: InteriorPoint) -> ExactSolution | None:
        """Revision 2: the iterate, certified by its duality gap over every pair, or None."""
        if ipm.gap_bound() > BOUND_MARGIN * GAP_TOL:
            return None  # the gap over every pair is larger still
        alpha = ipm.alpha(len(bound))
        m = everything.margins(ipm.v)
        gap = everything.relative_gap(ipm.v, alpha, m)
        if gap > GAP_TOL:
            return None
        worst = float(everything.violations(ipm.v, alpha, m).max())
        return ExactSolution(ipm.v, alpha, True, worst, steps, gap)

    def needed(m: np.ndarray) -> np.bool:
        """Whether left-out pairs call for a larger working set."""
        return (~work & (m < (1.0 if late else 1.0 + reach))).any()

    def grow(m: np.ndarray) -> None:
        nonlocal work
        work |= m < 1.0 + reach
        if late and 2 * work.sum() > len(work):
            work[:] = True

    may_shrink = late

    def start_again(ipm: InteriorPoint) -> np.ndarray:
        """After a shrunk working set ends with the gap open: its margins, and no more
        shrinking unless left-out pairs explain the gap."""
        nonlocal may_shrink
        m = everything.margins(ipm.v)
        if not needed(m):
            may_shrink = False
        return m

    while steps < max_iter:
        ipm = InteriorPoint(Z, pairs, bound, work, revision, rows, numerics)
        checked: bool | np.bool = work.all()
        previous = None
        retry_below = np.inf
        shrink_below = SHRINK_GAP if may_shrink and len(ipm.index) >= SHRINK_ABOVE else 0.0
        m = None
        while steps < max_iter:
            gap = ipm.relative_gap()
            if not checked and gap <= loose_gap:
                checked = True
                m = everything.margins(ipm.v)
                # Restart only for pairs already below margin 1, but take in
                # those close to it as well.
                if (~work & (m < 1.0)).any():
                    grow(m)
                    m = None
                    break
                m = None
            key, tried = None, False
            if gap <= 1e-3 and not ipm.shrunk:
                free, upper, key = ipm.partition()
                # A partition that holds still between iterations is worth
                # solving, and so is any once the gap is down to rounding.
                # Revision 2 leaves a partition with many times more free
                # pairs than dimensions to the duality gap: such degenerate
                # systems rarely pass, and each try costs several solves.
                hopeless = late and free.sum() > DEGENERATE * Z.shape[1]
                if (key == previous or gap <= 1e-7) and gap <= retry_below and not hopeless:
                    steps += 1
                    tried = True
                    found, m = check(*ipm.crossover(free, upper), ipm.index)
                    if found is not None:
                        return found
                    if late:
                        retry_below = gap / 10
                    if needed(cast(np.ndarray, m)):  # not found: the margins
                        break
                    m = None
                previous = key
            if late and gap <= 1e-3:
                # An exact partition first, where one passed; else the gap.
                if (found := small_gap(ipm)) is not None:
                    return found
                if gap <= shrink_below and checked:
                    ipm.shrink()
                    shrink_below = gap / 10
                if ipm.shrunk and gap <= 1e-13:
                    # The working set is solved but the gap over every pair
                    # stays open: a pair was frozen wrongly, or left out.
                    m = start_again(ipm)
                    break
            steps += 1
            if not ipm.step():
                # The last iterate the Newton systems allow.
                if key is not None and not tried:
                    found, m = check(*ipm.crossover(free, upper), ipm.index)
                    if found is not None:
                        return found
                if ipm.shrunk:
                    m = start_again(ipm)
                    break
                if m is None or not needed(m):
                    steps = max_iter
                break
        if m is not None:
            grow(m)
    v, alpha, worst = best
    return ExactSolution(v, np.clip(alpha, 0.0, bound), False, worst, steps)
