"""The portable linear algebra against numpy's and scipy's, and its bits."""

import contextlib
import io
import json
import re
import subprocess
import sys

import numba
import numpy as np
import pytest
import scipy.linalg
from threadpoolctl import threadpool_limits

import emulated
from prefpolicy.core.numerics.arithmetic import linalg

EPS = np.finfo(float).eps
SIZES = (1, 2, 3, 41, 100, 490)
LinAlgError = np.linalg.LinAlgError


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    """numpy's products in the checks on one thread (OpenBLAS's wait on each other on a
    busy machine)."""
    with threadpool_limits(1, user_api="blas"):
        yield


def _random(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


def _low_rank(m, n, rank, seed=0):
    """An m×n matrix of the given rank, its zero singular values exact in real numbers."""
    return linalg.matmul(_random((m, rank), seed), _random((rank, n), seed + 1))


def _graded(n, condition, seed=0):
    """A symmetric positive definite n×n matrix of the given condition number."""
    q, _ = np.linalg.qr(_random((n, n), seed))
    return (q * np.geomspace(1.0, 1.0 / condition, n)) @ q.T


def _same_bits(got, ref):
    np.testing.assert_array_equal(np.asarray(got).view(np.int64), np.asarray(ref).view(np.int64))


# ------------------------------------------------------------------------ products


def _sequential(a, b):
    """a @ b in plain Python: each sum in increasing k, from the first product on."""
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            s = a[i, 0] * b[0, j]
            for k in range(1, a.shape[1]):
                s = s + a[i, k] * b[k, j]
            out[i, j] = s
    return out


@pytest.mark.parametrize("m, depth, n", [(1, 1, 1), (7, 5, 9), (9, 17, 3), (13, 3, 1),
                                         (4, 9, 8), (6, 10, 11), (5, 41, 41), (1, 22, 41)])
def test_matmul_sums_in_increasing_k_bit_for_bit(m, depth, n):
    a, b = _random((m, depth), 1) * 1e3, _random((depth, n), 2)  # roundings that show
    ref = _sequential(a, b)
    _same_bits(linalg.matmul(a, b), ref)
    _same_bits(linalg.matmul(a, b[:, 0]), ref[:, 0])  # matrix · vector
    _same_bits(linalg.matmul(a[0], b), ref[0])  # vector · matrix
    for i in range(m):  # vector · vector: a float
        dot = linalg.matmul(a[i], b[:, -1])
        assert type(dot) is float
        _same_bits(dot, ref[i, -1])
    _same_bits(linalg.rowdots(a, a), [_sequential(row[None], row[:, None])[0, 0] for row in a])
    _same_bits(linalg.gram(a), _sequential(a, a.T))


def test_each_sum_starts_from_its_first_product():
    """A sum of −0s is −0 (from 0 it would be +0), in every product's path."""
    neg, pos = np.full((5, 9), -0.0), np.ones((9, 6))
    for got in (linalg.matmul(neg, pos), linalg.matmul(neg, pos[:, 0]),
                linalg.matmul(neg[0], pos), [linalg.matmul(neg[0], pos[:, 0])],
                linalg.rowdots(neg, np.ones((5, 9)))):
        assert np.signbit(got).all()


@pytest.mark.parametrize("m, depth, n", [(4400, 41, None), (700, 490, None), (100, 490, 100),
                                         (41, 41, 41), (3, 490, 2)])
def test_matmul_near_numpys(m, depth, n):
    a = _random((m, depth), 3)
    b = _random(depth if n is None else (depth, n), 4)
    got, ref = linalg.matmul(a, b), a @ b
    assert got.shape == ref.shape
    bound = depth * EPS * linalg.matmul(np.abs(a), np.abs(b))
    assert (np.abs(got - ref) <= bound).all()


def test_matmul_takes_any_strides_and_returns_new_arrays():
    a, b = _random((30, 20), 5), _random((30, 25), 6)
    _same_bits(linalg.matmul(a.T, b), linalg.matmul(np.ascontiguousarray(a.T), b))
    _same_bits(linalg.matmul(a[::2, ::3], b[:21:3, 1]), linalg.matmul(a[::2, ::3].copy(),
                                                                     b[:21:3, 1].copy()))
    assert linalg.matmul(np.arange(6).reshape(2, 3), np.ones(3)).tolist() == [3.0, 12.0]
    got = linalg.matmul(np.eye(3), b[:3])
    assert got is not b and not np.shares_memory(got, b)


def test_a_row_gives_the_same_bits_alone_and_inside_a_matrix():
    a, b = _random((11, 40), 7), _random((40, 23), 8)
    whole = linalg.matmul(a, b)
    for i in (0, 3, 4, 10):
        _same_bits(linalg.matmul(a[i], b), whole[i])
        _same_bits(linalg.matmul(a[i:i + 1], b)[0], whole[i])
    _same_bits(linalg.matmul(a, b[:, 5]), whole[:, 5])


def test_matmul_shapes_and_errors_as_numpys():
    for a, b in [(np.ones((0, 3)), np.ones((3, 4))), (np.ones((2, 0)), np.ones((0, 4))),
                 (np.ones((2, 0)), np.ones(0)), (np.ones(0), np.ones((0, 5)))]:
        got = linalg.matmul(a, b)
        assert got.shape == (a @ b).shape and (got == 0).all()
    assert linalg.matmul(np.ones(0), np.ones(0)) == 0.0
    with pytest.raises(ValueError):
        linalg.matmul(np.ones((2, 3)), np.ones(2))
    with pytest.raises(ValueError):
        linalg.matmul(np.ones((2, 3, 3)), np.ones(3))


@pytest.mark.parametrize("m, depth", [(1, 1), (5, 3), (41, 41), (490, 100), (3, 0), (0, 4)])
def test_gram_is_exactly_symmetric_and_matmuls(m, depth):
    a = _random((m, depth), 9)
    got = linalg.gram(a)
    assert got.shape == (m, m)
    _same_bits(got, got.T)
    _same_bits(got, linalg.matmul(a, a.T))
    np.testing.assert_allclose(got, a @ a.T, rtol=0, atol=max(depth, 1) * 4 * EPS * (depth + 1))


def test_rowdots_as_einsum():
    a, b = _random((1001, 41), 10), _random((1001, 41), 11)
    np.testing.assert_allclose(linalg.rowdots(a, b), np.einsum("ij,ij->i", a, b), atol=1e-13)
    assert linalg.rowdots(np.ones((0, 3)), np.ones((0, 3))).shape == (0,)
    assert linalg.rowdots(np.ones((2, 0)), np.ones((2, 0))).tolist() == [0.0, 0.0]
    with pytest.raises(ValueError):
        linalg.rowdots(np.ones((2, 3)), np.ones((3, 2)))


def _fresh_asm(kernel, *args):
    """The assembly of a kernel compiled afresh (numba shows none for cached code)."""
    fresh = numba.njit(nogil=True, error_model="numpy")(kernel.py_func)
    fresh(*args)
    return "\n".join(fresh.inspect_asm().values()).lower()


def test_the_compiled_kernels_fuse_no_multiply_add_and_take_vectors():
    a, b, out = np.ones((4, 5)), np.ones((5, 9)), np.empty(9)
    asms = {"four rows": _fresh_asm(linalg._four_rows, a, b, 0, out, out, out, out),
            "matvec": _fresh_asm(linalg._matvec, a, b[:, 0], np.empty(4)),
            "one row": _fresh_asm(linalg._one_row, a[0], b, 0, out),
            "vdot": _fresh_asm(linalg._vdot, out, out),
            "rowdots": _fresh_asm(linalg._rowdots, a, a, np.empty(4)),
            "cholesky": _fresh_asm(linalg._cholesky_upper, np.eye(5), np.zeros((5, 5))),
            "forward": _fresh_asm(linalg._forward_by_columns, np.eye(5), b),
            "axpy": _fresh_asm(linalg._axpy, 2.0, out, out.copy()),
            "dot": _fresh_asm(linalg._dot, out, out)}
    for name, asm in asms.items():
        assert not re.search(r"\bv?f(n)?m(add|sub)", asm), name  # one rounding, not two
    for name in ("four rows", "one row", "cholesky", "axpy"):
        assert re.search(r"\bv?mulpd\b", asms[name]), name  # packed: in vectors


# ---------------------------------------------------------------- Cholesky and solves


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("condition", [10.0, 1e12])
def test_cholesky_near_scipys(n, condition):
    a = _graded(n, condition, n)
    c = linalg.cholesky(a)
    ref = scipy.linalg.cholesky(a)
    assert (np.tril(c, -1) == 0).all()
    np.testing.assert_allclose(c, ref, rtol=0, atol=10 * n * EPS * condition)  # forward error
    assert np.abs(linalg.matmul(c.T, c) - a).max() <= 10 * n * EPS  # backward error
    lower = linalg.cholesky(a, lower=True)
    _same_bits(lower, linalg.cholesky(a.T).T)
    assert (np.triu(lower, 1) == 0).all()


def test_cholesky_reads_one_triangle_and_fails_as_scipy():
    a = _graded(6, 100.0)
    _same_bits(linalg.cholesky(np.triu(a) + np.tril(np.full((6, 6), 9.0), -1)),
               linalg.cholesky(a))
    _same_bits(linalg.cholesky(np.tril(a) - np.triu(np.ones((6, 6)), 1), lower=True),
               linalg.cholesky(a, lower=True))
    with pytest.raises(LinAlgError, match="2-th leading minor of the array is not positive"):
        linalg.cholesky([[1.0, 2.0], [2.0, 1.0]])
    singular = linalg.gram(_random((5, 3), 12))  # rank 3: the pivot of row 4 ≈ 0
    with pytest.raises(LinAlgError, match="leading minor"):
        scipy.linalg.cholesky(singular)
    with pytest.raises(LinAlgError, match="leading minor"):
        linalg.cholesky(singular)
    with pytest.raises(LinAlgError, match="1-th leading minor"):
        linalg.cholesky([[np.nan]])
    with pytest.raises(LinAlgError, match="square"):
        linalg.cholesky(np.ones((2, 3)))
    assert linalg.cholesky(np.empty((0, 0))).shape == (0, 0)


@pytest.mark.parametrize("n", SIZES)
def test_cho_solve_and_solve_triangular_near_scipys(n):
    a = _graded(n, 1e6, n)
    c = linalg.cholesky(a)
    b = _random((n, 3), 13)
    for rhs in (b, b[:, 0]):
        ref = scipy.linalg.cho_solve((c, False), rhs)
        got = linalg.cho_solve(c, rhs)
        assert got.shape == rhs.shape
        np.testing.assert_allclose(got, ref, rtol=1e-8 * n, atol=1e-8 * n * np.abs(ref).max())
        for lower, t in ((False, c), (True, c.T)):
            ref = scipy.linalg.solve_triangular(t, rhs, lower=lower)
            np.testing.assert_allclose(linalg.solve_triangular(t, rhs, lower=lower), ref,
                                       rtol=1e-9 * n, atol=1e-9 * n * np.abs(ref).max())
    # a column gives the same bits alone and among others
    _same_bits(linalg.cho_solve(c, b)[:, 1], linalg.cho_solve(c, b[:, 1]))


def test_solve_triangular_fails_as_scipy():
    with pytest.raises(LinAlgError, match="resolution failed at diagonal 1"):
        linalg.solve_triangular([[1.0, 2.0], [0.0, 0.0]], [1.0, 1.0])
    with pytest.raises(ValueError):
        linalg.solve_triangular(np.eye(2), np.ones(3))
    assert linalg.cho_solve(np.empty((0, 0)), np.empty(0)).shape == (0,)


@pytest.mark.parametrize("n", SIZES)
def test_solve_and_inv_near_numpys(n):
    a = _random((n, n), n + 20)
    b = _random((n, 4), 14)
    x = linalg.solve(a, b)
    ref = np.linalg.solve(a, b)
    condition = np.linalg.cond(a)
    np.testing.assert_allclose(x, ref, rtol=0, atol=10 * n * EPS * condition * np.abs(ref).max())
    assert np.abs(linalg.matmul(a, x) - b).max() <= 10 * n * EPS * np.abs(a).sum(1).max() * \
        np.abs(x).max()
    _same_bits(linalg.solve(a, b[:, 2]), x[:, 2])
    inverse = linalg.inv(a)
    np.testing.assert_allclose(inverse, np.linalg.inv(a), rtol=0,
                               atol=10 * n * EPS * condition * np.abs(inverse).max())
    _same_bits(inverse, linalg.solve(a, np.eye(n)))


def test_solve_pivots_and_fails_as_numpy():
    np.testing.assert_allclose(linalg.solve([[0.0, 1.0], [1.0, 0.0]], [2.0, 3.0]), [3.0, 2.0])
    for singular in (np.zeros((2, 2)), [[1.0, 2.0], [2.0, 4.0]], np.ones((3, 3))):
        with pytest.raises(LinAlgError, match="Singular matrix"):
            np.linalg.solve(singular, np.ones(len(singular)))
        with pytest.raises(LinAlgError, match="Singular matrix"):
            linalg.solve(singular, np.ones(len(singular)))
    with pytest.raises(LinAlgError, match="Singular matrix"):
        linalg.inv(np.zeros((3, 3)))
    with pytest.raises(LinAlgError, match="square"):
        linalg.solve(np.ones((2, 3)), np.ones(2))
    assert linalg.solve(np.empty((0, 0)), np.empty(0)).shape == (0,)
    assert linalg.inv(np.empty((0, 0))).shape == (0, 0)


# ---------------------------------------------------------------- eigh and svd


def _check_eigh(a, w, v):
    n = a.shape[0]
    scale = max(np.linalg.norm(a, 2), np.finfo(float).tiny)
    assert np.all(np.diff(w) >= 0)
    assert np.linalg.norm(a @ v - v * w) <= 1e-13 * n * scale
    assert np.linalg.norm(v.T @ v - np.eye(n)) <= 1e-13 * n
    np.testing.assert_allclose(w, np.linalg.eigvalsh(a), rtol=0, atol=1e-13 * n * scale)
    signs = v[np.argmax(np.abs(v), axis=0), np.arange(n)]
    assert (signs > 0).all()  # each column's first largest-|.| entry positive


@pytest.mark.parametrize("n", SIZES)
def test_eigh_accurate(n):
    x = _random((n, n), n + 30)
    a = x + x.T
    w, v = linalg.eigh(a)
    assert w.shape == (n,) and v.shape == (n, n)
    _check_eigh(a, w, v)


@pytest.mark.parametrize("n, rank", [(41, 5), (100, 1), (490, 40)])
def test_eigh_of_ill_conditioned_and_rank_deficient_matrices(n, rank):
    a = linalg.gram(_random((n, rank), n))
    _check_eigh(a, *linalg.eigh(a))
    graded = _graded(n, 1e15, n)
    _check_eigh(graded, *linalg.eigh(graded))
    _check_eigh(np.eye(n), *linalg.eigh(np.eye(n)))  # every eigenvalue repeated


def test_eigh_reads_the_lower_triangle_and_refuses_nan():
    x = _random((7, 7), 40)
    a = x + x.T
    garbage = np.tril(a) + np.triu(np.full((7, 7), 1e300), 1)
    for got, ref in zip(linalg.eigh(garbage), linalg.eigh(a), strict=True):
        _same_bits(got, ref)
    assert [x.shape for x in linalg.eigh(np.empty((0, 0)))] == [(0,), (0, 0)]
    with pytest.raises(ValueError, match="infs or NaNs"):
        linalg.eigh([[1.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(LinAlgError, match="square"):
        linalg.eigh(np.ones((2, 3)))
    one = np.array([[2.5]])
    w, v = linalg.eigh(one)
    assert w.tolist() == [2.5] and v.tolist() == [[1.0]] and one.tolist() == [[2.5]]


def _check_svd(a, u, s, vt, ref=None):
    m, n = a.shape
    k = min(m, n)
    assert u.shape == (m, k) and s.shape == (k,) and vt.shape == (k, n)
    ref = np.linalg.svd(a, compute_uv=False) if ref is None else ref
    top = max(ref[0], np.finfo(float).tiny) if k else 1.0
    assert np.all(np.diff(s) <= 0)
    np.testing.assert_allclose(s / top, ref / top, rtol=0, atol=1e-13 * max(m, n))
    assert np.linalg.norm(a / top - (u * (s / top)) @ vt) <= 1e-13 * max(m, n)
    assert np.linalg.norm(u.T @ u - np.eye(k)) <= 1e-13 * max(m, n)
    assert np.linalg.norm(vt @ vt.T - np.eye(k)) <= 1e-13 * max(m, n)
    # the rank the callers' threshold gives is LAPACK's
    threshold = max(m, n) * EPS * top
    assert (s > threshold).sum() == (ref > threshold).sum()


@pytest.mark.parametrize("m, n", [(1, 1), (2, 3), (3, 2), (41, 41), (100, 41), (41, 100),
                                  (490, 41), (100, 490)])
def test_svd_accurate(m, n):
    a = _random((m, n), m + n)
    _check_svd(a, *linalg.svd(a))


@pytest.mark.parametrize("m, n, rank", [(41, 41, 5), (100, 41, 1), (41, 100, 20),
                                        (490, 100, 30), (6, 8, 3)])
def test_svd_of_rank_deficient_matrices_keeps_the_zeros_small(m, n, rank):
    a = _low_rank(m, n, rank, m)
    u, s, vt = linalg.svd(a)
    _check_svd(a, u, s, vt)
    assert s[rank:].max() <= 10 * EPS * s[0]  # LAPACK's ≈ ε·s[0] too, not √ε
    signs = vt[np.arange(len(s)), np.argmax(np.abs(vt), axis=1)]
    assert (signs > 0).all()
    # the row space from the threshold: the same as numpy's basis spans
    basis = vt[s > max(m, n) * EPS * s[0]]
    ref = np.linalg.svd(a, full_matrices=False)[2][:rank]
    np.testing.assert_allclose(basis.T @ (basis @ ref.T), ref.T, atol=1e-12)


def test_svd_of_exact_zeros_and_empty_matrices():
    for a in (np.zeros((3, 2)), np.zeros((2, 3)), np.array([[1.0, 1.0], [1.0, 1.0]]),
              np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]), np.ones((4, 3)) * 1e-300,
              _random((5, 4), 50) * 1e200):
        _check_svd(a, *linalg.svd(a))
    for shape in ((0, 3), (3, 0), (0, 0)):
        u, s, vt = linalg.svd(np.empty(shape))
        ref = np.linalg.svd(np.empty(shape), full_matrices=False)
        assert (u.shape, s.shape, vt.shape) == tuple(x.shape for x in ref)
    with pytest.raises(ValueError, match="infs or NaNs"):
        linalg.svd([[1.0, np.inf]])


def _sparse_visits(m, n, seed, negative_zero=False):
    """Rows like visitation features: a few cells each, most cells visited by none."""
    rng = np.random.default_rng(seed)
    a = np.zeros((m, n))
    reached = rng.choice(n, size=max(1, n // 4), replace=False)
    for row in a:
        row[rng.choice(reached, size=min(12, len(reached)))] += 1.0 / 12
    if negative_zero:
        a[:, reached[0]] *= -1.0  # -0.0 in the untouched rows of one column
    return a


@pytest.mark.parametrize("m, n, negative_zero", [(400, 490, False), (60, 490, False),
                                                 (490, 60, False), (150, 490, True),
                                                 (30, 7, False)])
def test_svd_leaves_out_columns_of_zeros_and_no_bit_changes(m, n, negative_zero, monkeypatch):
    a = _sparse_visits(m, n, m + n, negative_zero)
    if m < 100:
        a = np.vstack([a, a[: m // 3]])  # repeated rows: a rank below the rows
    fast = linalg.svd(a.T)
    monkeypatch.setattr(linalg, "_active_columns", lambda g: None)  # every column rotated
    whole = linalg.svd(a.T)
    for got, want in zip(fast, whole, strict=True):
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    _check_svd(a.T, *fast)


# ---------------------------------------------------------------- the same bits everywhere


_HASHES = """
import hashlib, json
import numpy as np
from prefpolicy.core.numerics import linalg
rng = np.random.default_rng(7)
a, b, x = rng.standard_normal((97, 61)), rng.standard_normal((61, 53)), rng.standard_normal(61)
tall, square = rng.standard_normal((300, 41)), rng.standard_normal((64, 64))
symmetric, rhs = square + square.T, rng.standard_normal((64, 3))
spd = linalg.gram(rng.standard_normal((64, 80)))
low = linalg.matmul(rng.standard_normal((90, 6)), rng.standard_normal((6, 41)))
c = linalg.cholesky(spd)
results = {
    "matmul": [linalg.matmul(a, b), linalg.matmul(a, x), linalg.matmul(x, b),
               linalg.matmul(x, x), linalg.matmul(tall, tall[0])],
    "gram": [linalg.gram(a)], "rowdots": [linalg.rowdots(a, a)],
    "cholesky": [c, linalg.cholesky(spd, lower=True)],
    "cho_solve": [linalg.cho_solve(c, rhs), linalg.cho_solve(c, rhs[:, 0])],
    "solve_triangular": [linalg.solve_triangular(c, rhs),
                         linalg.solve_triangular(c.T, rhs, lower=True)],
    "solve": [linalg.solve(square, rhs)], "inv": [linalg.inv(square)],
    "eigh": [*linalg.eigh(symmetric), *linalg.eigh(spd)],
    "svd": [*linalg.svd(low), *linalg.svd(low.T), *linalg.svd(tall)],
}
numpys = {"@": [a @ b, tall @ tall[0]], "eigh": np.linalg.eigh(symmetric),
          "solve": [np.linalg.solve(square, rhs)], "svd": np.linalg.svd(low)}
def digest(arrays):
    return hashlib.sha256(b"".join(np.asarray(v, dtype=float).tobytes() for v in arrays)).hexdigest()
print(json.dumps({"linalg": {name: digest(v) for name, v in results.items()},
                  "numpy": {name: digest(v) for name, v in numpys.items()}}))
"""

def _hashes(extra, cache):
    return subprocess.Popen([sys.executable, "-c", _HASHES], text=True,
                            env=emulated.environment(extra, cache),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_the_same_bits_on_emulated_machines(tmp_path):
    here = io.StringIO()
    with contextlib.redirect_stdout(here):  # compiled (or read) into this process's cache,
        exec(_HASHES, {})  # which the other processes then read; numba generic has its own
    procs = {label: _hashes(extra, tmp_path) for label, extra in emulated.MACHINES.items()}
    hashes = {}
    for label, proc in procs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
        hashes[label] = json.loads(out)
    ours = json.loads(here.getvalue())["linalg"]
    assert all(h["linalg"] == ours for h in hashes.values()), hashes
    # The test can fail: numpy's own results differ with OpenBLAS's kernels.
    numpys = {label: h["numpy"] for label, h in hashes.items()}
    assert numpys["BLAS Prescott"]["@"] != numpys["BLAS Sandybridge"]["@"]
    assert numpys["BLAS Prescott"]["eigh"] != numpys["BLAS Sandybridge"]["eigh"]
