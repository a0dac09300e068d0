"""State-action visitation features μ(π), the paper's indirect representation.

Each month t = 0 … H−1 of a trajectory falls in one cell of a
(tumor bin, toxicity bin, dose bin) grid; μ is the fraction of months spent
in each cell, so it sums to one.  With the defaults (state bins of width 1,
the last one open-ended, ten dose bins of width 0.1) there are
7 × 7 × 10 = 490 features, flattened with the dose varying fastest::

    index = (tumor_bin · toxicity_bins + toxicity_bin) · dose_bins + dose_bin
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from .cancer import Trajectory


@dataclass(frozen=True)
class BinLayout:
    """How states and doses are cut into cells.

    Parameters
    ----------
    tumor_width : float, default=1.0
        Width of a tumor bin; the last of ``tumor_bins`` bins is open-ended.
    tumor_bins : int, default=7
    toxicity_width : float, default=1.0
    toxicity_bins : int, default=7
    dose_bins : int, default=10
        Equal bins over [0, 1]; a dose of exactly 1 falls in the last one.
    """

    tumor_width: float = 1.0
    tumor_bins: int = 7
    toxicity_width: float = 1.0
    toxicity_bins: int = 7
    dose_bins: int = 10

    def __post_init__(self) -> None:
        for name in ("tumor_width", "toxicity_width"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        for name in ("tumor_bins", "toxicity_bins", "dose_bins"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.tumor_bins, self.toxicity_bins, self.dose_bins)

    @property
    def n_features(self) -> int:
        return self.tumor_bins * self.toxicity_bins * self.dose_bins

    @property
    def dose_width(self) -> float:
        return 1.0 / self.dose_bins

    def index(self, tumor_bin: ArrayLike, toxicity_bin: ArrayLike,
              dose_bin: ArrayLike) -> np.ndarray:
        """Flat feature index of a cell (vectorised)."""
        return cast(np.ndarray, (np.asarray(tumor_bin) * self.toxicity_bins
                                 + np.asarray(toxicity_bin)) * self.dose_bins
                    + np.asarray(dose_bin))

    def cell(self, index: ArrayLike) -> tuple[np.ndarray, ...]:
        """Inverse of :meth:`index`: (tumor bin, toxicity bin, dose bin)."""
        return np.unravel_index(np.asarray(index), self.shape)

    def bins(self, tumor: ArrayLike, toxicity: ArrayLike,
             dose: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell coordinates of states and doses (elementwise)."""
        return (_bin(tumor, 1.0 / self.tumor_width, self.tumor_bins),
                _bin(toxicity, 1.0 / self.toxicity_width, self.toxicity_bins),
                _bin(dose, float(self.dose_bins), self.dose_bins))

    def edges(self, axis: str) -> list[tuple[float, float]]:
        """(low, high) of each bin along ``"tumor"``, ``"toxicity"`` or ``"dose"``.

        The last state bin is open-ended: its high is ``inf``.
        """
        if axis == "dose":
            return [(k / self.dose_bins, (k + 1) / self.dose_bins) for k in range(self.dose_bins)]
        if axis not in ("tumor", "toxicity"):
            raise ValueError(f"axis must be 'tumor', 'toxicity' or 'dose', got {axis!r}")
        width, count = getattr(self, f"{axis}_width"), getattr(self, f"{axis}_bins")
        return [(k * width, (k + 1) * width if k < count - 1 else math.inf)
                for k in range(count)]

    def labels(self, axis: str) -> list[str]:
        """Readable ranges, e.g. ``"1–2"`` and ``"≥ 6"`` for tumor bins."""
        out = []
        for low, high in self.edges(axis):
            out.append(f"≥ {low:g}" if math.isinf(high) else f"{low:g}–{high:g}")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "tumor_width": self.tumor_width, "tumor_bins": self.tumor_bins,
            "toxicity_width": self.toxicity_width, "toxicity_bins": self.toxicity_bins,
            "dose_bins": self.dose_bins, "shape": list(self.shape),
            "order": ["tumor", "toxicity", "dose"],
            "labels": {axis: self.labels(axis) for axis in ("tumor", "toxicity", "dose")},
        }


def _bin(values: ArrayLike, per_unit: float, count: int) -> np.ndarray:
    # Rounding before the floor keeps 0.3·10 = 2.9999… in bin 3, where a reader
    # of the bin labels expects it.
    # Clipped before the cast: a huge state would otherwise wrap around to bin 0.
    # (A diverging patient model gives inf or nan; the service refuses such a patient.)
    scaled = np.round(np.asarray(values, dtype=float) * per_unit, 9)
    scaled = np.nan_to_num(scaled, nan=0.0, posinf=count - 1, neginf=0.0)
    return cast(np.ndarray, np.floor(np.clip(scaled, 0, count - 1)).astype(np.int64))


def visited_cells(trajectory: Trajectory, layout: BinLayout | None = None) -> np.ndarray:
    """Flat feature index of the cell of each month t = 0 … H−1, shape (…, H).

    μ(π) is the one-hot of these cells averaged over the months; code that
    needs only ⟨v, μ⟩ for a few vectors v can sum v over the cells instead of
    building the (mostly zero) features.  For a cohort the shape is (…, n·H),
    patient by patient: the average over all of them is the mean over the
    patients of each one's μ.
    """
    layout = layout or BinLayout()
    h = trajectory.horizon
    cells = layout.index(*layout.bins(trajectory.tumor[..., :h], trajectory.toxicity[..., :h],
                                      trajectory.dose))
    return cells.reshape(cells.shape[:-2] + (-1,)) if trajectory.cohort else cells


def visitation(trajectory: Trajectory, layout: BinLayout | None = None) -> np.ndarray:
    """μ(π): fraction of months t = 0 … H−1 spent in each (tumor, toxicity, dose) cell.

    For a cohort, the fraction of its patient-months: the mean over the
    patients of each one's μ.

    Parameters
    ----------
    trajectory : Trajectory
        One trajectory or a batch, with dose of shape (…, H).
    layout : BinLayout, optional
        Defaults to the paper's 7 × 7 × 10 grid.

    Returns
    -------
    ndarray of shape (…, layout.n_features)
        Non-negative, each row summing to one.
    """
    layout = layout or BinLayout()
    cells = visited_cells(trajectory, layout)
    batch, h = cells.shape[:-1], cells.shape[-1]
    flat = cells.reshape(-1, h)
    n = layout.n_features
    # One bincount over (policy, cell) pairs counts every policy at once.
    offsets = np.arange(flat.shape[0])[:, None] * n
    counts = np.bincount((flat + offsets).ravel(), minlength=flat.shape[0] * n)
    return cast(np.ndarray, (counts.reshape(batch + (n,)) / h).astype(float))


# J_t's levels of the ``peaks`` features: 0.25, 0.5, … 10 (a peak above 10 counts as 10).
PEAK_WIDTH = 0.25
PEAK_LEVELS = 40


def peak_levels(peaks: np.ndarray, width: float = PEAK_WIDTH,
                levels: int = PEAK_LEVELS) -> np.ndarray:
    """The ``peaks`` features of policies whose patients peak at ``peaks`` (policies, n):
    for each level j·width (j = 1 … levels), the share of the n patients whose peak of
    max(M, W) exceeds it, each patient counted linearly within the width below the level
    (min(1, max(0, peak/width − j + 1))), so that the features move with the peaks and a
    linear J_t is any piecewise-linear function of each patient's peak, summed over them.
    Shape (policies, levels)."""
    x = np.asarray(peaks, dtype=float) / width
    out = np.empty((x.shape[0], levels))
    for j in range(levels):  # one (policies, n) temporary at a time, not levels of them
        out[:, j] = np.clip(x - j, 0.0, 1.0).mean(axis=1)
    return out


def peak_features(trajectory: Trajectory) -> np.ndarray:
    """:func:`peak_levels` of a batch of trajectories (one patient or a cohort each)."""
    return peak_levels(trajectory.patient_scores().reshape(trajectory.tumor.shape[0], -1))
