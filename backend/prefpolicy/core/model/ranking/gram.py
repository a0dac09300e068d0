"""The RBF kernel of ppl-parametric's RankSVM and utility, without the input checks.

:func:`rbf_kernel` does scikit-learn's arithmetic (``sklearn.metrics.pairwise.rbf_kernel``
on float64 arrays) step for step, so its bits are the same (tested); on the archive's
small matrices scikit-learn's checks of its inputs cost more than the kernel itself.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from ...numerics.arithmetic import PORTABLE, Numerics

__all__ = ["rbf_kernel"]


def rbf_kernel(X: np.ndarray, Y: np.ndarray | None = None, *, gamma: float,
               numerics: Numerics = PORTABLE) -> np.ndarray:
    """exp(−gamma ‖x − y‖²) for every row x of ``X`` and y of ``Y`` (``X`` when None),
    the squared distances as −2 x·y + ‖x‖² + ‖y‖², at least 0, and 0 on the diagonal
    when ``Y`` is None or ``X`` itself, in ``numerics``' arithmetic (scikit-learn's,
    numpy's and the BLAS's, with :data:`~prefpolicy.core.numerics.arithmetic.NATIVE`)."""
    same = Y is None or Y is X  # scikit-learn's test, the same object
    X = np.asarray(X, dtype=np.float64)
    Y = X if same else np.asarray(Y, dtype=np.float64)
    xx = numerics.rowdots(X, X)[:, None]
    yy = xx.T if same else numerics.rowdots(Y, Y)[None, :]
    K = -2 * numerics.matmul(X, Y.T)
    K += xx
    K += yy
    np.maximum(K, 0, out=K)
    if same:
        np.fill_diagonal(K, 0)
    K *= -gamma
    return cast(np.ndarray, numerics.exp(K))
