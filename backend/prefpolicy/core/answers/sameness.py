"""When two treatments are practically the same: no difference a clinician could see.

Two treatments are practically the same within a tolerance t when their peak
tumor sizes differ by at most t, their peak toxicities by at most t, and their
survival curves by at most t (a probability) at every month.  For a cohort the
figures are the means over its patients (the mean survival curve is the
cohort's).  The default, :data:`TOLERANCE` = 0.02, is about what the charts
and the figures beside them let a reader tell apart: peaks with two decimals
(2.19 and 2.21 look the same), survival within two points in a hundred.
Since the paper's score is the larger peak, practically equal treatments
score within t of each other.  (With the exact expert, 0.01, 0.02 and 0.03
gave results within the runs' spread, 0.05 and 0.1 worse: docs/clicks.md.)
"""

from __future__ import annotations

import numpy as np

from ..sim.cancer import Trajectory

TOLERANCE = 0.02
# A tolerance a session may set: from none at all to a tenth of the peaks' scale.
MAX_TOLERANCE = 0.5


def figures(traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Peak tumor, peak toxicity and survival curve of a batch of treatments: shapes
    (P,), (P,) and (P, H+1), each a cohort's mean over its patients."""
    tumor, toxicity = traj.tumor.max(axis=-1), traj.toxicity.max(axis=-1)
    survival = traj.survival
    if traj.cohort:
        tumor, toxicity, survival = tumor.mean(axis=-1), toxicity.mean(axis=-1), \
            survival.mean(axis=-2)
    return (np.atleast_1d(tumor), np.atleast_1d(toxicity),
            survival.reshape(-1, survival.shape[-1]))


def peak_figures(peaks: np.ndarray, patients: int,
                 cohort: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`figures`' peak tumor and peak toxicity from each lane's peaks (lanes, 2) of a
    compiled rollout (:mod:`~prefpolicy.core.sim.compiled`: lanes policy by policy, then
    patient): the same bits as from the trajectories."""
    tumor, toxicity = (np.ascontiguousarray(peaks[:, i]) for i in (0, 1))
    if cohort:
        tumor = tumor.reshape(-1, patients).mean(axis=-1)
        toxicity = toxicity.reshape(-1, patients).mean(axis=-1)
    return tumor, toxicity


def peaks_close(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray],
                tolerance: float) -> np.ndarray:
    """Boolean matrix: whether the (peak tumor, peak toxicity) figures of ``a`` and
    ``b`` are each within ``tolerance``, the first condition of practical sameness."""
    (ta, xa), (tb, xb) = a, b
    return np.asarray((np.abs(ta[:, None] - tb[None, :]) <= tolerance)
                      & (np.abs(xa[:, None] - xb[None, :]) <= tolerance))


def practically_same(a: Trajectory, b: Trajectory, tolerance: float = TOLERANCE) -> np.ndarray:
    """Boolean matrix (len(a), len(b)): whether treatment i of ``a`` is practically the
    same as treatment j of ``b``."""
    ta, xa, sa = figures(a)
    tb, xb, sb = figures(b)
    same = peaks_close((ta, xa), (tb, xb), tolerance)
    rows, cols = np.nonzero(same)  # survival curves only where the peaks agree
    if len(rows):
        close = (np.abs(sa[rows] - sb[cols]) <= tolerance).all(axis=1)
        same[rows[~close], cols[~close]] = False
    return same
