"""The dosing policy: a one-hidden-layer perceptron with 41 parameters.

The network maps the patient's state to a dose::

    inputs  x = (M_t, W_t, 1)              tumor size, toxicity, constant
    hidden  h = tanh(V @ x)                10 units, V of shape (10, 3)
    output  D_t = sigmoid(u @ h + b)       a dose in (0, 1)

Parameter layout (a contract: stored sessions and exported files depend on it)

=============  =====  =============================================
slice          count  meaning
=============  =====  =============================================
θ[0:30]        30     V, row-major: 10 rows of (w_tumor, w_toxicity, w_bias)
θ[30:40]       10     u, output weights
θ[40]          1      b, output bias
=============  =====  =============================================

Everything is vectorised over a leading batch axis of policies.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ..numerics.arithmetic import PORTABLE

N_HIDDEN = 10
N_INPUTS = 3
N_PARAMS = N_HIDDEN * N_INPUTS + N_HIDDEN + 1  # 41


def check_params(params: ArrayLike) -> np.ndarray:
    """Return ``params`` as a float array of shape (41,) or (P, 41), or raise ValueError."""
    theta = np.asarray(params, dtype=float)
    if theta.ndim not in (1, 2) or theta.shape[-1] != N_PARAMS:
        raise ValueError(
            f"policy parameters must have shape ({N_PARAMS},) or (P, {N_PARAMS}), "
            f"got {theta.shape}"
        )
    if not np.all(np.isfinite(theta)):
        raise ValueError("policy parameters contain NaN or infinity")
    return theta


def unpack(params: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split parameters into (hidden (…, 10, 3), output weights (…, 10), output bias (…,))."""
    theta = check_params(params)
    hidden = theta[..., : N_HIDDEN * N_INPUTS].reshape(theta.shape[:-1] + (N_HIDDEN, N_INPUTS))
    out_w = theta[..., N_HIDDEN * N_INPUTS : N_PARAMS - 1]
    out_b = theta[..., N_PARAMS - 1]
    return hidden, out_w, out_b


def pack(hidden: ArrayLike, out_w: ArrayLike, out_b: ArrayLike) -> np.ndarray:
    """Inverse of :func:`unpack`."""
    hidden = np.asarray(hidden, dtype=float)
    lead = hidden.shape[:-2]
    return np.concatenate(
        [
            hidden.reshape(lead + (N_HIDDEN * N_INPUTS,)),
            np.asarray(out_w, dtype=float).reshape(lead + (N_HIDDEN,)),
            np.asarray(out_b, dtype=float).reshape(lead + (1,)),
        ],
        axis=-1,
    )


def _sigmoid(z: np.ndarray, tanh: Callable[[np.ndarray], np.ndarray] = PORTABLE.tanh) -> np.ndarray:
    # Written through tanh so that large |z| neither overflows nor warns.
    return np.asarray(0.5 * (1.0 + tanh(0.5 * z)))


def dose(params: ArrayLike, tumor: ArrayLike, toxicity: ArrayLike) -> np.ndarray:
    """Dose chosen by each policy in its current state.

    Parameters
    ----------
    params : array-like of shape (41,) or (P, 41)
        Policy parameters.
    tumor, toxicity : float or array-like of shape (P,)
        One state per policy (broadcast to the batch shape of ``params``).

    Returns
    -------
    ndarray of shape () or (P,)
        Doses in (0, 1).
    """
    return dose_function(params)(tumor, toxicity)


def dose_function(params: ArrayLike, patients: int | None = None,
                  tanh: Callable[[np.ndarray], np.ndarray] = PORTABLE.tanh,
                  ) -> Callable[[ArrayLike, ArrayLike], np.ndarray]:
    """``dose`` with the parameters bound: ``f(tumor, toxicity)`` → doses.

    The parameters are validated and laid out once, one contiguous column per
    weight, so that a rollout's months cost only the arithmetic.  With
    ``patients``, the states carry a last axis of that many patients, each
    treated by every policy: f takes and gives arrays of shape (…, patients).
    ``tanh`` is the hidden units' and the output's (a :class:`~.numerics.Numerics`'
    ``tanh``; the portable one, the same bits on every machine, by default).
    """
    theta = check_params(params)
    batch = theta.shape[:-1]
    columns = np.ascontiguousarray(np.moveaxis(theta, -1, 0))  # (41, …)
    shape = batch
    if patients is not None:
        columns, shape, batch = columns[..., None], batch + (1,), batch + (int(patients),)
    hidden = columns[: N_HIDDEN * N_INPUTS].reshape((N_HIDDEN, N_INPUTS) + shape)
    out_w, out_b = columns[N_HIDDEN * N_INPUTS : N_PARAMS - 1], columns[N_PARAMS - 1]

    def choose(tumor: ArrayLike, toxicity: ArrayLike) -> np.ndarray:
        m = np.broadcast_to(np.asarray(tumor, dtype=float), batch)
        w = np.broadcast_to(np.asarray(toxicity, dtype=float), batch)
        # Elementwise arithmetic in a fixed order, no BLAS: a policy's doses are then
        # bit-identical whatever batch it is simulated in, which replay relies on.
        # (All hidden units at once, then the output sum unit by unit, in order.)
        terms = out_w * tanh(hidden[:, 0] * m + hidden[:, 1] * w + hidden[:, 2])
        z = np.array(out_b, dtype=float, copy=True)
        for k in range(N_HIDDEN):
            z = z + terms[k]
        return _sigmoid(z, tanh)

    return choose


def random_params(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Draw θ ~ N(0, I): shape (41,) if ``n`` is None, else (n, 41)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator")
    shape = (N_PARAMS,) if n is None else (int(n), N_PARAMS)
    return rng.standard_normal(shape)


def dose_map(params: ArrayLike, tumor_grid: ArrayLike, toxicity_grid: ArrayLike) -> np.ndarray:
    """Dose of one policy over a (toxicity, tumor) grid, shape (len(toxicity), len(tumor)).

    Rows follow toxicity and columns tumor, the orientation of a heatmap with
    tumor on the x axis.
    """
    theta = check_params(params)
    if theta.ndim != 1:
        raise ValueError("dose_map takes the parameters of one policy, shape (41,)")
    mt, wt = np.meshgrid(np.asarray(tumor_grid, float), np.asarray(toxicity_grid, float))
    flat = dose(np.broadcast_to(theta, (mt.size, N_PARAMS)), mt.ravel(), wt.ravel())
    return flat.reshape(mt.shape)
