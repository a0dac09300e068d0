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

Nothing of size n_pairs x rank is formed: margins are differences of the
utilities Z v, sums over pairs land on the items with bincount, and the
interior-point systems are rank x rank through the item Laplacian.
"""

from typing import NamedTuple

import numpy as np
from scipy import linalg

__all__ = ["ExactSolution", "solve_exact"]

_EPS = np.finfo(np.float64).eps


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
    """

    v: np.ndarray
    alpha: np.ndarray
    certified: bool
    kkt_violation: float
    n_steps: int


class _Pairs:
    """The pair differences of Z, applied without ever being formed."""

    def __init__(self, Z, pairs, bound):
        self.Z = Z
        self.i, self.j = pairs[:, 0], pairs[:, 1]
        self.b = bound
        self.t, self.r = Z.shape
        self.z_norm = float(np.sqrt(np.einsum("ij,ij->i", Z, Z).max()))
        self._cells = None

    def margins(self, v):
        """D v."""
        u = self.Z @ v
        return u[self.i] - u[self.j]

    def items(self, values, mask=None):
        """E.T values: what the pairs carry onto their two items."""
        i, j = (self.i, self.j) if mask is None else (self.i[mask], self.j[mask])
        return np.bincount(i, values, self.t) - np.bincount(j, values, self.t)

    def lengths(self, chunk=4096):
        """||z_i - z_j||^2 of every pair, a chunk of differences at a time."""
        out = np.empty(len(self.i))
        for start in range(0, len(out), chunk):
            D = self.Z[self.i[start:start + chunk]] - self.Z[self.j[start:start + chunk]]
            out[start:start + chunk] = np.einsum("ij,ij->i", D, D)
        return out

    def transpose(self, values, mask=None):
        """D.T values."""
        return self.Z.T @ self.items(values, mask)

    def gram(self, values, mask=None):
        """D.T diag(values) D, through the item Laplacian."""
        t = self.t
        if mask is None:
            if self._cells is None:
                i, j = self.i, self.j
                self._cells = np.concatenate((i * t + i, j * t + j, i * t + j, j * t + i))
            cells = self._cells
        else:
            i, j = self.i[mask], self.j[mask]
            cells = np.concatenate((i * t + i, j * t + j, i * t + j, j * t + i))
        lap = np.bincount(cells, np.concatenate((values, values, -values, -values)), t * t)
        return self.Z.T @ (lap.reshape(t, t) @ self.Z)

    def solve_partition(self, free, upper, alpha0):
        """v and alpha with alpha_U = b, alpha_L = 0 and margin exactly 1 on F.

        ``alpha0`` are approximate multipliers: when the free differences are
        dependent, the multipliers of F are not unique (v is) and the ones
        closest to ``alpha0`` are returned.
        """
        alpha = np.where(upper, self.b, 0.0)
        v_upper = self.transpose(alpha)
        n_free = int(free.sum())
        if n_free == 0:
            return v_upper, alpha
        rhs = 1.0 - self.margins(v_upper)[free]
        if n_free <= self.r:
            D = self.Z[self.i[free]] - self.Z[self.j[free]]
            G = D @ D.T
            try:
                a_free = linalg.cho_solve(linalg.cho_factor(G), rhs)
            except linalg.LinAlgError:
                a_free = None
            # A factor that exists only through rounding fails the first
            # check; nearly dependent differences, the second: their unique
            # multipliers are far from any admissible ones.
            bf = self.b[free]
            if a_free is not None and np.linalg.norm(G @ a_free - rhs) <= (
                    1e-10 * np.linalg.norm(rhs) + 1e-12) and np.all(
                    (a_free >= -1e-9 * bf) & (a_free <= (1 + 1e-9) * bf)):
                alpha[free] = a_free
                return v_upper + D.T @ a_free, alpha
        # Dependent or nearly dependent differences: v is unique, alpha_F is
        # not.  alpha_F = a0 + W D y is the admissible change from the
        # interior-point multipliers a0 smallest in the W^-1 norm (W is small
        # near a bound, so those barely move).  With v0 = v_U + D.T a0 and
        # M = D.T W D, v = v0 + M y and D v = 1 give, multiplied by D.T W,
        # M^2 y = q = D.T W (1 - D v0): M y = M^+ q and y = M^+ M^+ q.
        a0 = alpha0[free]
        bf = self.b[free]
        room = np.minimum(a0, bf - a0)
        wts = np.maximum(room, 1e-3 * bf) ** 2 / bf
        M = self.gram(wts, free)
        lam, V = np.linalg.eigh(M)
        keep = lam > lam[-1] * self.r * 64 * _EPS
        V, lam = V[:, keep], lam[keep]

        def pinv(x):
            return V @ ((V.T @ x) / lam)

        v = v_upper + self.transpose(a0, free)
        alpha[free] = a0
        resid = np.zeros(len(self.b))
        # Refinement: the residual left by rounding and by the dropped
        # eigenvalues is solved for again.
        for _ in range(3):
            resid[free] = wts * (1.0 - self.margins(v)[free])
            My = pinv(self.transpose(resid))
            alpha[free] += wts * self.margins(pinv(My))[free]
            v = v + My
        return v, alpha

    def violations(self, v, alpha, margin):
        """Per-pair violation of the optimality conditions in tolerance units."""
        # A margin is a difference of utilities summed from multipliers up to
        # C * weight: its rounding grows with the largest utility term.
        carried = np.abs(self.Z).T @ self.items(np.abs(alpha))
        scale = self.z_norm * (np.linalg.norm(v) + np.linalg.norm(carried))
        tol = 1e-9 + 1e4 * _EPS * scale
        gap = 1.0 - margin
        low = alpha <= 0.0
        top = alpha >= self.b
        bad = np.where(low, gap, np.where(top, -gap, np.abs(gap)))
        beyond = np.maximum(-alpha, alpha - self.b) / self.b
        return np.maximum(bad / tol, beyond / 1e-9)


class _InteriorPoint:
    """Mehrotra predictor-corrector on the dual QP of a working set of pairs.

    The dual is min 1/2 a.T D D.T a - 1.T a over 0 <= a <= b.  Its conditions
    D D.T a - 1 = s - z, a s = 0, (b - a) z = 0 read: s the margin excess
    over 1, z the slack.  Each Newton system (D D.T + Sigma) da = rho is
    solved by Woodbury through I + D.T Sigma^-1 D, a rank x rank matrix.
    """

    def __init__(self, Z, pairs, bound, work):
        self.Z, self.all_pairs, self.all_bound = Z, pairs, bound
        self.index = np.flatnonzero(work)
        self.sub = _Pairs(Z, pairs[self.index], bound[self.index])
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

    @property
    def gap(self):
        return self.a @ self.s + self.room @ self.z

    def step(self):
        """One iteration; False when the Newton system became singular."""
        pairs, a, s, z = self.sub, self.a, self.s, self.z
        b = pairs.b
        n = len(b)
        ba = self.room
        resid = pairs.margins(self.v) - 1.0 - s + z
        inv = 1.0 / (s / a + z / ba)
        H = pairs.gram(inv)
        H[np.diag_indices_from(H)] += 1.0
        try:
            factor = linalg.cho_factor(H)
        except linalg.LinAlgError:
            return False

        def direction(r1, r2):
            w = inv * (-resid + r1 / a - r2 / ba)
            da = w - inv * pairs.margins(linalg.cho_solve(factor, pairs.transpose(w)))
            return da, (r1 - s * da) / a, (r2 + z * da) / ba

        def longest(da, ds, dz):
            # The largest step in (0, 1] keeping a, b - a, s, z positive.
            ratio = np.concatenate((da / a, -da / ba, ds / s, dz / z))
            return min(1.0, -1.0 / ratio.min()) if ratio.min() < 0 else 1.0

        da, ds, dz = direction(-a * s, -ba * z)
        step = longest(da, ds, dz)
        mu = (a @ s + ba @ z) / (2 * n)
        mu_aff = ((a + step * da) @ (s + step * ds) + (ba - step * da) @ (z + step * dz)) / (2 * n)
        target = (mu_aff / mu) ** 3 * mu
        da, ds, dz = direction(target - a * s - da * ds, target - ba * z + da * dz)
        step = 0.9995 * longest(da, ds, dz)
        self.a, self.s, self.z = a + step * da, s + step * ds, z + step * dz
        self.room = ba - step * da
        self.v = pairs.transpose(self.a)
        return True

    def partition(self):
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

    def crossover(self, free, upper):
        """The exact solution of a partition of the working set."""
        return self.sub.solve_partition(free, upper, self.a)


def _initial_set(pairs, bound, size):
    """Pairs between near neighbours of an order by wins, about ``size`` of them."""
    if len(pairs) <= size:
        return np.ones(len(pairs), dtype=bool)
    t = int(pairs.max()) + 1
    wins = np.bincount(pairs[:, 0], weights=bound, minlength=t)
    position = np.empty(t, dtype=np.intp)
    position[np.argsort(-wins, kind="stable")] = np.arange(t)
    distance = np.abs(position[pairs[:, 0]] - position[pairs[:, 1]])
    return distance <= np.partition(distance, size)[size]


def _corrected(everything, free, upper, alpha0, tries=8):
    """Re-solve a partition after moving the pairs that break their condition.

    Meant for an almost right partition, where a few moves finish the job.
    """
    for _ in range(tries):
        v, alpha = everything.solve_partition(free, upper, alpha0)
        m = everything.margins(v)
        viol = everything.violations(v, alpha, m)
        if viol.max() <= 1.0:
            return v, alpha, float(viol.max())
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


def solve_exact(Z, pairs, bound, *, max_iter=400, loose_gap=0.01, reach=1.0):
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

    Returns
    -------
    solution : ExactSolution
        The solution; ``certified`` is False when no partition passed.
    """
    everything = _Pairs(Z, pairs, bound)
    # Most pairs of a total order end with margins far above 1 and multiplier
    # 0: the interior point runs on a working set, restarted with the pairs
    # whose margin came near 1, and the answer is checked on every pair.
    work = _initial_set(pairs, bound, 4 * Z.shape[0])
    steps = 0
    best = (np.zeros(Z.shape[1]), np.zeros(len(bound)), np.inf)

    def check(v, alpha_sub, index):
        """A certified solution from a crossover, or None and the margins."""
        nonlocal best
        alpha = np.zeros(len(bound))
        alpha[index] = alpha_sub
        upper = alpha >= bound
        found = _corrected(everything, (alpha > 0.0) & ~upper, upper, alpha)
        if found is not None:
            v, alpha, worst = found
            return ExactSolution(v, np.clip(alpha, 0.0, bound), True, worst, steps), None
        m = everything.margins(v)
        worst = float(everything.violations(v, alpha, m).max())
        if worst < best[2]:
            best = (v, alpha, worst)
        return None, m

    while steps < max_iter:
        ipm = _InteriorPoint(Z, pairs, bound, work)
        checked = work.all()
        previous = None
        m = None
        while steps < max_iter:
            gap = ipm.gap / (1.0 + ipm.a.sum())
            if not checked and gap <= loose_gap:
                checked = True
                m = everything.margins(ipm.v)
                # Restart only for pairs already below margin 1, but take in
                # those close to it as well.
                if (~work & (m < 1.0)).any():
                    work |= m < 1.0 + reach
                    m = None
                    break
                m = None
            key, tried = None, False
            if gap <= 1e-3:
                free, upper, key = ipm.partition()
                # A partition that holds still between iterations is worth
                # solving, and so is any once the gap is down to rounding.
                if key == previous or gap <= 1e-7:
                    steps += 1
                    tried = True
                    found, m = check(*ipm.crossover(free, upper), ipm.index)
                    if found is not None:
                        return found
                    if (~work & (m < 1.0 + reach)).any():
                        break
                    m = None
                previous = key
            steps += 1
            if not ipm.step():
                # The last iterate the Newton systems allow.
                if key is not None and not tried:
                    found, m = check(*ipm.crossover(free, upper), ipm.index)
                    if found is not None:
                        return found
                if m is None or not (~work & (m < 1.0 + reach)).any():
                    steps = max_iter
                break
        if m is not None:
            work |= m < 1.0 + reach
    v, alpha, worst = best
    return ExactSolution(v, np.clip(alpha, 0.0, bound), False, worst, steps)
