"""Elementwise float64 functions that give the same bits on every processor.

numpy dispatches its float64 ``exp`` and ``log`` to loops written for the processor's
vector instructions (512-bit, 256-bit or none), and each loop rounds some values
differently in the last bit; scipy's ``ndtr`` and ``expit`` call the C library's ``exp``,
which differs between libraries.  The functions here are written in plain IEEE-754
double arithmetic — no fused multiply-add (numba contracts only with ``fastmath``), no
reassociation, no call to the C library — so they give the same bits on every x86-64
and ARM machine, whatever the width the compiler vectorises them to:

``exp``
    fdlibm's method (e_exp.c): x = k·ln 2 + r with |r| ≤ ln 2 / 2 (k read from the bits
    of a rounding shift, k·ln 2 in two parts so that k·hi is exact), exp(r) by fdlibm's
    rational form 1 + r + r·c / (2 − c), c = r − r²·P(r²) with P of degree 4, and 2^k
    applied as two factors built from exponent bits, so that the result rounds once,
    into the subnormals too.  x is clamped to [−746, 710] first: above 709.78 the result
    overflows to inf, below −745.13 it rounds to 0; NaN stays NaN.
``log``, ``log1p``
    fdlibm's method (e_log.c, s_log1p.c): x = 2^k · (1 + f) with √2/2 ≤ 1 + f < √2
    (subnormals scaled by 2⁵⁴ first), log(1 + f) = f − (f²/2 − s·(f²/2 + R(s²))) with
    s = f / (2 + f) and fdlibm's degree-14 polynomial R, plus k·ln 2 in two parts.
    log1p reduces u = 1 + x the same way and adds the rounding error of u, (1 + x − u)/u;
    where u is within √2 of 1 it uses f = x itself.  log(0) = −inf, log(x < 0) = NaN,
    log1p(−1) = −inf, log1p(x < −1) = NaN, inf and NaN as numpy.
``ndtr``
    Cephes' ndtr as scipy runs it (xsf/cephes/ndtr.h): for |x|/√2 < 1,
    ½ + ½·erf(x/√2) with erf's rational approximation in x²; beyond, ½·erfc(|x|/√2),
    erfc(z) = exp(−z²)·P(z)/Q(z) with Cephes' coefficients for z < 8 and for z ≥ 8,
    0 once z² > 709.78, and 1 − that for x > 0; exp is this module's.
``normal_pdf``
    exp(−x²/2) / √(2π), in that order (as ``core/model/bayes.py`` computes it).
``logaddexp0``
    log(1 + eˣ) as ``np.logaddexp(0, x)``: max(x, 0) + log1p(exp(−|x|)).
``expit``
    1 / (1 + exp(−x)), scipy's formula.

Each comes as a scalar function for other compiled code (``exp_scalar`` …), a loop over
a contiguous 1-D float64 array into an output array, which may be the input
(``exp_array(values, out)`` …), and a function of any array that returns a new one
(``exp`` …).  The loop and the scalar give the same bits, and a value the same bits
alone or inside an array (tests/core/numerics/test_portable.py, which also runs them in
processes with numpy's and numba's vector instructions restricted and compares hashes).

Measured against numpy / scipy on 10⁶ values over each function's range (exp into the
subnormals and up to overflow, log on subnormals, near 1 and up to 1.8e308) and on the
edges (tests/core/numerics/test_portable.py), with numpy's AVX-512, AVX2 and baseline loops
alike, within :data:`MAX_ULPS` units in the last place: exp, log and log1p 1 ulp (they
differ from numpy's in 9%, 2% and 2% of the values), normal_pdf and logaddexp0 2, ndtr
and expit 4 (scipy computes the same formulas on the C library's exp, which differs from
this one by 1 ulp, and the sums and quotients after it round the difference up to 4 ulp
of the result: 1 + e⁻ˣ near 2⁵³ for expit, exp(−z²)·P/Q for ndtr).  0, −0, ±inf, NaN,
overflow and underflow come out exactly as theirs.  A NaN comes back as the NaN given (log of a
negative number: the constant quiet NaN on every machine).

Speed on 10⁶ values of a typical range, ns a value (the median of 3 processes × 15 runs
on the 2-core development machine, under a load of about 11; the portable functions
compiled for its AVX-512, numpy's with its AVX-512 loops and with them disabled,
``NPY_DISABLE_CPU_FEATURES=X86_V4``, as on a processor without 512-bit vectors):

==========  ========  ===========  =====================
function    portable  numpy/scipy  numpy's AVX2 loops
==========  ========  ===========  =====================
exp         0.95      2.8          11.8
log         1.03      1.2          8.9
log1p       1.16      1.4          26.0
ndtr        4.8       45.7         42.8
normal_pdf  1.14      6.3          17.0
logaddexp0  7.9       43.1         55.5
expit       1.13      11.6         15.3
==========  ========  ===========  =====================

(scipy's ndtr and expit and ``np.logaddexp`` call the C library, whatever numpy's loops:
their two columns differ by the machine's noise only.)
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

import numba
import numpy as np
from llvmlite import ir
from numba import types as nbtypes
from numba.extending import intrinsic
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from numba.core.dispatcher import Dispatcher

    _Function = TypeVar("_Function", bound=Callable[..., object])

__all__ = ["MAX_ULPS", "bits_float", "float_bits",
           "exp", "exp_array", "exp_scalar", "log", "log_array", "log_scalar",
           "log1p", "log1p_array", "log1p_scalar", "ndtr", "ndtr_array", "ndtr_scalar",
           "normal_pdf", "normal_pdf_array", "normal_pdf_scalar",
           "logaddexp0", "logaddexp0_array", "logaddexp0_scalar",
           "expit", "expit_array", "expit_scalar"]

# The largest differences from numpy's / scipy's results the tests allow, in units in the
# last place of the reference (measured: see the module's docstring).
MAX_ULPS = {"exp": 1, "log": 1, "log1p": 1, "ndtr": 4, "normal_pdf": 2, "logaddexp0": 2,
            "expit": 4}

_jit = numba.njit(nogil=True, cache=True, error_model="numpy")


def _scalar(summary: str, returns: str,
            inline: bool = False) -> Callable[[_Function], Dispatcher[_Function]]:
    """Compile a function of one float64, with its docstring (the same parameter for all).

    ``inline`` has numba put it into its callers before LLVM sees their loops: LLVM does
    not inline the large ones (ndtr, logaddexp0) itself, and the loops would then take one
    value at a time.
    """
    def compile_(function: _Function) -> Dispatcher[_Function]:
        function.__doc__ = f"""{summary}

    Parameters
    ----------
    x : float
        Any float64, NaN and ±inf included.

    Returns
    -------
    float
        {returns}
    """
        return numba.njit(nogil=True, cache=True, error_model="numpy",
                          inline="always" if inline else "never")(function)
    return compile_


_INF = math.inf
_NAN = math.nan


if TYPE_CHECKING:
    # What compiled code calls them with (numba's stubs give an intrinsic the parameters of
    # its definition, the typing context among them, and a call that never returns).
    def float_bits(x: float) -> int:
        """The bits of a float64 as an int64, in compiled code (a bit cast, vectorised)."""

    def bits_float(x: int) -> float:
        """The float64 of an int64's bits, in compiled code (the inverse of :func:`float_bits`)."""
else:
    @intrinsic
    def float_bits(typingctx, x):
        """The bits of a float64 as an int64, in compiled code (a bit cast, vectorised)."""
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], ir.IntType(64))
        return nbtypes.int64(nbtypes.float64), codegen


    @intrinsic
    def bits_float(typingctx, x):
        """The float64 of an int64's bits, in compiled code (the inverse of :func:`float_bits`)."""
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], ir.DoubleType())
        return nbtypes.float64(nbtypes.int64), codegen


# fdlibm's ln 2 in two parts (k·_LN2_HI is exact for |k| < 2¹¹), and the rounding shift.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_SHIFT = 6755399441055744.0  # 1.5 · 2⁵²: y/ln 2 + _SHIFT rounds to an integer k
_SHIFT_BITS = int(np.array(_SHIFT).view(np.int64))

# exp (fdlibm's e_exp.c): the rational form's coefficients, and where the clamp lies.
_EXP_P = (4.13813679705723846039e-08, -1.65339022054652515390e-06, 6.61375632143793436117e-05,
          -2.77777777770155933842e-03, 1.66666666666666019037e-01)
_EXP_MAX = 710.0   # exp overflows from 709.782712893384
_EXP_MIN = -746.0  # and rounds to 0 below −745.1332191019412

# log (fdlibm's e_log.c): R(z) = z·(Lg1 + z·(Lg2 + … + z·Lg7)), even and odd terms apart.
_LG = (6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01,
       2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01,
       1.479819860511658591e-01)
_TWO54 = 18014398509481984.0
_MIN_NORMAL = 2.2250738585072014e-308
_FRACTION = (1 << 52) - 1
_SQRT2_ROUND = 0x95F64 << 32  # carries into the exponent bit from 1 + f ≥ √2 (fdlibm's)
_ONE_BITS = 0x3FF << 52

# ndtr (Cephes via scipy's xsf/cephes/ndtr.h), highest degree first; the Q, S, U have a
# leading 1 that Cephes' p1evl leaves out.
_NDTR_P = (2.46196981473530512524e-10, 5.64189564831068821977e-1, 7.46321056442269912687e0,
           4.86371970985681366614e1, 1.96520832956077098242e2, 5.26445194995477358631e2,
           9.34528527171957607540e2, 1.02755188689515710272e3, 5.57535335369399327526e2)
_NDTR_Q = (1.0, 1.32281951154744992508e1, 8.67072140885989742329e1,
           3.54937778887819891062e2, 9.75708501743205489753e2, 1.82390916687909736289e3,
           2.24633760818710981792e3, 1.65666309194161350182e3, 5.57535340817727675546e2)
_NDTR_R = (5.64189583547755073984e-1, 1.27536670759978104416e0, 5.01905042251180477414e0,
           6.16021097993053585195e0, 7.40974269950448939160e0, 2.97886665372100240670e0)
_NDTR_S = (1.0, 2.26052863220117276590e0, 9.39603524938001434673e0,
           1.20489539808096656605e1, 1.70814450747565897222e1, 9.60896809063285878198e0,
           3.36907645100081516050e0)
_NDTR_T = (9.60497373987051638749e0, 9.00260197203842689217e1, 2.23200534594684319226e3,
           7.00332514112805075473e3, 5.55923013010394962768e4)
_NDTR_U = (1.0, 3.35617141647503099647e1, 5.21357949780152679795e2,
           4.59432382970980127987e3, 2.26290000613890934246e4, 4.92673942608635921086e4)
_SQRT1_2 = 0.70710678118654752440
_MAXLOG = 7.09782712893383996843e2
_SQRT_2PI = math.sqrt(2.0 * math.pi)


@_jit
def _horner(x: float, coefficients: tuple[float, ...]) -> float:
    """Σ cᵢ·x^(n−i) by Horner's rule, highest degree first (x finite: 0·x + c₀ = c₀)."""
    p = 0.0
    for c in coefficients:
        p = p * x + c
    return p


@_scalar("eˣ of one float64, the same bits on every machine.",
         "eˣ within 1 ulp; inf from 709.78 on, subnormal from −708.40, 0 below −745.13.")
def exp_scalar(x: float) -> float:
    a = _EXP_MAX if x > _EXP_MAX else x  # NaN stays NaN
    a = _EXP_MIN if a < _EXP_MIN else a
    shifted = a * _INV_LN2 + _SHIFT
    k = shifted - _SHIFT
    hi = a - k * _LN2_HI  # exact: k·_LN2_HI has at most 43 significant bits
    lo = k * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * _horner(t, _EXP_P)
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)  # e^r, fdlibm's order
    n = float_bits(shifted) - _SHIFT_BITS  # k ∈ [−1076, 1024]
    half = n >> 1
    # 2^k as 2^half · 2^(k − half), both normal: y·2^half is exact, the second rounds.
    return (y * bits_float((half + 1023) << 52)) * bits_float((n - half + 1023) << 52)


@_jit
def _split(x: float) -> tuple[int, float]:
    """(k, f) with x = 2^k · (1 + f), √2/2 ≤ 1 + f < √2, for a positive normal x."""
    bits = float_bits(x)
    fraction = bits & _FRACTION
    over = (fraction + _SQRT2_ROUND) & (1 << 52)  # 1 + f ≥ √2: halve it, k + 1
    k = (bits >> 52) - 1023 + (over >> 52)
    return k, bits_float(fraction | (over ^ _ONE_BITS)) - 1.0


@_jit
def _log_reduced(k: int, f: float, c: float) -> float:
    """k·ln 2 + log(1 + f) + c for |c| ≪ f, fdlibm's order (e_log.c, s_log1p.c)."""
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    even = w * (_LG[1] + w * (_LG[3] + w * _LG[5]))
    odd = z * (_LG[0] + w * (_LG[2] + w * (_LG[4] + w * _LG[6])))
    dk = float(k)
    return dk * _LN2_HI - ((hfsq - (s * (hfsq + (odd + even)) + (dk * _LN2_LO + c))) - f)


@_scalar("The natural logarithm of one float64, the same bits on every machine.",
         "log(x) within 1 ulp; −inf at ±0, NaN below 0 and at NaN, inf at inf.")
def log_scalar(x: float) -> float:
    sub = x < _MIN_NORMAL
    k, f = _split(x * _TWO54 if sub else x)
    y = _log_reduced(k - 54 if sub else k, f, 0.0)
    y = x + x if not x < _INF else y  # inf, NaN
    y = -_INF if x == 0.0 else y
    return _NAN if x < 0.0 else y


@_scalar("log(1 + x) of one float64, accurate for small x, the same bits on every machine.",
         "log1p(x) within 1 ulp; x itself at ±0 and tiny x, −inf at −1, NaN below −1\n"
         "        and at NaN, inf at inf.")
def log1p_scalar(x: float) -> float:
    u = 1.0 + x
    k, f = _split(u)
    # The rounding error of u relative to u (exact sums: fdlibm's s_log1p.c).
    c = ((1.0 - (u - x)) if u >= 2.0 else (x - (u - 1.0))) / u
    near = k == 0  # u within √2 of 1: f = x exactly and no correction
    y = _log_reduced(k, x if near else f, 0.0 if near else c)
    y = x + x if not x < _INF else y  # inf, NaN
    y = x if x == 0.0 else y  # −0 stays −0
    y = -_INF if x == -1.0 else y
    return _NAN if x < -1.0 else y


@_scalar("The standard normal distribution function of one float64, as scipy computes it.",
         "P(Z ≤ x) for Z ~ N(0, 1): Cephes' ndtr (scipy's) on this module's exp, within\n"
         "        4 ulp of scipy's; 0 below −37.68, 1 from 8.293 on, NaN at NaN.", inline=True)
def ndtr_scalar(x: float) -> float:
    t = x * _SQRT1_2
    z = abs(t)
    zz = z * z
    # erf(t) for |t| < 1 (odd: t·P(t²)/Q(t²) needs no branch on the sign).
    small = 0.5 + 0.5 * (t * _horner(zz, _NDTR_T) / _horner(zz, _NDTR_U))
    # erfc(z) for z ≥ 1: exp(−z²)·P(z)/Q(z), 0 once z² exceeds MAXLOG (Cephes' underflow).
    near = z < 8.0
    p = _horner(z, _NDTR_P) if near else _horner(z, _NDTR_R)
    q = _horner(z, _NDTR_Q) if near else _horner(z, _NDTR_S)
    tail = 0.0 if -zz < -_MAXLOG else (exp_scalar(-zz) * p) / q
    tail = 0.5 * tail
    tail = 1.0 - tail if t > 0.0 else tail
    return small if z < 1.0 else tail


@_scalar("The standard normal density exp(−x²/2) / √(2π) of one float64.",
         "The density, computed in that order on this module's exp; 0 at ±inf.")
def normal_pdf_scalar(x: float) -> float:
    return exp_scalar(-0.5 * x * x) / _SQRT_2PI


@_scalar("log(1 + eˣ) of one float64, without overflow, as ``np.logaddexp(0, x)``.",
         "max(x, 0) + log1p(exp(−|x|)); ln 2 at 0, x at inf, 0 at −inf, NaN at NaN.",
         inline=True)
def logaddexp0_scalar(x: float) -> float:
    return (x if x > 0.0 else 0.0) + log1p_scalar(exp_scalar(-abs(x)))


@_scalar("The logistic function 1 / (1 + e⁻ˣ) of one float64, scipy's formula.",
         "expit(x) on this module's exp; 0 below −709.78 (e⁻ˣ overflows), NaN at NaN.")
def expit_scalar(x: float) -> float:
    return 1.0 / (1.0 + exp_scalar(-x))


def _loop(values: np.ndarray, out: np.ndarray) -> None:
    for i in range(values.shape[0]):
        # _scalar is the scalar function here: _forms compiles this code with it as a global.
        out[i] = _scalar(values[i])  # type: ignore[call-arg]


def _forms(scalar: Dispatcher[Callable[[float], float]], name: str, numpy_name: str,
           ) -> tuple[Dispatcher[Callable[[np.ndarray, np.ndarray], None]],
                      Callable[[ArrayLike], np.ndarray]]:
    """The loop over a contiguous 1-D array and the function of any array of ``scalar``.

    The loop is :func:`_loop`'s code with ``_scalar`` a global naming ``scalar``, under a
    name of its own: numba caches a function on disk only if what it calls is a global
    (a closure over a compiled function is compiled again in every process), and it
    keeps one cache file per name.
    """
    code = types.FunctionType(_loop.__code__, {**globals(), "_scalar": scalar}, f"{name}_array")
    code.__qualname__ = code.__name__
    code.__doc__ = f"""{name} of a contiguous 1-D float64 array, into ``out``.

    Parameters
    ----------
    values : numpy.ndarray
        Contiguous, 1-D, float64.
    out : numpy.ndarray
        Of the same shape and type; may be ``values`` itself (in place).
    """
    loop: Dispatcher[Callable[[np.ndarray, np.ndarray], None]] = _jit(code)

    def apply(x: ArrayLike) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        flat = np.ravel(a)  # contiguous: a view of a contiguous a, else a copy
        out = np.empty_like(flat)
        loop(flat, out)
        return out.reshape(a.shape)

    apply.__name__ = apply.__qualname__ = name
    apply.__module__ = __name__
    apply.__doc__ = f"""{name} of every element, the same bits on every machine.

    A replacement for ``{numpy_name}`` (see the module's docstring for the method and
    the accuracy).

    Parameters
    ----------
    x : array_like
        Values of any shape, converted to float64.

    Returns
    -------
    numpy.ndarray
        A new float64 array of x's shape (0-dimensional for a scalar).
    """
    return loop, apply


exp_array, exp = _forms(exp_scalar, "exp", "np.exp(x)")
log_array, log = _forms(log_scalar, "log", "np.log(x)")
log1p_array, log1p = _forms(log1p_scalar, "log1p", "np.log1p(x)")
ndtr_array, ndtr = _forms(ndtr_scalar, "ndtr", "scipy.special.ndtr(x)")
normal_pdf_array, normal_pdf = _forms(normal_pdf_scalar, "normal_pdf",
                                      "np.exp(-0.5 * x * x) / math.sqrt(2 * math.pi)")
logaddexp0_array, logaddexp0 = _forms(logaddexp0_scalar, "logaddexp0", "np.logaddexp(0.0, x)")
expit_array, expit = _forms(expit_scalar, "expit", "scipy.special.expit(x)")
