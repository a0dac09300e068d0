"""The closed-loop rollout compiled: policies × patients × months, the numpy simulator's bits.

The numpy simulator (:class:`~prefpolicy.core.sim.cancer.Simulator`) writes and reads an
array for every step of every month's arithmetic.  Here, with the portable tanh
(:mod:`~prefpolicy.core.numerics.tanh`: portable numerics, or ``rollout="fast"``), all the months
of a chunk of 64 lanes (a lane is one policy treating one patient) run in one compiled
loop, the tanh inline, the states and sums in registers (:func:`_fused`); with numpy's
tanh (native numerics), each month is three compiled passes over a block of lanes and
numpy's tanh between them (:func:`_block`).  Every other operation is the numpy code's,
in its order and with its rounding (no fused multiply-add, no reassociation;
``np.maximum``'s and ``np.round``'s exact rules), so a rollout here equals the numpy one
bit for bit; the tests compare them on random policies, patients and bins.  That is why
it may serve every session, stored ones included: nothing a session computes changes,
only how fast.

Beside the trajectories it can give only what the learner's proposal step needs of
each offspring, without writing the months out: the cells it visits (the visitation
features, :mod:`~prefpolicy.core.sim.features`), each patient's peak tumor and toxicity, and
(:func:`visit_sums`) the sums over those cells that the expected improvement is made of.

Blocks are shared between up to ``THREADS`` threads (the compiled passes and numpy's
tanh release the interpreter's lock); lanes do not depend on each other, so the result
does not depend on the threads.  Compiled code is cached on disk (numba's cache) the
first time it runs on a machine.

`bench/compiled.py` measures it.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Protocol

import numba
import numpy as np
from numpy.typing import ArrayLike

from ..numerics.tanh import tanh_scalar

if TYPE_CHECKING:
    from ..numerics.arithmetic import Numerics

# Lanes (policy × patient) of one block: its states, pre-activations and the policies'
# parameters stay in a core's cache.
BLOCK_LANES = 4096
# Threads that share a rollout's blocks: the machine's cores, at most 2 unless set.
THREADS = max(1, min(int(os.environ.get("PREFPOLICY_KERNEL_THREADS", "2")),
                     os.cpu_count() or 1))
# A rollout smaller than this runs on the calling thread alone: one patient's 4,400
# offspring are shared, a handful of policies are not worth a thread's hand-off.
_THREADED_LANES = 2048

_POOL: ThreadPoolExecutor | None = None



@numba.njit(nogil=True, cache=True)
def _maximum(a: float, b: float) -> float:
    # np.maximum: a NaN in either wins; otherwise the larger, the first on a tie.
    if a != a:
        return a
    return a if a >= b else b


@numba.njit(nogil=True, cache=True, inline="always")
def _transition(coef: np.ndarray, k: int, d: float, mm: float,
                ww: float) -> tuple[float, float]:
    """The simulator's step from month t to t + 1 of one lane: (M, W) after dose d from
    (mm, ww), with patient column ``k`` of ``coef``, in the numpy code's order."""
    w_next = _maximum(0.0, (ww + coef[2, k] * _maximum(mm, coef[0, k]))
                      + coef[4, k] * (d - coef[6, k]))
    growth = coef[3, k] * _maximum(ww, coef[1, k]) - coef[5, k] * (d - coef[7, k])
    return _maximum(0.0, mm + growth * (1.0 if mm > 0 else 0.0)), w_next


@numba.njit(nogil=True, cache=True)
def _bin(value: float, per_unit: float, count: float) -> np.int32:
    # features._bin: np.round(value·per_unit, 9), nan → 0, +inf → the last bin, clipped
    # to [0, count − 1] (−inf to 0), floor.  A NaN fails both comparisons: bin 0.
    scaled = np.rint((value * per_unit) * 1e9) / 1e9
    top = count - 1.0
    scaled = top if scaled > top else scaled
    scaled = scaled if scaled > 0.0 else 0.0
    return np.int32(math.floor(scaled))


@numba.njit(nogil=True, cache=True)
def _hidden(theta: np.ndarray, n: int, m: np.ndarray, w: np.ndarray, act: np.ndarray) -> None:
    """act[j, lane] = V_j0·M + V_j1·W + V_j2, the numpy code's order of operations."""
    n_pol = theta.shape[1]
    if n == 1:
        for j in range(10):
            for p in range(n_pol):
                act[j, p] = (theta[3 * j, p] * m[p] + theta[3 * j + 1, p] * w[p]) \
                    + theta[3 * j + 2, p]
        return
    for j in range(10):
        for p in range(n_pol):
            v0, v1, v2 = theta[3 * j, p], theta[3 * j + 1, p], theta[3 * j + 2, p]
            for k in range(n):
                lane = p * n + k
                act[j, lane] = (v0 * m[lane] + v1 * w[lane]) + v2


@numba.njit(nogil=True, cache=True)
def _output(theta: np.ndarray, n: int, act: np.ndarray, half: np.ndarray) -> None:
    """half = z / 2 with z = b + u_0·tanh(a_0) + … + u_9·tanh(a_9), unit by unit."""
    n_pol = theta.shape[1]
    if n == 1:
        for p in range(n_pol):
            half[p] = theta[40, p]
        for j in range(10):
            for p in range(n_pol):
                half[p] = half[p] + theta[30 + j, p] * act[j, p]
        for p in range(n_pol):
            half[p] = 0.5 * half[p]
        return
    for p in range(n_pol):
        b = theta[40, p]
        for k in range(n):
            half[p * n + k] = b
    for j in range(10):
        for p in range(n_pol):
            u = theta[30 + j, p]
            for k in range(n):
                lane = p * n + k
                half[lane] = half[lane] + u * act[j, lane]
    for p in range(n_pol):
        for k in range(n):
            half[p * n + k] = 0.5 * half[p * n + k]


@numba.njit(nogil=True, cache=True)
def _month(coef: np.ndarray, n: int, half: np.ndarray, m: np.ndarray, w: np.ndarray, t: int,
           bins: np.ndarray, cells: np.ndarray, peaks: np.ndarray, tumor: np.ndarray,
           toxicity: np.ndarray, dose: np.ndarray) -> None:
    """The dose from tanh(z/2), the month's cell, then the transition to month t + 1.

    ``bins`` = (tumor per unit, tumor bins, toxicity per unit, toxicity bins, dose bins).
    The outputs are month-major: ``cells`` (H, lanes), ``tumor`` and ``toxicity``
    (H+1, lanes), ``dose`` (H, lanes), each written when it has lanes; ``peaks``
    (2, lanes) is the running max of M and W."""
    lanes = m.shape[0]
    for lane in range(lanes):
        half[lane] = 0.5 * (1.0 + half[lane])  # the dose
    if cells.shape[0] > 0:
        x_bins, d_bins = int(bins[3]), int(bins[4])
        for lane in range(lanes):
            cells[t, lane] = (_bin(m[lane], bins[0], bins[1]) * x_bins
                              + _bin(w[lane], bins[2], bins[3])) * d_bins \
                + _bin(half[lane], bins[4], bins[4])
    n_pol = lanes // n
    for p in range(n_pol):
        for k in range(n):
            lane = p * n + k
            m[lane], w[lane] = _transition(coef, k, half[lane], m[lane], w[lane])
    if tumor.shape[0] > 0:
        for lane in range(lanes):
            dose[t, lane] = half[lane]
            tumor[t + 1, lane] = m[lane]
            toxicity[t + 1, lane] = w[lane]
    if peaks.shape[0] > 0:
        for lane in range(lanes):
            peaks[0, lane] = _maximum(peaks[0, lane], m[lane])
            peaks[1, lane] = _maximum(peaks[1, lane], w[lane])


@numba.njit(nogil=True, cache=True)
def _start(coef: np.ndarray, n: int, n_pol: int, m: np.ndarray, w: np.ndarray, peaks: np.ndarray,
           tumor: np.ndarray, toxicity: np.ndarray) -> None:
    for p in range(n_pol):
        for k in range(n):
            lane = p * n + k
            m[lane], w[lane] = coef[0, k], coef[1, k]
            if peaks.shape[0] > 0:
                peaks[0, lane], peaks[1, lane] = coef[0, k], coef[1, k]
            if tumor.shape[0] > 0:
                tumor[0, lane], toxicity[0, lane] = coef[0, k], coef[1, k]


# Lanes of one chunk of the fused rollout: their parameters, states and sums stay in
# registers and the first level of cache for all the months.
CHUNK_LANES = 64


@numba.njit(nogil=True, cache=True, error_model="numpy")
def _fused(theta: np.ndarray, first: int, stop: int, coef: np.ndarray, horizon: int,
           bins: np.ndarray, tumor: np.ndarray, toxicity: np.ndarray, dose: np.ndarray,
           cells: np.ndarray, peaks: np.ndarray) -> None:
    """Policies ``first`` … ``stop`` − 1 of ``theta`` (P, 41) on every patient, all the
    months of a chunk of lanes at once, with the portable tanh inline: the operations
    of :func:`_hidden`, :func:`_output`, :func:`tanh` and :func:`_month` in their
    order, lane by lane, so the same bits. The outputs are the whole rollout's, lane-major
    (a zero-row array for each one not asked for)."""
    n = coef.shape[1]
    par = np.empty((41, CHUNK_LANES))
    cf = np.empty((8, CHUNK_LANES))
    m, w = np.empty(CHUNK_LANES), np.empty(CHUNK_LANES)
    half = np.empty(CHUNK_LANES)
    want_path, want_cells, want_peaks = tumor.shape[0] > 0, cells.shape[0] > 0, \
        peaks.shape[0] > 0
    x_bins, d_bins = int(bins[3]), int(bins[4])
    for start in range(first * n, stop * n, CHUNK_LANES):
        size = min(CHUNK_LANES, stop * n - start)
        for i in range(size):
            lane = start + i
            p = lane // n
            k = lane - p * n
            for q in range(41):
                par[q, i] = theta[p, q]
            for c in range(8):
                cf[c, i] = coef[c, k]
            m[i], w[i] = cf[0, i], cf[1, i]
            if want_peaks:
                peaks[lane, 0], peaks[lane, 1] = cf[0, i], cf[1, i]
            if want_path:
                tumor[lane, 0], toxicity[lane, 0] = cf[0, i], cf[1, i]
        for t in range(horizon):
            for i in range(size):
                half[i] = par[40, i]
            for j in range(10):
                for i in range(size):
                    a = (par[3 * j, i] * m[i] + par[3 * j + 1, i] * w[i]) + par[3 * j + 2, i]
                    half[i] = half[i] + par[30 + j, i] * tanh_scalar(a)
            for i in range(size):
                half[i] = 0.5 * (1.0 + tanh_scalar(0.5 * half[i]))  # the dose
            if want_cells:
                for i in range(size):
                    cells[start + i, t] = (_bin(m[i], bins[0], bins[1]) * x_bins
                                           + _bin(w[i], bins[2], bins[3])) * d_bins \
                        + _bin(half[i], bins[4], bins[4])
            for i in range(size):
                m[i], w[i] = _transition(cf, i, half[i], m[i], w[i])
            if want_path:
                for i in range(size):
                    dose[start + i, t] = half[i]
                    tumor[start + i, t + 1] = m[i]
                    toxicity[start + i, t + 1] = w[i]
            if want_peaks:
                for i in range(size):
                    peaks[start + i, 0] = _maximum(peaks[start + i, 0], m[i])
                    peaks[start + i, 1] = _maximum(peaks[start + i, 1], w[i])


class Patients(Protocol):
    """What a rollout reads of its patients (a :class:`~prefpolicy.core.sim.cancer.Simulator`)."""

    @property
    def horizon(self) -> int: ...

    @property
    def numerics(self) -> Numerics: ...

    def coefficients(self) -> np.ndarray: ...


class Bins(Protocol):
    """What a rollout reads of its cells (a :class:`~prefpolicy.core.sim.features.BinLayout`)."""

    @property
    def tumor_width(self) -> float: ...

    @property
    def tumor_bins(self) -> int: ...

    @property
    def toxicity_width(self) -> float: ...

    @property
    def toxicity_bins(self) -> int: ...

    @property
    def dose_bins(self) -> int: ...


class Rollout:
    """What one compiled rollout gives, lane by lane (policy-major, then patient): the
    trajectories' arrays (``tumor``, ``toxicity`` (lanes, H+1), ``dose`` (lanes, H)),
    the cells visited (``cells``, (lanes, H)), the peaks of M and W (``peaks``,
    (lanes, 2)); each None unless asked for."""

    def __init__(self, n_policies: int, n: int, horizon: int, path: bool, cells: bool,
                 peaks: bool) -> None:
        lanes = n_policies * n
        self.n_policies, self.n, self.horizon = n_policies, n, horizon
        self.tumor = np.empty((lanes, horizon + 1)) if path else None
        self.toxicity = np.empty((lanes, horizon + 1)) if path else None
        self.dose = np.empty((lanes, horizon)) if path else None
        self.cells = np.empty((lanes, horizon), dtype=np.int32) if cells else None
        self.peaks = np.empty((lanes, 2)) if peaks else None


def rollout(env: Patients, params: ArrayLike, *, path: bool = True, cells: Bins | None = None,
            peaks: bool = False, fast: bool = False) -> Rollout:
    """Roll MLP policies ``params`` (P, 41) out on ``env``'s patients.

    ``path`` asks for the trajectories (tumor, toxicity, dose), ``cells`` (a
    :class:`~prefpolicy.core.sim.features.BinLayout`) for the cell of every month,
    ``peaks`` for each lane's max of M and W over months 0 … H.  ``fast`` computes the
    MLP's tanh with :func:`prefpolicy.core.numerics.tanh.tanh` instead of numpy's (within a few
    ulp of it, not its bits: the ``rollout="fast"`` setting); an ``env`` with portable
    numerics always does, as its numpy rollout does
    (:mod:`~prefpolicy.core.numerics.arithmetic`)."""
    fast = fast or env.numerics.portable
    theta = np.ascontiguousarray(params, dtype=float)
    n_pol = len(theta)
    coef = env.coefficients()
    n, horizon = coef.shape[1], env.horizon
    out = Rollout(n_pol, n, horizon, path, cells is not None, peaks)
    if cells is not None:
        bins = np.array([1.0 / cells.tumor_width, cells.tumor_bins, 1.0 / cells.toxicity_width,
                         cells.toxicity_bins, float(cells.dose_bins)])
    else:
        bins = np.zeros(5)
    lanes = n_pol * n
    threads = THREADS if lanes >= _THREADED_LANES else 1
    # Equal blocks, a whole number of them per thread, each within BLOCK_LANES.
    count = threads * max(1, math.ceil(lanes / (BLOCK_LANES * threads)))
    per_block = max(1, math.ceil(n_pol / count))
    starts = list(range(0, n_pol, per_block))

    def run(block_starts: list[int]) -> None:
        for s in block_starts:
            if fast:
                # mypy does not count the three arrays the generator gives.
                _fused(theta, s, min(s + per_block, n_pol), coef, horizon, bins,  # type: ignore[call-arg]
                       *(_NONE_F if a is None else a for a in (out.tumor, out.toxicity,
                                                               out.dose)),
                       _NONE_I if out.cells is None else out.cells,
                       _NONE_F if out.peaks is None else out.peaks)
            else:
                _block(theta[s:s + per_block], coef, horizon, bins, out, s * n)

    if threads > 1 and len(starts) > 1:
        list(_pool().map(run, [starts[i::threads] for i in range(threads)]))
    else:
        run(starts)
    return out


def set_threads(count: int) -> None:
    """Share rollouts between ``count`` threads from now on in this process (1: none)."""
    global THREADS, _POOL
    count = max(1, int(count))
    if count != THREADS and _POOL is not None:
        _POOL.shutdown(wait=True)
        _POOL = None
    THREADS = count


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(THREADS, thread_name_prefix="prefpolicy-kernel")
    return _POOL


_NONE_I, _NONE_F = np.empty((0, 0), dtype=np.int32), np.empty((0, 0))


def _block(theta_rows: np.ndarray, coef: np.ndarray, horizon: int, bins: np.ndarray,
           out: Rollout, first: int) -> None:
    """Lanes ``first`` … of ``out``: the policies ``theta_rows`` on every patient, a
    month at a time with numpy's tanh (native numerics; :func:`_fused` otherwise)."""
    n = coef.shape[1]
    theta = np.ascontiguousarray(theta_rows.T)  # (41, policies): one row per weight
    n_pol = theta.shape[1]
    lanes = n_pol * n
    m, w = np.empty(lanes), np.empty(lanes)
    act, half = np.empty((10, lanes)), np.empty(lanes)
    path = out.tumor is not None
    tumor = np.empty((horizon + 1, lanes)) if path else _NONE_F
    toxicity = np.empty((horizon + 1, lanes)) if path else _NONE_F
    dose = np.empty((horizon, lanes)) if path else _NONE_F
    cells = np.empty((horizon, lanes), dtype=np.int32) if out.cells is not None else _NONE_I
    peaks = np.empty((2, lanes)) if out.peaks is not None else _NONE_F
    _start(coef, n, n_pol, m, w, peaks, tumor, toxicity)
    for t in range(horizon):
        _hidden(theta, n, m, w, act)
        np.tanh(act, out=act)
        _output(theta, n, act, half)
        np.tanh(half, out=half)
        _month(coef, n, half, m, w, t, bins, cells, peaks, tumor, toxicity, dose)
    rows = slice(first, first + lanes)
    for name, part in (("tumor", tumor), ("toxicity", toxicity), ("dose", dose),
                       ("cells", cells), ("peaks", peaks)):
        whole = getattr(out, name)
        if whole is not None:
            whole[rows] = part.T


@numba.njit(nogil=True, cache=True)
def _visit_sums(cells: np.ndarray, n: int, first: int, stop: int, coef: np.ndarray,
                basis: np.ndarray, reference: np.ndarray, total: np.ndarray, z: np.ndarray,
                cross: np.ndarray, same: np.ndarray, count: np.ndarray) -> None:
    """Policies [first, stop): the sums over their patient-months' cells (patient by
    patient, month by month, the order of the numpy loop) of coef, basis rows and
    reference, and Σ (months per cell)²; ``count`` is scratch of n_features zeros."""
    horizon = cells.shape[1]
    r = basis.shape[1]
    for p in range(first, stop):
        acc, ref_acc = 0.0, 0.0
        for j in range(r):
            z[p, j] = 0.0
        for k in range(n):
            lane = p * n + k
            for t in range(horizon):
                c = cells[lane, t]
                acc += coef[c]
                ref_acc += reference[c]
                for j in range(r):
                    z[p, j] += basis[c, j]
                count[c] += 1
        total[p], cross[p] = acc, ref_acc
        pairs = 0
        for k in range(n):
            lane = p * n + k
            for t in range(horizon):
                c = cells[lane, t]
                pairs += count[c] * count[c]
                count[c] = 0
        same[p] = pairs


def visit_sums(cells: np.ndarray, n: int, coef: ArrayLike, basis: ArrayLike,
               reference: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :meth:`~prefpolicy.core.model.bayes.BradleyTerryRanker.visit_difference_moments`
    sums over each policy's patient-months, from a rollout's ``cells`` (lanes, H) of
    policies on ``n`` patients each: (Σ coef, Σ basis rows, Σ reference, Σ counts²),
    the same bits as its numpy loop."""
    n_pol = len(cells) // n
    coef = np.ascontiguousarray(coef, dtype=float)
    basis = np.ascontiguousarray(basis, dtype=float)
    reference = np.ascontiguousarray(reference, dtype=float)
    total, cross = np.empty(n_pol), np.empty(n_pol)
    z = np.empty((n_pol, basis.shape[1]))
    same = np.empty(n_pol, dtype=np.int64)
    threads = THREADS if len(cells) >= _THREADED_LANES else 1
    edges = np.linspace(0, n_pol, threads + 1).astype(int)

    def run(i: int) -> None:
        count = np.zeros(len(coef), dtype=np.int64)
        _visit_sums(cells, n, edges[i], edges[i + 1], coef, basis, reference, total, z,
                    cross, same, count)

    if threads > 1:
        list(_pool().map(run, range(threads)))
    else:
        run(0)
    return total, z, cross, same


@numba.njit(nogil=True, cache=True, error_model="numpy")
def _visit_moments(first: int, stop: int, total: np.ndarray, z: np.ndarray, cross: np.ndarray,
                   same: np.ndarray, h: int, ref_coef: float, ref_basis: np.ndarray,
                   ref_ref: float, cov: np.ndarray, prior2: float, mean: np.ndarray,
                   std: np.ndarray) -> None:
    """Rows [first, stop) of :meth:`~prefpolicy.core.model.bayes.BradleyTerryRanker.visit_moments`
    in portable numerics, row by row: each operation of its numpy form in its order
    (every sum of products in increasing k from the first product, as
    :mod:`~prefpolicy.core.numerics.linalg`'s), so the same bits without its (policies × rank)
    temporaries."""
    r = z.shape[1]
    hh = float(h * h)
    zr, zc = np.empty(r), np.empty(r)
    for p in range(first, stop):
        mean[p] = total[p] / h - ref_coef
        for j in range(r):
            zr[j] = z[p, j] / h - ref_basis[j]
        norm2 = (float(same[p]) / hh - 2.0 * cross[p] / h) + ref_ref
        zz = zr[0] * zr[0]
        for j in range(1, r):
            zz += zr[j] * zr[j]
        outside = norm2 - zz
        if outside < 1e-12:
            outside = 0.0
        # (z·cov)[j] summed in increasing k from the first product, a row of cov a pass.
        for j in range(r):
            zc[j] = zr[0] * cov[0, j]
        for k in range(1, r):
            zk = zr[k]
            for j in range(r):
                zc[j] += zk * cov[k, j]
        inside = zc[0] * zr[0]
        for j in range(1, r):
            inside += zc[j] * zr[j]
        var = prior2 * outside + _maximum(inside, 0.0)
        std[p] = math.sqrt(var)


def visit_moments(sums: tuple[np.ndarray, ...], h: int, ref_coef: float, ref_basis: ArrayLike,
                  ref_ref: float, cov: ArrayLike,
                  prior2: float) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`~prefpolicy.core.model.bayes.BradleyTerryRanker.visit_moments` from the sums of
    :func:`visit_sums` and the reference's products with the posterior (``ref_coef``,
    ``ref_basis``, ``ref_ref``, the posterior's ``cov`` over its span and ``prior2`` = s²),
    in portable numerics: (mean, std), its bits."""
    total, z, cross, same = sums
    z = np.ascontiguousarray(z, dtype=float)
    n_pol = len(total)
    mean, std = np.empty(n_pol), np.empty(n_pol)
    args = (np.ascontiguousarray(total, dtype=float), z,
            np.ascontiguousarray(cross, dtype=float), np.ascontiguousarray(same), int(h),
            float(ref_coef), np.ascontiguousarray(ref_basis, dtype=float), float(ref_ref),
            np.ascontiguousarray(cov, dtype=float), float(prior2), mean, std)
    threads = THREADS if n_pol >= _THREADED_LANES else 1
    edges = np.linspace(0, n_pol, threads + 1).astype(int)
    if threads > 1:
        list(_pool().map(lambda i: _visit_moments(edges[i], edges[i + 1], *args),
                         range(threads)))
    else:
        _visit_moments(0, n_pol, *args)
    return mean, std


@numba.njit(nogil=True, cache=True)
def _close_to_any(tumor: np.ndarray, toxicity: np.ndarray, known_tumor: np.ndarray,
                  known_toxicity: np.ndarray, tolerance: float, out: np.ndarray) -> None:
    for p in range(tumor.shape[0]):
        close = False
        for q in range(known_tumor.shape[0]):
            if abs(tumor[p] - known_tumor[q]) <= tolerance \
                    and abs(toxicity[p] - known_toxicity[q]) <= tolerance:
                close = True
                break
        out[p] = close


def close_to_any(peaks: tuple[np.ndarray, np.ndarray] | np.ndarray,
                 known: tuple[np.ndarray, np.ndarray] | np.ndarray, tolerance: float) -> np.ndarray:
    """``peaks_close(peaks, known, tolerance).any(axis=1)``
    (:func:`~prefpolicy.core.answers.sameness.peaks_close`) without the matrix: whether each
    (peak tumor, peak toxicity) of ``peaks`` is within ``tolerance`` of one of ``known``."""
    (tumor, toxicity), (known_tumor, known_toxicity) = peaks, known
    out = np.empty(len(tumor), dtype=bool)

    def column(a: ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=float)

    _close_to_any(column(tumor), column(toxicity), column(known_tumor),
                  column(known_toxicity), float(tolerance), out)
    return out


def warm() -> float:
    """Compile every pass and the portable numerics (or load them from numba's cache on
    disk) with a small rollout; the seconds it took. ``make run``, ``make test`` and the
    image call it once."""
    import time
    from types import SimpleNamespace

    from ..numerics.arithmetic import NATIVE
    from ..numerics.arithmetic import warm as warm_numerics
    from ..numerics.normal import MIN_VALUES, standard_normal

    start = time.perf_counter()
    # Any patient and bins compile the same code (the simulator imports this module).
    patient = SimpleNamespace(horizon=12, coefficients=lambda: np.ones((8, 1)), numerics=NATIVE)
    bins = SimpleNamespace(tumor_width=1.0, tumor_bins=7, toxicity_width=1.0, toxicity_bins=7,
                           dose_bins=10)
    run = rollout(patient, np.zeros((2, 41)), cells=bins, peaks=True)
    rollout(patient, np.zeros((2, 41)), path=False, cells=bins, peaks=True, fast=True)
    assert run.cells is not None and run.peaks is not None
    sums = visit_sums(run.cells, 1, np.zeros(490), np.zeros((490, 1)), np.zeros(490))
    visit_moments(sums, 12, 0.0, np.zeros(1), 0.0, np.eye(1), 1.0)
    close_to_any(run.peaks.T, run.peaks.T, 0.1)
    standard_normal(np.random.default_rng(0), (MIN_VALUES, 1), scale=np.ones(MIN_VALUES),
                    shift=np.zeros(1))
    warm_numerics()
    return time.perf_counter() - start


def main() -> None:
    """``python -c "from prefpolicy.core.sim.compiled import main; main()"``: what ``make run``,
    ``make test`` and the image run after the install."""
    print(f"the compiled rollout is ready ({warm():.1f} s)")
