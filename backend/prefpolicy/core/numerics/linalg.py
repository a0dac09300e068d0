"""Linear algebra in float64 that gives the same bits on every machine.

numpy's ``@``, ``np.linalg`` and ``scipy.linalg`` call BLAS and LAPACK, whose kernels sum
in orders that depend on the processor's vector width, on the kernel OpenBLAS picks for it
and on the number of threads, so their last bits differ between machines.  The functions
here are compiled loops in plain IEEE-754 double arithmetic — no fused multiply-add (numba
contracts only with ``fastmath``), no reassociation, no threads, no call to BLAS or LAPACK —
in fixed orders, so the compiler may take them in vectors of any width without changing
one bit.

``matmul(a, b)``
    ``a @ b`` for 1-D and 2-D operands.  Each element is a[i, 0]·b[0, j] + a[i, 1]·b[1, j]
    + … summed in increasing k, one rounding per product and per sum.  The loops run
    i-k-j (a row of b times a[i, k] added to a row of the result, taken in vectors across
    j, four rows of the result at a time, four k a pass: (((o + a_k·b_k) + a_k+1·b_k+1) +
    …), the same roundings as one k a pass); a matrix times a vector takes four rows' sums
    side by side; two vectors a compiled sum that returns a float.
``gram(a)``
    ``a @ a.T``: the upper triangle in matmul's order, mirrored, so the result is
    exactly symmetric and equal to ``matmul(a, a.T)``.
``rowdots(a, b)``
    ``np.einsum("ij,ij->i", a, b)``, each sum in increasing k (``matmul(a[i], b[i])``).
``cholesky(a, lower=False)``, ``cho_solve(c, b)``, ``solve_triangular(a, b, lower=False)``
    The upper factor c (cᵀc = a, read from a's upper triangle, as LAPACK's dpotrf and
    scipy), or the lower one (read from the lower triangle); row by row, each entry
    a[i, j] − c[0, i]·c[0, j] − c[1, i]·c[1, j] − … in increasing k, divided by c[i, i].
    Substitution runs by columns of the triangle (in vectors across b's rows).
``solve(a, b)``, ``inv(a)``
    LU with partial pivoting (the pivot the first largest |value| of the column, as
    LAPACK's idamax), the multipliers a quotient, each entry's updates in increasing k;
    b is eliminated along with a, then back substitution.
``eigh(a)``
    Householder tridiagonalisation and the implicit QL method with Wilkinson's shift
    (EISPACK's tred2 and tql2, as JAMA writes them), on Vᵀ so that every rotation runs
    along two contiguous rows; the lower triangle read, as numpy's.  A cyclic Jacobi
    would be as accurate and simpler, but costs O(n³) a sweep over 6 to 10 sweeps: the
    one-sided Jacobi of ``svd`` below, the same work, takes 10× eigh's time at n = 490.
    Eigenvalues ascending (a stable sort); each eigenvector's first largest-|.| entry
    positive.  A QL sweep's rotations are stored and applied after it, four at a pass
    over the rows (each element's operations in the same order as one at a time).  At
    n = 41 about half the time is tql2's scalar recurrence (a square root and a division
    a rotation, each waiting on the last: ~2000 rotations), which no vector width speeds.
``svd(a)``
    One-sided Jacobi (Hestenes) on the rows of aᵀ (m ≥ n) or of a (m < n), scaled first
    by a power of 2: pairs of rows rotated (Rutishauser's rotation, cyclically by rows)
    until every two are orthogonal to √L·ε of their norms (L their length, LAPACK
    dgesvj's tolerance), then each row's norm is its singular value and the row divided by
    it a singular vector; the rotations, accumulated, give the other side.  Jacobi works
    on a itself, not on aᵀa, so a zero singular value comes out ≈ ε·s[0] as LAPACK's
    (eigh of the Gram matrix would give √ε·s[0]); a row that comes out exactly 0 is
    replaced by the first unit vector left orthogonal to the others.  s descending (a
    stable sort); each row of vt has its first largest-|.| entry positive, u's column
    flipped with it.  Aligned groups of four columns of the rows that are +0.0 in every
    row (the visitation cells no treatment reaches) are left out of the rotations, with
    the same bits (:func:`_active_columns`).

Internal dot products (eigh, svd) take four partial sums over k mod 4, added in a fixed
order; matmul, gram and rowdots sum strictly in increasing k.  A column of b gives the
same bits alone or among others (solve, cho_solve, solve_triangular), and so does a row
of a in matmul and rowdots.  Only the arithmetic is compiled: the sorts and signs are
numpy's stable argsort and argmax, whose results are defined exactly.

The same bits (tests/core/numerics/test_linalg.py, hashes of every function's results on fixed
inputs in processes): the same under numpy's AVX-512, AVX2 and baseline loops
(``NPY_DISABLE_CPU_FEATURES=X86_V4``, ``X86_V3``), numba's code for any x86-64
(``NUMBA_CPU_NAME=generic``), OpenBLAS on 1 and 2 threads and with its Prescott,
Sandybridge and SkylakeX kernels (``OPENBLAS_CORETYPE``).  numpy's own results, measured
there: ``@``, ``eigh``, ``solve``, ``cholesky``, ``svd`` and ``inv`` each differ between
OpenBLAS's Prescott, Sandybridge, SkylakeX and (the development machine's default)
Haswell kernels, and ``svd`` between 1 and 2 threads; numpy's own SIMD loops do not
change them (BLAS and LAPACK are not numpy's loops).

Accuracy (random matrices, normal entries; ‖·‖ Frobenius, relative to ‖a‖₂):

===========  =================  ===============  ===================================
n            eigh ‖AV − VΛ‖     eigh ‖VᵀV − I‖   svd ‖A − USVᵀ‖, ‖UᵀU − I‖, ‖VVᵀ − I‖
===========  =================  ===============  ===================================
41           6.8e-15            1.6e-14          1.8e-14, 9.1e-15, 4.4e-14
100          2.0e-14            3.3e-14          8.2e-14, 3.8e-14, 1.9e-13
490          9.9e-14            1.9e-13          1.1e-12, 4.3e-13, 2.7e-12
700          1.3e-13            2.7e-13
===========  =================  ===============  ===================================

eigenvalues within 3.2e-14·‖a‖₂ and singular values within 7.6e-14·s[0] of LAPACK's;
the zero singular values of rank-deficient matrices (100×41 rank 5, 700×490 rank 30…)
at most 6.5e-16·s[0] (LAPACK's 8.9e-16), so that ``s > max(m, n)·ε·s[0]`` gives
LAPACK's rank.  Cholesky, solve and the products are within n·ε·(condition) of
LAPACK's, as any of their orders is.

Small operands, µs: the median of 7 to 31 repeats of 1 to 500 calls, the previous
version (before the four-k passes, the vector dot and the compiled eigh ends; the same
bits), this one and numpy (OpenBLAS, 1 thread) timed in turn in one process, on the
2-core development machine under a load of 2 to 4 (±15%):

===========================  ========  =====  =====
operation                    previous  now    numpy
===========================  ========  =====  =====
eigh 41                      228       199    132
eigh 100                     1312      1263   749
eigh 490                     73300     60700  24300
matmul 44×41 · 41×41         11.7      5.8    5.1
matmul 44×41 · (41×41)ᵀ      12.4      8.1    5.3
matmul 41×41 · 41×41         11.0      5.3    4.5
matmul 41×22 · 22×41         7.1       4.3    3.2
matmul 41×41 · 41            1.34      1.29   0.99
matmul 41 · 41               1.71      0.68   0.72
matmul 22 · 22×41            1.59      1.05   0.87
rowdots 44×41                1.46      1.49   2.04
===========================  ========  =====  =====

Speed, ms (the median of 5 to 21 runs on the 2-core development machine under a load of
about 5, so ±30%; the portable functions compiled for its AVX-512; numpy and scipy on
OpenBLAS's Haswell kernels, 1 thread and 2):

=========================  ========  ===============  ===============
operation                  portable  numpy, 1 thread  numpy, 2 threads
=========================  ========  ===============  ===============
matmul 4400×41 · 41        0.053     0.035            0.030
matmul 700×490 · 490       0.114     0.038            0.044
matmul 100×490 · 490×100   0.53      0.22             0.22
matmul 41×41 · 41×41       0.011     0.006            0.006
matmul 490×490 · 490×490   16.8      6.3              24.0
gram 41×41                 0.011     0.006            0.005
gram 490×490               11.3      5.5              5.6
rowdots 490×490            0.078     0.068            0.064
cholesky 41                0.007     0.016            0.017
cholesky 100               0.023     0.047            0.030
cholesky 490               2.5       2.0              1.1
cho_solve 41, a vector     0.009     0.018            0.016
cho_solve 490, a vector    0.57      0.34             0.26
solve 41, a vector         0.036     0.019            0.017
solve 100, a vector        0.17      0.077            0.051
solve 490, a vector        12.6      3.6              5.3
inv 41                     0.044     0.033            0.032
inv 490                    33.5      15.4             10.7
eigh 41                    0.19      0.18             0.13
eigh 100                   1.2       0.93             0.60
eigh 490                   59        37               63
eigh 700                   233       75               324
svd 41×41                  0.63      0.29             0.21
svd 100×100                8.8       1.5              1.7
svd 490×41, rank 30        4.1       0.75             0.56
svd 41×490, rank 30        4.2       0.96             0.81
svd 490×490                621       62               359
=========================  ========  ===============  ===============
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike

__all__ = ["matmul", "gram", "rowdots", "cholesky", "cho_solve", "solve_triangular",
           "solve", "inv", "eigh", "svd"]

_jit = numba.njit(nogil=True, cache=True, error_model="numpy")

_EPS = 2.0 ** -52


def _matrix(x: ArrayLike, name: str = "a") -> np.ndarray:
    """x as a new-or-shared C-contiguous float64 array, 2-D (else a ValueError)."""
    a = np.ascontiguousarray(x, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"{name} must be 2-D, not {a.ndim}-D")
    return a


def _square(x: ArrayLike) -> np.ndarray:
    """x as a C-contiguous float64 square matrix, or numpy's LinAlgError."""
    a = np.ascontiguousarray(x, dtype=float)
    if a.ndim != 2:
        raise np.linalg.LinAlgError(
            f"{a.ndim}-dimensional array given. Array must be two-dimensional")
    if a.shape[0] != a.shape[1]:
        raise np.linalg.LinAlgError("Last 2 dimensions of the array must be square")
    return a


def _right_side(b: ArrayLike, n: int) -> tuple[np.ndarray, bool]:
    """b (n or n×r) as a new C-contiguous n×r float64 array, and whether it was 1-D."""
    b = np.array(b, dtype=float, order="C", copy=True)
    if b.ndim not in (1, 2) or b.shape[0] != n:
        raise ValueError(f"b must have shape ({n},) or ({n}, r), not {b.shape}")
    return b.reshape(n, b.shape[1] if b.ndim == 2 else 1), b.ndim == 1


# ---------------------------------------------------------------------------- products


@_jit
def _matmul_rows(a: np.ndarray, b: np.ndarray, out: np.ndarray, upper: bool) -> None:
    """out = a·b, C-contiguous a (m×K, K ≥ 1), b (K×n); each sum in increasing k.

    Four rows of out at a time, each pass over a row of b updating all four; with
    ``upper`` only the columns from each group's first row on (the upper triangle and a
    few entries below it).  Every element of out is written.
    """
    m = a.shape[0]
    i = 0
    while i + 4 <= m:
        start = i if upper else 0
        _four_rows(a[i:i + 4], b, start, out[i, start:], out[i + 1, start:],
                   out[i + 2, start:], out[i + 3, start:])
        i += 4
    for i in range(i, m):
        start = i if upper else 0
        _one_row(a[i], b, start, out[i, start:])


@_jit
def _four_rows(a: np.ndarray, b: np.ndarray, start: int, o0: np.ndarray, o1: np.ndarray,
               o2: np.ndarray, o3: np.ndarray) -> None:
    """Rows o0…o3 = a[0…3]·b[:, start:], each sum in increasing k.

    The rows are views indexed from 0, which the compiler takes in vectors (an index
    from ``start`` would need numba's check for negative indices in the loop).  Each
    pass over the rows adds four products to every element, one after the other
    (((o + a_k·b_k) + a_k+1·b_k+1) + …), the same roundings in the same order as four
    passes, with a quarter of the loads and stores.
    """
    n = o0.shape[0]
    depth = a.shape[1]
    b0 = b[0, start:]
    for j in range(n):
        b0j = b0[j]
        o0[j] = a[0, 0] * b0j
        o1[j] = a[1, 0] * b0j
        o2[j] = a[2, 0] * b0j
        o3[j] = a[3, 0] * b0j
    k = 1
    while k + 4 <= depth:
        p0, p1, p2, p3 = a[0, k], a[1, k], a[2, k], a[3, k]
        q0, q1, q2, q3 = a[0, k + 1], a[1, k + 1], a[2, k + 1], a[3, k + 1]
        r0, r1, r2, r3 = a[0, k + 2], a[1, k + 2], a[2, k + 2], a[3, k + 2]
        s0, s1, s2, s3 = a[0, k + 3], a[1, k + 3], a[2, k + 3], a[3, k + 3]
        bp, bq = b[k, start:], b[k + 1, start:]
        br, bs = b[k + 2, start:], b[k + 3, start:]
        for j in range(n):
            x, y, z, w = bp[j], bq[j], br[j], bs[j]
            o0[j] = (((o0[j] + p0 * x) + q0 * y) + r0 * z) + s0 * w
            o1[j] = (((o1[j] + p1 * x) + q1 * y) + r1 * z) + s1 * w
            o2[j] = (((o2[j] + p2 * x) + q2 * y) + r2 * z) + s2 * w
            o3[j] = (((o3[j] + p3 * x) + q3 * y) + r3 * z) + s3 * w
        k += 4
    for k in range(k, depth):
        a0, a1, a2, a3 = a[0, k], a[1, k], a[2, k], a[3, k]
        bk = b[k, start:]
        for j in range(n):
            bkj = bk[j]
            o0[j] += a0 * bkj
            o1[j] += a1 * bkj
            o2[j] += a2 * bkj
            o3[j] += a3 * bkj


@_jit
def _one_row(x: np.ndarray, b: np.ndarray, start: int, o: np.ndarray) -> None:
    """o = x·b[:, start:] (x of K ≥ 1 values), each sum in increasing k; four products
    added to every element a pass, as :func:`_four_rows`."""
    n = o.shape[0]
    depth = x.shape[0]
    b0 = b[0, start:]
    x0 = x[0]
    for j in range(n):
        o[j] = x0 * b0[j]
    k = 1
    while k + 4 <= depth:
        p, q, r, s = x[k], x[k + 1], x[k + 2], x[k + 3]
        bp, bq = b[k, start:], b[k + 1, start:]
        br, bs = b[k + 2, start:], b[k + 3, start:]
        for j in range(n):
            o[j] = (((o[j] + p * bp[j]) + q * bq[j]) + r * br[j]) + s * bs[j]
        k += 4
    for k in range(k, depth):
        xk = x[k]
        bk = b[k, start:]
        for j in range(n):
            o[j] += xk * bk[j]


@_jit
def _matvec(a: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = a·x, C-contiguous a (m×K, K ≥ 1), x (K); each sum in increasing k."""
    m, depth = a.shape
    i = 0
    while i + 4 <= m:
        s0, s1, s2, s3 = a[i, 0] * x[0], a[i + 1, 0] * x[0], a[i + 2, 0] * x[0], a[i + 3, 0] * x[0]
        for k in range(1, depth):
            xk = x[k]
            s0 += a[i, k] * xk
            s1 += a[i + 1, k] * xk
            s2 += a[i + 2, k] * xk
            s3 += a[i + 3, k] * xk
        out[i], out[i + 1], out[i + 2], out[i + 3] = s0, s1, s2, s3
        i += 4
    for i in range(i, m):
        s = a[i, 0] * x[0]
        for k in range(1, depth):
            s += a[i, k] * x[k]
        out[i] = s


@_jit
def _vdot(x: np.ndarray, y: np.ndarray) -> float:
    """Σ x[k]·y[k] in increasing k from the first product on (K ≥ 1), a float."""
    s: float = x[0] * y[0]
    for k in range(1, x.shape[0]):
        s += x[k] * y[k]
    return s


@_jit
def _mirror_upper(out: np.ndarray) -> None:
    """Copy the upper triangle of a square matrix onto its lower one."""
    for i in range(out.shape[0]):
        for j in range(i):
            out[i, j] = out[j, i]


@_jit
def _rowdots(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out[i] = Σ_k a[i, k]·b[i, k] in increasing k (K ≥ 1), four rows side by side."""
    m, depth = a.shape
    i = 0
    while i + 4 <= m:
        s0, s1 = a[i, 0] * b[i, 0], a[i + 1, 0] * b[i + 1, 0]
        s2, s3 = a[i + 2, 0] * b[i + 2, 0], a[i + 3, 0] * b[i + 3, 0]
        for k in range(1, depth):
            s0 += a[i, k] * b[i, k]
            s1 += a[i + 1, k] * b[i + 1, k]
            s2 += a[i + 2, k] * b[i + 2, k]
            s3 += a[i + 3, k] * b[i + 3, k]
        out[i], out[i + 1], out[i + 2], out[i + 3] = s0, s1, s2, s3
        i += 4
    for i in range(i, m):
        s = a[i, 0] * b[i, 0]
        for k in range(1, depth):
            s += a[i, k] * b[i, k]
        out[i] = s


def matmul(a: ArrayLike, b: ArrayLike) -> np.ndarray | float:
    """``a @ b`` for 1-D and 2-D operands, the same bits on every machine.

    Each element is Σ_k a[i, k]·b[k, j] summed in increasing k, one rounding per product
    and per sum (a sum over nothing is 0).

    Parameters
    ----------
    a, b : array_like
        1-D or 2-D, converted to float64: matrix·matrix, matrix·vector, vector·matrix or
        vector·vector, with numpy's rules for the shapes.

    Returns
    -------
    numpy.ndarray or float
        A new array of ``a @ b``'s shape; a float for two vectors.
    """
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    ndim_a, ndim_b = a.ndim, b.ndim
    if not (0 < ndim_a < 3 and 0 < ndim_b < 3):
        raise ValueError("matmul takes 1-D and 2-D operands only")
    depth = a.shape[-1]
    if depth != b.shape[0]:
        raise ValueError(f"matmul: the operands' inner dimensions differ ({depth} and "
                         f"{b.shape[0]}): shapes {a.shape} and {b.shape}")
    if ndim_b == 1:
        if ndim_a == 1:
            return _vdot(a, b) if depth else 0.0
        if not depth:
            return np.zeros(a.shape[0])
        out = np.empty(a.shape[0])
        _matvec(a, b, out)
        return out
    if not depth:
        return np.zeros(b.shape[1] if ndim_a == 1 else (a.shape[0], b.shape[1]))
    if ndim_a == 1:
        out = np.empty(b.shape[1])
        _one_row(a, b, 0, out)
        return out
    out = np.empty((a.shape[0], b.shape[1]))
    _matmul_rows(a, b, out, False)
    return out


def gram(a: ArrayLike) -> np.ndarray:
    """``a @ a.T``, exactly symmetric, the same bits on every machine.

    Parameters
    ----------
    a : array_like
        A 2-D array (m×K), converted to float64.

    Returns
    -------
    numpy.ndarray
        A new m×m array, equal to ``matmul(a, a.T)`` bit for bit.
    """
    a = _matrix(a)
    if not a.shape[1]:
        return np.zeros((a.shape[0], a.shape[0]))
    out = np.empty((a.shape[0], a.shape[0]))  # the upper triangle written, then mirrored
    _matmul_rows(a, np.ascontiguousarray(a.T), out, True)
    _mirror_upper(out)
    return out


def rowdots(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The dot product of each row of a with the same row of b, ``einsum("ij,ij->i")``.

    Parameters
    ----------
    a, b : array_like
        2-D arrays of one shape (m×K), converted to float64.

    Returns
    -------
    numpy.ndarray
        A new array of m sums, each in increasing k.
    """
    a, b = _matrix(a), _matrix(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"rowdots: shapes {a.shape} and {b.shape} differ")
    if not a.shape[1]:
        return np.zeros(a.shape[0])
    out = np.empty(a.shape[0])
    _rowdots(a, b, out)
    return out


# ------------------------------------------------------------------ triangular systems


@_jit
def _cholesky_upper(a: np.ndarray, c: np.ndarray) -> int:
    """The upper factor of a (its upper triangle read) into c (zeroed): −1, or the row
    whose pivot is not positive.

    Row i: a[i, j] less c[k, i]·c[k, j] for k < i in increasing k (four rows of c a pass,
    in vectors across j), then divided by c[i, i].
    """
    n = a.shape[0]
    for i in range(n):
        row = c[i, i:]  # views indexed from 0: vectorised
        row[:] = a[i, i:]
        k = 0
        while k + 4 <= i:
            f0, f1, f2, f3 = c[k, i], c[k + 1, i], c[k + 2, i], c[k + 3, i]
            c0, c1, c2, c3 = c[k, i:], c[k + 1, i:], c[k + 2, i:], c[k + 3, i:]
            for j in range(row.shape[0]):
                row[j] = (((row[j] - f0 * c0[j]) - f1 * c1[j]) - f2 * c2[j]) - f3 * c3[j]
            k += 4
        for k in range(k, i):
            f = c[k, i]
            ck = c[k, i:]
            for j in range(row.shape[0]):
                row[j] -= f * ck[j]
        pivot = row[0]
        if not pivot > 0.0:  # NaN too
            return i
        r = math.sqrt(pivot)
        row[0] = r
        for j in range(1, row.shape[0]):
            row[j] /= r
    return -1


@_jit
def _forward_by_columns(lt: np.ndarray, b: np.ndarray) -> None:
    """Solve L·x = b in place for lower L given as lt = Lᵀ (columns of L contiguous).

    x[k] = b[k] / L[k, k]; then b[j] −= L[j, k]·x[k] for j > k: each entry's updates in
    increasing k, in vectors across b's rows.
    """
    n, r = b.shape
    for k in range(n):
        d = lt[k, k]
        for t in range(r):
            b[k, t] /= d
        for j in range(k + 1, n):
            f = lt[k, j]
            for t in range(r):
                b[j, t] -= f * b[k, t]


@_jit
def _backward_by_columns(ut: np.ndarray, b: np.ndarray) -> None:
    """Solve U·x = b in place for upper U given as ut = Uᵀ (columns of U contiguous).

    x[k] = b[k] / U[k, k] for k decreasing; then b[j] −= U[j, k]·x[k] for j < k: each
    entry's updates in decreasing k.
    """
    n, r = b.shape
    for k in range(n - 1, -1, -1):
        d = ut[k, k]
        for t in range(r):
            b[k, t] /= d
        for j in range(k):
            f = ut[k, j]
            for t in range(r):
                b[j, t] -= f * b[k, t]


def cholesky(a: ArrayLike, lower: bool = False) -> np.ndarray:
    """The Cholesky factor of a symmetric positive definite matrix, as scipy's.

    Parameters
    ----------
    a : array_like
        A square matrix; only its upper triangle is read (its lower one if ``lower``).
    lower : bool
        Return the lower factor L (L·Lᵀ = a) instead of the upper c (cᵀ·c = a).

    Returns
    -------
    numpy.ndarray
        A new triangular matrix, zeros in the other triangle.

    Raises
    ------
    numpy.linalg.LinAlgError
        When a leading minor is not positive definite (a pivot ≤ 0 or NaN).
    """
    a = _square(a)
    c = np.zeros_like(a)
    failed = _cholesky_upper(np.ascontiguousarray(a.T) if lower else a, c)
    if failed >= 0:
        raise np.linalg.LinAlgError(
            f"{failed + 1}-th leading minor of the array is not positive definite")
    return c.T.copy() if lower else c


def cho_solve(c: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Solve a·x = b given a's upper Cholesky factor c (``scipy.linalg.cho_solve((c, False), b)``).

    Parameters
    ----------
    c : array_like
        The upper factor (n×n, cᵀ·c = a); its lower triangle is not read.
    b : array_like
        n values or an n×r matrix.

    Returns
    -------
    numpy.ndarray
        A new array of b's shape.
    """
    c = _square(c)
    x, vector = _right_side(b, c.shape[0])
    _forward_by_columns(c, x)  # cᵀ·y = b: the columns of cᵀ are c's rows
    _backward_by_columns(np.ascontiguousarray(c.T), x)
    return x[:, 0] if vector else x


def solve_triangular(a: ArrayLike, b: ArrayLike, lower: bool = False) -> np.ndarray:
    """Solve a·x = b for triangular a (``scipy.linalg.solve_triangular(a, b, lower=lower)``).

    Parameters
    ----------
    a : array_like
        An n×n triangular matrix; only its upper (or, if ``lower``, lower) triangle is read.
    b : array_like
        n values or an n×r matrix.
    lower : bool
        Whether a is lower triangular.

    Returns
    -------
    numpy.ndarray
        A new array of b's shape.

    Raises
    ------
    numpy.linalg.LinAlgError
        When a has a zero on its diagonal.
    """
    a = _square(a)
    x, vector = _right_side(b, a.shape[0])
    zeros = np.flatnonzero(np.diagonal(a) == 0.0)
    if zeros.size:
        raise np.linalg.LinAlgError(
            f"singular matrix: resolution failed at diagonal {zeros[0]}")
    at = np.ascontiguousarray(a.T)
    if lower:
        _forward_by_columns(at, x)
    else:
        _backward_by_columns(at, x)
    return x[:, 0] if vector else x


# ------------------------------------------------------------------ general systems


@_jit
def _axpy(f: float, x: np.ndarray, y: np.ndarray) -> None:
    """y += f·x elementwise (views indexed from 0: vectorised)."""
    for j in range(y.shape[0]):
        y[j] += f * x[j]


@_jit
def _lu_eliminate(lu: np.ndarray, b: np.ndarray) -> int:
    """LU with partial pivoting of lu in place, b's rows swapped and eliminated alike.

    Returns −1, or the column whose pivot is exactly 0.  The pivot is the first largest
    |value| of the column (LAPACK's idamax); each multiplier a quotient; each entry's
    updates in increasing k, in vectors across the row.
    """
    n = lu.shape[0]
    r = b.shape[1]
    for k in range(n):
        p = k
        biggest = abs(lu[k, k])
        for i in range(k + 1, n):
            if abs(lu[i, k]) > biggest:
                p, biggest = i, abs(lu[i, k])
        if lu[p, k] == 0.0:
            return k
        if p != k:
            for j in range(n):
                lu[k, j], lu[p, j] = lu[p, j], lu[k, j]
            for t in range(r):
                b[k, t], b[p, t] = b[p, t], b[k, t]
        pivot = lu[k, k]
        for i in range(k + 1, n):
            f = lu[i, k] / pivot
            lu[i, k] = f
            _axpy(-f, lu[k, k + 1:], lu[i, k + 1:])
            for t in range(r):
                b[i, t] -= f * b[k, t]
    return -1


def solve(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Solve a·x = b for a general square a, as ``np.linalg.solve``.

    Parameters
    ----------
    a : array_like
        An n×n matrix.
    b : array_like
        n values or an n×r matrix.

    Returns
    -------
    numpy.ndarray
        A new array of b's shape.

    Raises
    ------
    numpy.linalg.LinAlgError
        "Singular matrix" when a pivot is exactly 0.
    """
    lu = _square(a).copy()
    x, vector = _right_side(b, lu.shape[0])
    if _lu_eliminate(lu, x) >= 0:
        raise np.linalg.LinAlgError("Singular matrix")
    _backward_by_columns(np.ascontiguousarray(lu.T), x)
    return x[:, 0] if vector else x


def inv(a: ArrayLike) -> np.ndarray:
    """The inverse of a square matrix, ``solve(a, identity)`` (as ``np.linalg.inv``).

    Raises
    ------
    numpy.linalg.LinAlgError
        "Singular matrix" when a pivot is exactly 0.
    """
    a = _square(a)
    return solve(a, np.eye(a.shape[0]))


# ------------------------------------------------------------------ symmetric eigenproblem


@_jit
def _dot(x: np.ndarray, y: np.ndarray) -> float:
    """Σ x[k]·y[k] in a fixed order: four partial sums over k ≡ 0, 1, 2, 3 (mod 4) in
    increasing k, added as (s0 + s1) + (s2 + s3), then the last n mod 4 products in
    increasing k — four independent chains where one would wait on each addition."""
    n = x.shape[0]
    s0 = s1 = s2 = s3 = 0.0
    k = 0
    while k + 4 <= n:
        s0 += x[k] * y[k]
        s1 += x[k + 1] * y[k + 1]
        s2 += x[k + 2] * y[k + 2]
        s3 += x[k + 3] * y[k + 3]
        k += 4
    s = (s0 + s1) + (s2 + s3)
    for k in range(k, n):
        s += x[k] * y[k]
    return s


@_jit
def _hypot(x: float, y: float) -> float:
    """√(x² + y²) without overflow, in IEEE arithmetic alone (the C library's hypot
    differs between libraries): the larger |.| times √(1 + r²), r the ratio."""
    a, b = abs(x), abs(y)
    if a < b:
        a, b = b, a
    if a == 0.0:
        return 0.0
    r = b / a
    return a * math.sqrt(1.0 + r * r)


@_jit
def _tridiagonalise(w: np.ndarray, d: np.ndarray, e: np.ndarray) -> None:
    """Householder reduction of a symmetric matrix to tridiagonal form (EISPACK's tred2,
    as JAMA writes it), on w = Vᵀ: rows of w are JAMA's columns of V, so every loop runs
    along a contiguous row.  w holds the matrix in its upper triangle (the lower one of
    the matrix given) and comes back as Qᵀ (Q·T·Qᵀ = the matrix); d the diagonal of T, e
    its subdiagonal in e[1:]."""
    n = w.shape[0]
    for j in range(n):
        d[j] = w[j, n - 1]
    for i in range(n - 1, 0, -1):
        scale = 0.0
        for k in range(i):
            scale += abs(d[k])
        h = 0.0
        if scale == 0.0:
            e[i] = d[i - 1]
            for j in range(i):
                d[j] = w[j, i - 1]
                w[j, i] = 0.0
                w[i, j] = 0.0
        else:
            for k in range(i):
                d[k] /= scale
                h += d[k] * d[k]
            f = d[i - 1]
            g = math.sqrt(h)
            if f > 0.0:
                g = -g
            e[i] = scale * g
            h -= f * g
            d[i - 1] = f - g
            # e = (the matrix's leading i×i block)·d: the part below the diagonal by
            # rows (in vectors), then each row's diagonal and upper part as a dot.
            for j in range(i):
                e[j] = 0.0
            for j in range(i):
                w[i, j] = d[j]
                _axpy(d[j], w[j, j + 1:i], e[j + 1:i])
            for j in range(i):
                e[j] = (e[j] + w[j, j] * d[j]) + _dot(w[j, j + 1:i], d[j + 1:i])
            f = 0.0
            for j in range(i):
                e[j] /= h
                f += e[j] * d[j]
            hh = f / (h + h)
            for j in range(i):
                e[j] -= hh * d[j]
            for j in range(i):
                f, g = d[j], e[j]
                row, dj, ej = w[j, j:i], d[j:i], e[j:i]
                for k in range(row.shape[0]):
                    row[k] -= f * ej[k] + g * dj[k]
                d[j] = w[j, i - 1]
                w[j, i] = 0.0
        d[i] = h
    # Accumulate the transformations.
    for i in range(n - 1):
        w[i, n - 1] = w[i, i]
        w[i, i] = 1.0
        h = d[i + 1]
        if h != 0.0:
            v = w[i + 1, :i + 1]
            for k in range(i + 1):
                d[k] = v[k] / h
            for j in range(i + 1):
                _axpy(-_dot(v, w[j, :i + 1]), d[:i + 1], w[j, :i + 1])
        for k in range(i + 1):
            w[i + 1, k] = 0.0
    for j in range(n):
        d[j] = w[j, n - 1]
        w[j, n - 1] = 0.0
    w[n - 1, n - 1] = 1.0
    e[0] = 0.0


@_jit
def _rotate_rows(x: np.ndarray, y: np.ndarray, c: float, s: float) -> None:
    """(x, y) ← (c·x − s·y, s·x + c·y) elementwise: a plane rotation of two rows."""
    for k in range(x.shape[0]):
        h = y[k]
        y[k] = s * x[k] + c * h
        x[k] = c * x[k] - s * h


@_jit
def _four_rotations(y: np.ndarray, x0: np.ndarray, x1: np.ndarray, x2: np.ndarray,
                    x3: np.ndarray, c0: float, s0: float, c1: float, s1: float, c2: float,
                    s2: float, c3: float, s3: float) -> None:
    """The rotations (x0, y), (x1, x0), (x2, x1), (x3, x2) by (c0, s0) … (c3, s3), in
    that order, of rows each :func:`_rotate_rows` would give, in one pass: the row the
    next rotation takes is carried from one to the next in a register."""
    for k in range(y.shape[0]):
        h = y[k]
        x = x0[k]
        y[k] = s0 * x + c0 * h
        h = c0 * x - s0 * h
        x = x1[k]
        x0[k] = s1 * x + c1 * h
        h = c1 * x - s1 * h
        x = x2[k]
        x1[k] = s2 * x + c2 * h
        h = c2 * x - s2 * h
        x = x3[k]
        x2[k] = s3 * x + c3 * h
        x3[k] = c3 * x - s3 * h


@_jit
def _rotate_sweep(w: np.ndarray, l: int, m: int, cs: np.ndarray,  # noqa: E741
                  ss: np.ndarray) -> None:
    """The rotations of rows (i, i + 1) of w by (cs[i], ss[i]) for i = m − 1, m − 2, …, l,
    in that order, four at a pass (each element's operations those of one at a time)."""
    i = m - 1
    while i - 3 >= l:
        _four_rotations(w[i + 1], w[i], w[i - 1], w[i - 2], w[i - 3], cs[i], ss[i],
                        cs[i - 1], ss[i - 1], cs[i - 2], ss[i - 2], cs[i - 3], ss[i - 3])
        i -= 4
    for i in range(i, l - 1, -1):
        _rotate_rows(w[i], w[i + 1], cs[i], ss[i])


@_jit
def _tridiagonal_ql(w: np.ndarray, d: np.ndarray, e: np.ndarray) -> bool:
    """Eigenvalues and vectors of the tridiagonal (d, e[1:]) by the implicit QL method
    with Wilkinson's shift (EISPACK's tql2, as JAMA writes it), the rotations applied to
    the rows of w.  Returns False if an eigenvalue took more than 30·n iterations."""
    n = d.shape[0]
    cs, ss = np.empty(n), np.empty(n)
    for i in range(1, n):
        e[i - 1] = e[i]
    e[n - 1] = 0.0
    f = 0.0
    tst1 = 0.0
    for l in range(n):  # noqa: E741 (the algorithm's name for it)
        tst1 = max(tst1, abs(d[l]) + abs(e[l]))
        m = l
        while m < n - 1 and abs(e[m]) > _EPS * tst1:
            m += 1
        iterations = 0
        while m > l:
            iterations += 1
            if iterations > 30 * n:
                return False
            g = d[l]
            p = (d[l + 1] - g) / (2.0 * e[l])
            r = _hypot(p, 1.0)
            if p < 0.0:
                r = -r
            d[l] = e[l] / (p + r)
            d[l + 1] = e[l] * (p + r)
            dl1 = d[l + 1]
            h = g - d[l]
            for i in range(l + 2, n):
                d[i] -= h
            f += h
            p = d[m]
            c = c2 = c3 = 1.0
            el1 = e[l + 1]
            s = s2 = 0.0
            for i in range(m - 1, l - 1, -1):
                c3 = c2
                c2 = c
                s2 = s
                g = c * e[i]
                h = c * p
                r = _hypot(p, e[i])
                e[i + 1] = s * r
                s = e[i] / r
                c = p / r
                p = c * d[i] - s * g
                d[i + 1] = h + s * (c * g + s * d[i])
                cs[i], ss[i] = c, s
            _rotate_sweep(w, l, m, cs, ss)
            p = -s * s2 * c3 * el1 * e[l] / dl1
            e[l] = s * p
            d[l] = c * p
            if not abs(e[l]) > _EPS * tst1:
                break
        d[l] += f
        e[l] = 0.0
    return True


def _by_sign(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rows with each one's first largest-|.| entry made positive, and the signs used."""
    if rows.shape[1] == 0:
        return rows.copy(), np.ones(rows.shape[0])
    picked = rows[np.arange(rows.shape[0]), np.argmax(np.abs(rows), axis=1)]
    signs = np.where(picked < 0.0, -1.0, 1.0)
    return rows * signs[:, None], signs


def _finite(a: np.ndarray) -> np.ndarray:
    """a, or scipy's ValueError if it holds an inf or a NaN."""
    if not np.isfinite(a).all():
        raise ValueError("array must not contain infs or NaNs")
    return a


@_jit
def _lower_finite(a: np.ndarray) -> bool:
    """Whether every entry of a's lower triangle (its diagonal with it) is finite."""
    for i in range(a.shape[0]):
        for j in range(i + 1):
            if not math.isfinite(a[i, j]):
                return False
    return True


@_jit
def _signed_columns(rows: np.ndarray, order: np.ndarray, v: np.ndarray) -> None:
    """v[:, c] = rows[order[c]] times ±1, the sign that makes its first largest-|.|
    entry positive (as :func:`_by_sign`: the first largest, compared strictly)."""
    n = rows.shape[1]
    for c in range(order.shape[0]):
        row = rows[order[c]]
        best, at = abs(row[0]), 0
        for k in range(1, n):
            if abs(row[k]) > best:
                best, at = abs(row[k]), k
        sign = -1.0 if row[at] < 0.0 else 1.0
        for k in range(n):
            v[k, c] = row[k] * sign


def eigh(a: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and eigenvectors of a symmetric matrix, as ``np.linalg.eigh``.

    Householder tridiagonalisation and the implicit QL method (EISPACK's tred2 and tql2);
    see the module's docstring for the accuracy and speed.

    Parameters
    ----------
    a : array_like
        An n×n matrix; only its lower triangle is read (as numpy's default).

    Returns
    -------
    w : numpy.ndarray
        The n eigenvalues in ascending order (equal ones in the order QL found them).
    v : numpy.ndarray
        n×n, column i the unit eigenvector of w[i]; its first largest-|.| entry positive.

    Raises
    ------
    ValueError
        When the lower triangle holds an inf or a NaN.
    numpy.linalg.LinAlgError
        "Eigenvalues did not converge" after 30·n QL iterations for one eigenvalue (not
        seen in the tests).
    """
    a = _square(a)
    n = a.shape[0]
    if not n:
        return np.empty(0), np.empty((0, 0))
    if not _lower_finite(a):
        raise ValueError("array must not contain infs or NaNs")
    w = np.array(a.T, order="C")  # a copy, a's lower triangle in its upper one
    d, e = np.empty(n), np.empty(n)
    _tridiagonalise(w, d, e)
    if not _tridiagonal_ql(w, d, e):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")
    order = np.argsort(d, kind="stable")
    v = np.empty((n, n))
    _signed_columns(w, order, v)
    return d[order], v


# ------------------------------------------------------------------ singular values

_JACOBI_SWEEPS = 30  # LAPACK's dgesvj allows as many


@_jit
def _orthogonalise_rows(g: np.ndarray, j: np.ndarray, length: int) -> bool:
    """One-sided Jacobi (Hestenes): rotate pairs of rows of g (k×L, k ≤ L) until every
    two are orthogonal to √L·ε of their norms (dgesvj's tolerance), the same rotations
    on the rows of j.  Pairs (p, q) cyclically by rows; Rutishauser's rotation; squared
    norms computed at each sweep's start and updated by the rotations.  A row of norm
    within ε of the largest is rounding, not a direction: it is set to 0 (a singular
    value of 0, its left vector a completion, :func:`_normalise_rows`), since rows of
    noise would rotate on without end.  Returns False if a sweep still rotated after
    the last one allowed.  ``length`` is L, the rows' length before :func:`_active_columns`
    left columns of zeros out (the tolerance is the whole rows')."""
    k = g.shape[0]
    tol = _EPS * math.sqrt(length)
    norms = np.empty(k)
    for _ in range(_JACOBI_SWEEPS):
        largest = 0.0
        for p in range(k):
            norms[p] = _dot(g[p], g[p])
            largest = max(largest, norms[p])
        negligible = _EPS * _EPS * largest
        for p in range(k):
            if norms[p] <= negligible:
                g[p] = 0.0
                norms[p] = 0.0
        rotated = False
        for p in range(k - 1):
            for q in range(p + 1, k):
                alpha, beta = norms[p], norms[q]
                gamma = _dot(g[p], g[q])
                if not abs(gamma) > tol * math.sqrt(alpha) * math.sqrt(beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                if abs(zeta) > 1e150:  # ζ² would overflow: t = 1/(2ζ) to the last bit
                    t = 0.5 / zeta
                else:
                    t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                _rotate_rows(g[p], g[q], c, s)
                _rotate_rows(j[p], j[q], c, s)
                norms[p] = alpha - t * gamma
                norms[q] = beta + t * gamma
        if not rotated:
            return True
    return False


@_jit
def _normalise_rows(g: np.ndarray, s: np.ndarray) -> None:
    """s[p] = ‖g[p]‖ and g[p] /= s[p]; a zero row becomes the first unit vector e_t left
    orthogonal to all other rows (twice Gram–Schmidt against them, kept once more than
    half of it remains), so that the rows are orthonormal."""
    k, length = g.shape
    for p in range(k):
        s[p] = math.sqrt(_dot(g[p], g[p]))
        if s[p] > 0.0:
            for t in range(length):
                g[p, t] /= s[p]
    candidate = 0
    for p in range(k):
        if s[p] > 0.0:
            continue
        while True:
            v = g[p]
            v[:] = 0.0
            v[candidate] = 1.0
            candidate += 1
            for _ in range(2):
                for q in range(k):
                    if q != p and (s[q] > 0.0 or q < p):
                        _axpy(-_dot(g[q], v), g[q], v)
            size = math.sqrt(_dot(v, v))
            if size > 0.5:
                for t in range(length):
                    v[t] /= size
                break


def _active_columns(g: np.ndarray) -> np.ndarray | None:
    """The columns of g the rotations need, or None for all: g without its aligned groups
    of four columns that hold only +0.0 in every row (a visitation feature no treatment
    reaches), the last L mod 4 kept.  The same bits either way: such a column stays +0.0
    under every rotation (c > 0, so c·0 − s·0 and s·0 + c·0 are +0.0), and its products
    add ±0 to partial sums that start at +0.0, which leaves each of them as it is; the
    groups keep their place among :func:`_dot`'s four sums."""
    rows, length = g.shape
    whole = length - length % 4
    if not rows or not whole:
        return None
    used = (g[:, :whole].view(np.uint64) != 0).any(axis=0).reshape(-1, 4).any(axis=1)
    if used.mean() > 0.75:  # too few left out to pay for the copies
        return None
    return np.concatenate([np.flatnonzero(np.repeat(used, 4)), np.arange(whole, length)])


def svd(a: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The thin singular value decomposition, as ``np.linalg.svd(a, full_matrices=False)``.

    One-sided Jacobi on the rows of aᵀ (m ≥ n) or of a (m < n); see the module's
    docstring for the accuracy and speed.

    Parameters
    ----------
    a : array_like
        An m×n matrix.

    Returns
    -------
    u : numpy.ndarray
        m×k with orthonormal columns, k = min(m, n).
    s : numpy.ndarray
        The k singular values, descending (equal ones in the order Jacobi left them).
    vt : numpy.ndarray
        k×n with orthonormal rows; each row's first largest-|.| entry positive, u's
        column flipped with it (u·diag(s)·vt = a).

    Raises
    ------
    ValueError
        When a holds an inf or a NaN.
    numpy.linalg.LinAlgError
        "SVD did not converge" after 30 sweeps (not seen in the tests).
    """
    a = _finite(_matrix(a))
    m, n = a.shape
    k = min(m, n)
    biggest = np.abs(a).max() if a.size else 0.0
    scale = math.ldexp(1.0, -math.frexp(biggest)[1]) if biggest > 0.0 else 1.0
    g = np.array(a.T if m >= n else a, order="C") * scale  # exact: a power of 2
    j = np.eye(k)
    columns = _active_columns(g)
    if columns is None:
        done = _orthogonalise_rows(g, j, g.shape[1])
    else:
        active = np.ascontiguousarray(g[:, columns])
        done = _orthogonalise_rows(active, j, g.shape[1])
        g[:, columns] = active
    if not done:
        raise np.linalg.LinAlgError("SVD did not converge")
    s = np.empty(k)
    _normalise_rows(g, s)
    order = np.argsort(-s, kind="stable")
    s = s[order] / scale
    left, right = (g[order], j[order]) if m >= n else (j[order], g[order])
    vt, signs = _by_sign(right)
    return np.ascontiguousarray(left.T * signs), s, vt
