"""The interior point of the exact solver: Mehrotra's predictor-corrector on the
dual box QP of a working set of pairs (see :mod:`prefpolicy.core.model.ranking.exact`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numpy as np

from ...numerics.arithmetic import PORTABLE, Numerics
from .pairs import PairDifferences, SparseRows

__all__ = ["InteriorPoint"]

# Revision 4's centrality correctors per iteration, at most, in problems of dense
# rows and at least CORRECT_FROM dimensions, where a factorisation costs many
# solves (sparse rows' Laplacian products, or a small system, cost about as much
# as the correctors save: measured at 400 visitation vectors, 53-54 ms with 0, 1
# or 2 of them; PPL-Parametric's kernel map at 400, 579 ms without, 314 with 2).
CORRECTORS = 2
CORRECT_FROM = 100

# A Newton direction: the changes of the multipliers a, the margin excesses s, the slacks z.
Move = tuple[np.ndarray, np.ndarray, np.ndarray]


class InteriorPoint:
    """Mehrotra predictor-corrector on the dual QP of a working set of pairs.

    The dual is min 1/2 a.T D D.T a - 1.T a over 0 <= a <= b.  Its conditions
    D D.T a - 1 = s - z, a s = 0, (b - a) z = 0 read: s the margin excess
    over 1, z the slack.  Each Newton system (D D.T + Sigma) da = rho is
    solved by Woodbury through I + D.T Sigma^-1 D, a rank x rank matrix.
    """

    # The pairs' squared lengths, once needed; what the frozen pairs add to v (shrunk only).
    lengths: np.ndarray | None
    v_frozen: np.ndarray | None

    def __init__(self, Z: np.ndarray, pairs: np.ndarray, bound: np.ndarray, work: np.ndarray,
                 revision: int = 1, rows: SparseRows | None = None,
                 numerics: Numerics = PORTABLE) -> None:
        self.Z, self.all_pairs, self.all_bound = Z, pairs, bound
        self.index = np.flatnonzero(work)
        self.revision, self.rows = revision, rows
        self.sub = PairDifferences(Z, pairs.take(self.index, axis=0), bound.take(self.index),
                                   revision, rows, numerics)
        self.num = numerics
        b = self.sub.b
        # In the middle of the box with a uniform s = z: the products a s and
        # (b - a) z start equal, whatever the spread of the bounds.
        self.a = 0.5 * b
        # b - a is carried along, not recomputed: near the bound of a large
        # C it would cancel to nothing.
        self.room = b - self.a
        self.s = np.full(len(b), 10.0)
        self.z = self.s.copy()
        self.v = self.sub.transpose(self.a)
        self.lengths = None
        # Revision 2's shrinking: pairs frozen at their upper bound, what they
        # add to v, and the sum of their multipliers.
        self.frozen = np.empty(0, dtype=np.intp)
        self.v_frozen = None
        self.frozen_sum = 0.0

    @property
    def gap(self) -> float:
        mm = self.num.matmul
        return cast(float, mm(self.a, self.s) + mm(self.room, self.z))

    def relative_gap(self) -> float:
        """The working set's complementarity gap per unit of multiplier."""
        if self.v_frozen is None:
            return cast(float, self.gap / (1.0 + self.a.sum()))
        return cast(float, self.gap / (1.0 + self.a.sum() + self.frozen_sum))

    @property
    def shrunk(self) -> bool:
        return self.v_frozen is not None

    def gap_bound(self) -> float:
        """A lower bound of the relative duality gap of (v, alpha) over every pair,
        from the working set alone (0 where it bounds nothing).

        The pairs left out have multiplier 0 and add their hinge h >= 0 to both
        the gap N and the primal P of the working set's: (N + h) / (P + h) is at
        least N / P when N <= P.  Frozen pairs are not counted: 0 when shrunk.
        """
        if self.shrunk:
            return 0.0
        gap = self.sub.relative_gap(self.v, self.a, self.sub.margins(self.v))
        return gap if 0.0 < gap <= 1.0 else 0.0

    def alpha(self, n_pairs: int) -> np.ndarray:
        """The multipliers of every pair: the working set's, b where frozen, 0 elsewhere."""
        alpha = np.zeros(n_pairs)
        alpha[self.frozen] = self.all_bound[self.frozen]
        alpha[self.index] = self.a
        return alpha

    def shrink(self, ratio: float = 1e-3) -> bool:
        """Freeze the pairs whose multiplier clearly tends to a bound; False if too few.

        A pair at the upper bound enters v as a constant b (z - the slack - stays
        positive), one at the lower bound not at all; the interior point goes on
        with the others, each step costing in proportion to them.  The caller
        checks the answer on every pair, so a pair frozen wrongly shows as a
        duality gap that does not close.
        """
        if self.lengths is None:
            self.lengths = self.sub.lengths()
        up = self.room * self.lengths < ratio * self.z
        low = self.a * self.lengths < ratio * self.s
        keep = ~(up | low)
        if keep.sum() > 0.7 * len(keep) or not keep.any():
            return False
        b = self.sub.b
        frozen_v = self.sub.transpose(np.where(up, b, 0.0))
        self.v_frozen = frozen_v if self.v_frozen is None else self.v_frozen + frozen_v
        self.frozen = np.concatenate((self.frozen, self.index[up]))
        self.frozen_sum += float(b[up].sum())
        self.index = self.index[keep]
        self.sub = PairDifferences(self.Z, self.all_pairs[self.index], self.all_bound[self.index],
                                   self.revision, self.rows)
        self.a, self.s, self.z = self.a[keep], self.s[keep], self.z[keep]
        self.room, self.lengths = self.room[keep], self.lengths[keep]
        self.v = self.sub.transpose(self.a) + self.v_frozen
        return True

    def step(self) -> bool:
        """One iteration; False when the Newton system became singular."""
        pairs, a, s, z, num = self.sub, self.a, self.s, self.z, self.num
        mm = num.matmul
        b = pairs.b
        n = len(b)
        ba = self.room
        resid = pairs.margins(self.v) - 1.0 - s + z
        inv = 1.0 / (s / a + z / ba)
        H = pairs.gram(inv)
        H.flat[:: H.shape[0] + 1] += 1.0
        try:
            # Finite by construction: scipy's checks of every call cost more than a
            # small system's solve.
            factor = num.cho_factor(H)
        except np.linalg.LinAlgError:
            return False

        def direction(r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            w = inv * (-resid + r1 / a - r2 / ba)
            da = w - inv * pairs.margins(num.cho_solve(factor, pairs.transpose(w)))
            return da, (r1 - s * da) / a, (r2 + z * da) / ba

        def longest(da: np.ndarray, ds: np.ndarray, dz: np.ndarray) -> float:
            # The largest step in (0, 1] keeping a, b - a, s, z positive.
            low = min((da / a).min(), (-da / ba).min(), (ds / s).min(), (dz / z).min())
            return min(1.0, -1.0 / low) if low < 0 else 1.0

        da, ds, dz = direction(-a * s, -ba * z)
        step = longest(da, ds, dz)
        mu = (mm(a, s) + mm(ba, z)) / (2 * n)
        mu_aff = (mm(a + step * da, s + step * ds) + mm(ba - step * da, z + step * dz)) / (2 * n)
        target = num.scalar_power(mu_aff / mu, 3) * mu
        r1, r2 = target - a * s - da * ds, target - ba * z + da * dz
        da, ds, dz = direction(r1, r2)
        step = longest(da, ds, dz)
        if self.revision >= 4 and self.rows is None and H.shape[0] >= CORRECT_FROM:
            da, ds, dz, step = self._centred(direction, longest, (r1, r2), (da, ds, dz), step,
                                             target)
        step = 0.9995 * step
        self.a, self.s, self.z = a + step * da, s + step * ds, z + step * dz
        self.room = ba - step * da
        self.v = pairs.transpose(self.a)
        if self.v_frozen is not None:
            self.v = self.v + self.v_frozen
        return True

    def _centred(self, direction: Callable[[np.ndarray, np.ndarray], Move],
                 longest: Callable[[np.ndarray, np.ndarray, np.ndarray], float],
                 rhs: tuple[np.ndarray, np.ndarray], move: Move, step: float,
                 target: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Revision 4: Gondzio's centrality correctors on the same factor.

        Each one aims at a longer step whose complementarity products all lie
        within [0.1, 10] times the target; it is kept while it lengthens the
        step by at least 1 %, and costs two solves, not a factorisation.
        """
        a, s, z, ba = self.a, self.s, self.z, self.room
        r1, r2 = rhs
        for _ in range(CORRECTORS):
            want = min(1.0, 1.5 * step + 0.1)
            da, ds, dz = move
            pa = (a + want * da) * (s + want * ds)
            pz = (ba - want * da) * (z + want * dz)
            low, high = 0.1 * target, 10.0 * target
            c1 = np.maximum(np.clip(pa, low, high) - pa, -high)
            c2 = np.maximum(np.clip(pz, low, high) - pz, -high)
            better = direction(r1 + c1, r2 + c2)
            longer = longest(*better)
            if longer < 1.01 * step:
                break
            move, step, r1, r2 = better, longer, r1 + c1, r2 + c2
        return (*move, step)

    def partition(self) -> tuple[np.ndarray, np.ndarray, tuple[bytes, bytes]]:
        """The free and upper pairs the iterate points to, and a key of them."""
        sub, a = self.sub, self.a
        # Along the central path a s = (b - a) z = mu -> 0: a multiplier
        # tends to its bound when its distance from it, counted in margin
        # units as a ||d||^2, falls below the margin excess s (or slack z).
        if self.lengths is None:
            self.lengths = sub.lengths()
        lower = a * self.lengths < self.s
        upper = self.room * self.lengths < self.z
        return ~lower & ~upper, upper, (lower.tobytes(), upper.tobytes())

    def crossover(self, free: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The exact solution of a partition of the working set."""
        return self.sub.solve_partition(free, upper, self.a)
