"""The pair differences D of problem (P), applied without ever being formed.

Row k of D is z_i - z_j for the pair k = (i, j) of rows of Z.  Margins D v are
differences of the utilities Z v, products D.T x land on the items with
bincount, and D.T diag(w) D goes through the item Laplacian: nothing of size
n_pairs x rank is built.  From revision 4 on, rows of few nonzeros (visitation
vectors have a dozen at most) are multiplied as a sparse matrix.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numba
import numpy as np
from numpy.typing import ArrayLike
from scipy import sparse

from ...numerics.arithmetic import PORTABLE, Numerics

__all__ = ["PairDifferences", "SparseRows"]

_EPS = np.finfo(np.float64).eps


def _four_cells(i: np.ndarray, j: np.ndarray, t: int) -> np.ndarray:
    """The cells (i, i), (j, j), (i, j), (j, i) of each pair in a flat t x t matrix."""
    return np.concatenate((i * t + i, j * t + j, i * t + j, j * t + i))


def _four_cell_laplacian(cells: np.ndarray, values: np.ndarray, t: int) -> np.ndarray:
    """The item Laplacian summed from :func:`_four_cells`: +w on the diagonal, -w off it."""
    weights = np.concatenate((values, values, -values, -values))
    return np.bincount(cells, weights, t * t).reshape(t, t)


def _picker(index: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """x -> x[index] for a boolean mask or integer positions, through compress or
    take: the same elements, several times faster than indexing with an array."""
    if index.dtype == bool:
        return lambda x: x.compress(index, axis=0)
    return lambda x: x.take(index, axis=0)


@numba.njit(nogil=True, cache=True)
def _csr_matvec(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, x: np.ndarray,
                out: np.ndarray) -> None:
    for i in range(out.shape[0]):
        total = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            total += data[k] * x[indices[k]]
        out[i] = total


@numba.njit(nogil=True, cache=True)
def _csr_matvecs(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, x: np.ndarray,
                 out: np.ndarray) -> None:
    for i in range(out.shape[0]):
        row = out[i]
        for k in range(indptr[i], indptr[i + 1]):
            a, xs = data[k], x[indices[k]]
            for c in range(row.shape[0]):
                row[c] += a * xs[c]


def csr_times(A: sparse.csr_matrix, x: ArrayLike) -> np.ndarray:
    """A @ x for a float CSR matrix A and a float vector or matrix x, compiled.

    Each element sums its row's products in the order of the row's entries, from 0, as
    scipy's own CSR kernels do (``csr_matvec``, ``csr_matvecs``): the bits of scipy's
    ``A @ x`` on x86-64 (tested), and the same on every machine (no fused multiply-add,
    no reassociation), without scipy's dispatch, which costs more than a product of a
    few thousand nonzeros (4,800 nonzeros by a vector: 3.4 µs, 5.3 through ``A @ x``).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.zeros((A.shape[0],) + x.shape[1:])
    if x.ndim == 1:
        _csr_matvec(A.indptr, A.indices, A.data, x, out)
    else:
        _csr_matvecs(A.indptr, A.indices, A.data, x, out)
    return out


# Revision 4 multiplies rows as a sparse matrix when at most this share of their
# entries is nonzero.
SPARSE = 0.15


class SparseRows:
    """Z as compressed rows and compressed columns, for the products of revision 4.

    The products are :func:`csr_times`': scipy's bits, without its dispatch.
    """

    def __init__(self, Z: np.ndarray) -> None:
        self.rows = sparse.csr_matrix(Z)
        self.columns = self.rows.T.tocsr()

    def times(self, x: np.ndarray) -> np.ndarray:
        """Z @ x."""
        return csr_times(self.rows, x)

    def transposed_times(self, x: np.ndarray) -> np.ndarray:
        """Z.T @ x."""
        return csr_times(self.columns, x)

    @classmethod
    def of(cls, Z: np.ndarray, revision: int) -> SparseRows | None:
        """Z's sparse form where the revision uses one and Z is sparse enough, else None."""
        if revision < 4 or Z.size == 0 or np.count_nonzero(Z) > SPARSE * Z.size:
            return None
        return cls(Z)


class PairDifferences:
    """The pair differences of Z, applied without ever being formed."""

    # The Laplacian's cells of every pair, once made (:meth:`_cells_of`, :meth:`_laplacian`).
    _cells: np.ndarray | None
    _cells4: np.ndarray | None

    def __init__(self, Z: np.ndarray, pairs: np.ndarray, bound: np.ndarray, revision: int = 1,
                 rows: SparseRows | None = None, numerics: Numerics = PORTABLE) -> None:
        self.Z = Z
        self.num = numerics
        self.rows = rows
        self.i, self.j = pairs[:, 0], pairs[:, 1]
        self.b = bound
        self.t, self.r = Z.shape
        self.z_norm = float(np.sqrt(numerics.rowdots(Z, Z).max()))
        self.revision = revision
        self._cells = self._cells4 = None

    def margins(self, v: np.ndarray) -> np.ndarray:
        """D v."""
        u: np.ndarray = self.num.matmul(self.Z, v) if self.rows is None else self.rows.times(v)
        return cast(np.ndarray, u.take(self.i) - u.take(self.j))

    def subset(self, index: np.ndarray) -> PairDifferences:
        """The differences of the pairs ``index`` only, on the same rows."""
        part = object.__new__(PairDifferences)
        pick = _picker(index)
        part.__dict__.update(self.__dict__, i=pick(self.i), j=pick(self.j), b=pick(self.b),
                             _cells=None, _cells4=None)
        return part

    def _ends(self, mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The two items of every pair, or of the pairs ``mask`` only."""
        if mask is None:
            return self.i, self.j
        return self.i.compress(mask), self.j.compress(mask)

    def items(self, values: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """E.T values: what the pairs carry onto their two items."""
        i, j = self._ends(mask)
        return np.bincount(i, values, self.t) - np.bincount(j, values, self.t)

    def lengths(self, chunk: int = 4096) -> np.ndarray:
        """||z_i - z_j||^2 of every pair, a chunk of differences at a time."""
        if self.revision >= 2 and self.t <= 2000:
            # Through the items' Gram matrix: t^2 r instead of n_pairs r.  Only
            # a heuristic's scale (which bound a multiplier heads for), where
            # the cancellation of nearly equal items does no harm.
            G = self.num.matmul(self.Z, self.Z.T)
            sq = np.diag(G)
            return cast(np.ndarray, np.maximum(sq.take(self.i) + sq.take(self.j)
                                               - 2.0 * G.ravel().take(self.i * self.t + self.j),
                                               0.0))
        out = np.empty(len(self.i))
        for start in range(0, len(out), chunk):
            D = self.Z[self.i[start:start + chunk]] - self.Z[self.j[start:start + chunk]]
            out[start:start + chunk] = self.num.rowdots(D, D)
        return out

    def transpose(self, values: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """D.T values."""
        if self.rows is not None:
            return self.rows.transposed_times(self.items(values, mask))
        return cast(np.ndarray, self.num.matmul(self.Z.T, self.items(values, mask)))

    def gram(self, values: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """D.T diag(values) D, through the item Laplacian."""
        t = self.t
        i, j = self._ends(mask)
        if self.revision >= 4:
            lap = self._laplacian(values, mask, i, j)
        elif self.revision >= 2:
            # One bincount of the pairs instead of four: the Laplacian is the
            # degrees less the weights W + W.T.
            W = np.bincount(self._cells_of(mask, lambda: i * t + j), values, t * t)
            W = W.reshape(t, t)
            lap = -(W + W.T)
            lap[np.diag_indices(t)] += np.bincount(i, values, t) + np.bincount(j, values, t)
        else:
            lap = _four_cell_laplacian(self._cells_of(mask, lambda: _four_cells(i, j, t)),
                                       values, t)
        if self.rows is not None:
            # Z.T (L Z) as (Z.T (Z.T L).T): L is symmetric, and the sparse
            # factor comes first in both products.
            return self.rows.transposed_times(self.rows.transposed_times(lap).T)
        return cast(np.ndarray, self.num.matmul(self.Z.T, self.num.matmul(lap, self.Z)))

    def _laplacian(self, values: np.ndarray, mask: np.ndarray | None, i: np.ndarray,
                   j: np.ndarray) -> np.ndarray:
        """Revision 4's item Laplacian: four cells a pair for a few pairs (one
        pass over t x t), else W + W.T less its row sums on the diagonal."""
        t = self.t
        if mask is None and 4 * len(i) <= t * t:
            if self._cells4 is None:
                self._cells4 = _four_cells(i, j, t)
            return _four_cell_laplacian(self._cells4, values, t)
        W = np.bincount(self._cells_of(mask, lambda: i * t + j), values, t * t).reshape(t, t)
        lap = W + W.T
        degrees = lap.sum(axis=1)
        np.negative(lap, out=lap)
        lap.flat[:: t + 1] += degrees
        return lap

    def _cells_of(self, mask: np.ndarray | None, make: Callable[[], np.ndarray]) -> np.ndarray:
        """The Laplacian's cells of the pairs (all of them kept for the next call)."""
        if mask is not None:
            return make()
        if self._cells is None:
            self._cells = make()
        return self._cells

    def solve_partition(self, free: np.ndarray, upper: np.ndarray,
                        alpha0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
        rhs = 1.0 - self.margins(v_upper).compress(free)
        if n_free <= self.r:
            D = self._free_differences(free)
            num = self.num
            G = num.matmul(D, D.T)
            try:
                a_free = num.cho_solve(num.cho_factor(G), rhs)
            except np.linalg.LinAlgError:
                a_free = None
            # A factor that exists only through rounding fails the first
            # check; nearly dependent differences, the second: their unique
            # multipliers are far from any admissible ones.
            bf = self.b.compress(free)
            if a_free is not None and num.norm(num.matmul(G, a_free) - rhs) <= (
                    1e-10 * num.norm(rhs) + 1e-12) and np.all(
                    (a_free >= -1e-9 * bf) & (a_free <= (1 + 1e-9) * bf)):
                alpha[free] = a_free
                return v_upper + num.matmul(D.T, a_free), alpha
        # Dependent or nearly dependent differences: v is unique, alpha_F is
        # not.  alpha_F = a0 + W D y is the admissible change from the
        # interior-point multipliers a0 smallest in the W^-1 norm (W is small
        # near a bound, so those barely move).  With v0 = v_U + D.T a0 and
        # M = D.T W D, v = v0 + M y and D v = 1 give, multiplied by D.T W,
        # M^2 y = q = D.T W (1 - D v0): M y = M^+ q and y = M^+ M^+ q.
        a0 = alpha0.compress(free)
        bf = self.b.compress(free)
        room = np.minimum(a0, bf - a0)
        wts = np.maximum(room, 1e-3 * bf) ** 2 / bf
        if self.revision >= 4:
            return self._solve_dependent(free, alpha, v_upper, a0, wts)
        pinv = self._pseudo_inverse(self.gram(wts, free))
        v = v_upper + self.transpose(a0, free)
        alpha[free] = a0
        resid = np.zeros(len(self.b))
        # Refinement: the residual left by rounding and by the dropped
        # eigenvalues is solved for again.
        for _ in range(3):
            resid[free] = wts * (1.0 - self.margins(v).compress(free))
            My = pinv(self.transpose(resid))
            alpha[free] += wts * self.margins(pinv(My)).compress(free)
            v = v + My
        return v, alpha

    def _free_differences(self, free: np.ndarray) -> np.ndarray:
        """The rows z_i - z_j of the pairs ``free``."""
        Z = self.Z
        return cast(np.ndarray, Z.take(self.i.compress(free), axis=0)
                    - Z.take(self.j.compress(free), axis=0))

    def _pseudo_inverse(self, M: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """x -> M^+ x for the symmetric M, its eigenvalues at rounding level dropped."""
        mm = self.num.matmul
        lam, V = self.num.eigh(M)
        keep = lam > lam[-1] * self.r * 64 * _EPS
        V, lam = V[:, keep], lam[keep]
        return lambda x: mm(V, mm(V.T, x) / lam)

    def _solve_dependent(self, free: np.ndarray, alpha: np.ndarray, v: np.ndarray, a0: np.ndarray,
                         wts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Revision 4's solve of dependent free differences: as revision 3's,
        with the free pairs' differences formed, which the pseudo-inverse and
        its refinement then apply in place of passes over every pair."""
        mm = self.num.matmul
        D = self._free_differences(free)
        pinv = self._pseudo_inverse(mm(D.T * wts, D))
        v = v + mm(D.T, a0)
        a = a0.copy()
        for _ in range(3):
            My = pinv(mm(D.T, wts * (1.0 - mm(D, v))))
            a += wts * mm(D, pinv(My))
            v = v + My
        alpha[free] = a
        return v, alpha

    def relative_gap(self, v: np.ndarray, alpha: np.ndarray, margin: np.ndarray) -> float:
        """(P(v) - D(alpha)) / P(v) for v = D.T alpha: P(v) - P* <= this * P(v).

        With v = D.T alpha, P(v) - D(alpha) = ||v||^2 - sum alpha + sum b
        max(0, 1 - m), summed as such to keep the rounding of the large terms
        out of the difference of the two objectives.
        """
        mm = self.num.matmul
        hinge = mm(self.b, np.maximum(0.0, 1.0 - margin))
        primal = 0.5 * mm(v, v) + hinge
        return cast(float, (mm(v, v) - alpha.sum() + hinge) / max(primal, 1e-300))

    def violations(self, v: np.ndarray, alpha: np.ndarray, margin: np.ndarray) -> np.ndarray:
        """Per-pair violation of the optimality conditions in tolerance units."""
        # A margin is a difference of utilities summed from multipliers up to
        # C * weight: its rounding grows with the largest utility term.
        carried = self.num.matmul(np.abs(self.Z).T, self.items(np.abs(alpha)))
        scale = self.z_norm * (self.num.norm(v) + self.num.norm(carried))
        tol = 1e-9 + 1e4 * _EPS * scale
        gap = 1.0 - margin
        low = alpha <= 0.0
        top = alpha >= self.b
        bad = np.where(low, gap, np.where(top, -gap, np.abs(gap)))
        beyond = np.maximum(-alpha, alpha - self.b) / self.b
        return cast(np.ndarray, np.maximum(bad / tol, beyond / 1e-9))
