"""A vectorised tanh for the compiled rollout's ``rollout="fast"`` setting.

numpy's float64 tanh is a table-driven polynomial whose speed depends on the processor
it dispatches to; where it cannot use 512-bit vectors it costs about 14 ns a value,
and the eleven tanh of a policy-month are then nearly all of the rollout.  This one is
written so that the compiler vectorises it on any x86-64 or ARM processor:

    tanh(|x|) = −e / (e + 2),  e = expm1(−2|x|),

with expm1(y) = 2^k · expm1(r) + (2^k − 1) for y = k·ln 2 + r, |r| ≤ ln 2 / 2 (k read
from the bits of a rounding shift, 2^k built from its exponent bits), expm1(r) its
Taylor polynomial to r¹⁴ (truncation below 10⁻¹⁷), |x| capped at 20 (tanh is 1 in
double precision from 19.1 on) and the sign put back.  No fused multiply-add and no
reassociation, so it gives the same bits on every machine.  Measured against numpy's on
10⁶ values and on the edges (tests/core/numerics/test_tanh.py): within :data:`MAX_ULPS` units in
the last place, within :data:`MAX_ABS` absolutely; 0, −0, ±inf and NaN as numpy.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .portable import bits_float as _from_bits
from .portable import float_bits as _bits

# The largest differences from np.tanh the tests allow (measured: 3 ulp, 3.3e-16).
MAX_ULPS = 4
MAX_ABS = 4.5e-16

_SHIFT = 6755399441055744.0  # 1.5 · 2⁵²: y/ln 2 + _SHIFT rounds to an integer k
_SHIFT_BITS = int(np.array(_SHIFT).view(np.int64))
_LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts (fdlibm's): k·_LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_CAP = 20.0


# 1/n! for n = 14 … 2, Horner's order (0·r + c14 = c14 exactly).
_C = tuple(1.0 / math.factorial(n) for n in range(14, 1, -1))


@numba.njit(nogil=True, cache=True, error_model="numpy", inline="always")
def tanh_scalar(v: float) -> float:
    """tanh of one float64 (the compiled rollout's fused months call it lane by lane;
    numba puts it into its callers, so their loops vectorise)."""
    a = abs(v)
    a = _CAP if a > _CAP else a  # NaN stays NaN
    y = -2.0 * a
    shifted = y * _INV_LN2 + _SHIFT
    k = shifted - _SHIFT
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = 0.0
    for c in _C:  # Horner: ((c14·r + c13)·r + …)·r + c2
        p = p * r + c
    e = r + (r * r) * p  # expm1(r)
    scale = _from_bits((_bits(shifted) - _SHIFT_BITS + 1023) << 52)  # 2^k, k ∈ [−58, 0]
    em = scale * e + (scale - 1.0)  # expm1(−2|x|)
    return math.copysign(-em / (em + 2.0), v)


@numba.njit(nogil=True, cache=True, error_model="numpy")
def tanh(values: np.ndarray) -> None:
    """tanh of a contiguous 1-D float64 array, in place."""
    for i in range(values.shape[0]):
        values[i] = tanh_scalar(values[i])
