"""The arithmetic a run computes with: ``LearnerConfig.numerics``.

``native``
    numpy's, scipy's and the BLAS's functions, as every session stored before the
    setting computed.  Their last bits depend on the machine: numpy runs its float64
    exp, log and tanh in other vector loops on a processor with AVX-512 than on one
    with AVX2 or none, and they round differently; OpenBLAS sums a product in an order
    that depends on its kernel and its threads.  Such a session replays bit for bit on
    the kind of machine it was recorded on.
``portable``
    The same bits on every machine: the elementwise functions of
    :mod:`~prefpolicy.core.numerics.portable` and :mod:`~prefpolicy.core.numerics.tanh`,
    within a few units
    in the last place of numpy's, and the linear algebra of
    :mod:`~prefpolicy.core.numerics.linalg` (plain IEEE-754 double arithmetic, no fused
    multiply-add, no reassociation, fixed orders, compiled for any processor; no BLAS or
    LAPACK); powers by squaring.  What every new run and session computes with.

A :class:`Numerics` is the set of functions one run calls; :func:`numerics` names one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike
from scipy import special
from scipy.linalg import lapack

from . import linalg, portable
from .tanh import tanh as _tanh_in_place

__all__ = ["NUMERICS", "Numerics", "NATIVE", "PORTABLE", "numerics", "warm"]

NUMERICS = ("portable", "native")


def _portable_tanh(x: ArrayLike) -> np.ndarray:
    """tanh of every element (:mod:`~prefpolicy.core.numerics.tanh`), a new array of x's shape."""
    out = np.array(x, dtype=np.float64, order="C")
    _tanh_in_place(out.reshape(-1))
    return out


def _native_logaddexp0(x: ArrayLike) -> np.ndarray:
    return cast(np.ndarray, np.logaddexp(0.0, x))


@dataclass(frozen=True)
class Numerics:
    """The functions of one kind of numerics.

    The elementwise ones take an array and give a new one of its shape; ``scalar_exp`` and
    ``scalar_log``
    take and give a float (the C library's ``math.exp`` and ``math.log`` natively); the
    linear algebra is numpy's (``a @ b``, ``np.linalg``'s) natively.
    """

    name: str
    exp: Callable[..., Any]
    log: Callable[..., Any]
    tanh: Callable[..., Any]
    ndtr: Callable[..., Any]
    expit: Callable[..., Any]
    logaddexp0: Callable[..., Any]  # log(1 + eˣ), as np.logaddexp(0, x)
    scalar_exp: Callable[..., Any]
    scalar_log: Callable[..., Any]
    scalar_power: Callable[..., Any]  # x ** n of a float and an integer n ≥ 0
    matmul: Callable[..., Any]  # a @ b
    rowdots: Callable[..., Any]  # np.einsum("ij,ij->i", a, b)
    norm: Callable[..., Any]  # the 2-norm of a vector
    eigh: Callable[..., Any]
    svd: Callable[..., Any]  # thin: full_matrices=False
    solve: Callable[..., Any]
    inv: Callable[..., Any]
    cholesky: Callable[..., Any]  # lower, as np.linalg.cholesky
    cho_factor: Callable[..., Any]  # upper, as scipy.linalg.cho_factor(a)[0]
    cho_solve: Callable[..., Any]  # of that factor, as scipy.linalg.cho_solve((c, False), b)

    @property
    def portable(self) -> bool:
        """Whether the bits are the same on every machine."""
        return self.name == "portable"


def _native_power(x: float, n: int) -> float:
    return x ** n


def _portable_power(x: float, n: int) -> float:
    """x ** n by squaring: a product of n's binary digits' squares of x, in that order
    (the C library's ``pow``, which ``**`` calls, has a fused multiply-add variant)."""
    result, square = 1.0, float(x)
    while n:
        if n & 1:
            result *= square
        n >>= 1
        if n:
            square *= square
    return result


def _native_rowdots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return cast(np.ndarray, np.einsum("ij,ij->i", a, b))


def _lapack_cho_factor(H: np.ndarray) -> np.ndarray:
    """scipy.linalg.cho_factor(H, check_finite=False)[0], called straight.

    The same LAPACK calls with the same arguments, so the same bits, without
    scipy's checks and batch wrappers, which cost more than a small solve.
    """
    c, info = lapack.dpotrf(H, lower=0, clean=0, overwrite_a=0)
    if info > 0:
        raise np.linalg.LinAlgError(
            f"{info}-th leading minor of the array is not positive definite")
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of potrf")
    return cast(np.ndarray, c)


def _lapack_cho_solve(c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """scipy.linalg.cho_solve((c, False), b, check_finite=False), called straight."""
    x, info = lapack.dpotrs(c, b, lower=0, overwrite_b=0)
    if info != 0:
        raise ValueError(f"illegal value in argument {-info} of potrs")
    return cast(np.ndarray, x)


def _portable_norm(x: ArrayLike) -> float:
    """‖x‖ of a vector: the square root of x·x, its products summed in order."""
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    return math.sqrt(linalg.matmul(x, x))


def _portable_lower_cholesky(a: np.ndarray) -> np.ndarray:
    return cast(np.ndarray, linalg.cholesky(a, lower=True))


def _thin_svd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    return u, s, vt


NATIVE = Numerics("native", exp=np.exp, log=np.log, tanh=np.tanh, ndtr=special.ndtr,
                  expit=special.expit, logaddexp0=_native_logaddexp0,
                  scalar_exp=math.exp, scalar_log=math.log, scalar_power=_native_power,
                  matmul=np.matmul, rowdots=_native_rowdots,
                  norm=np.linalg.norm, eigh=np.linalg.eigh, svd=_thin_svd,
                  solve=np.linalg.solve, inv=np.linalg.inv, cholesky=np.linalg.cholesky,
                  cho_factor=_lapack_cho_factor, cho_solve=_lapack_cho_solve)
PORTABLE = Numerics("portable", exp=portable.exp, log=portable.log, tanh=_portable_tanh,
                    ndtr=portable.ndtr, expit=portable.expit, logaddexp0=portable.logaddexp0,
                    scalar_exp=portable.exp_scalar, scalar_log=portable.log_scalar,
                    scalar_power=_portable_power,
                    matmul=linalg.matmul, rowdots=linalg.rowdots, norm=_portable_norm,
                    eigh=linalg.eigh, svd=linalg.svd, solve=linalg.solve, inv=linalg.inv,
                    cholesky=_portable_lower_cholesky, cho_factor=linalg.cholesky,
                    cho_solve=linalg.cho_solve)

_BY_NAME = {n.name: n for n in (PORTABLE, NATIVE)}


def warm() -> None:
    """Compile (or load from numba's cache) every portable function, on small inputs."""
    x = np.linspace(0.5, 1.5, 4)
    for f in (PORTABLE.exp, PORTABLE.log, PORTABLE.tanh, PORTABLE.ndtr, PORTABLE.expit,
              PORTABLE.logaddexp0):
        f(x)
    PORTABLE.scalar_exp(0.5), PORTABLE.scalar_log(0.5)
    m = np.eye(3) + 0.5
    PORTABLE.matmul(m, m), PORTABLE.matmul(m, x[:3]), PORTABLE.matmul(x[:3], m)
    PORTABLE.matmul(x, x), PORTABLE.rowdots(m, m)
    PORTABLE.norm(x), PORTABLE.eigh(m), PORTABLE.svd(m)
    PORTABLE.solve(m, x[:3]), PORTABLE.solve(m, m), PORTABLE.inv(m), PORTABLE.cholesky(m)
    PORTABLE.cho_solve(PORTABLE.cho_factor(m), x[:3])


def numerics(name: str) -> Numerics:
    """The numerics called ``name`` (one of :data:`NUMERICS`)."""
    try:
        return _BY_NAME[name]
    except (KeyError, TypeError):
        raise ValueError(f"numerics must be one of {', '.join(NUMERICS)}, got {name!r}") from None
