"""A virtual cohort: n patients of the simulator, each treated by every policy.

Zhao, Kosorok & Zeng (2009) built the simulator to generate cohorts, with the
initial tumor M_0 and toxicity W_0 drawn i.i.d. uniform on (0, 2); the paper's
μ(π) is an expectation over the transitions.  A cohort makes both concrete:

- :func:`draw_patients` draws n patients from a distribution of independent
  uniforms over any of the patient's settings (``tumor0``, ``toxicity0`` and
  the model parameters a1 … mu2), with its own seeded generator;
- :class:`Cohort` rolls out policies × patients in one vectorised call, with
  exactly the arithmetic of :class:`~prefpolicy.core.sim.cancer.CancerTreatment`,
  so patient k's course equals that patient's own rollout bit for bit;
- the trajectories it returns have ``cohort=True``: their ``score()`` is the
  mean over patients of each patient's criterion, ``worst_score()`` the
  worst patient's, and :func:`~prefpolicy.core.sim.features.visitation` is the
  mean over patients of each patient's μ.

=================  ====================  =======================================
distribution key   default               meaning
=================  ====================  =======================================
tumor0             (0, 2)                M_0 ~ U(low, high)
toxicity0          (0, 2)                W_0 ~ U(low, high)
a1 … mu2           (not drawn)           a model parameter ~ U(low, high)
=================  ====================  =======================================

Settings not drawn are the base patient's (a session's ``patient``).

`bench/cohort.py` measures the calls on a cohort.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from .cancer import CancerTreatment, ModelParams, Simulator

MAX_PATIENTS = 64
DEFAULT_DISTRIBUTION = {"tumor0": (0.0, 2.0), "toxicity0": (0.0, 2.0)}
DRAWABLE = ("tumor0", "toxicity0") + ModelParams.names()


def check_distribution(distribution: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """The distribution as {setting: (low, high)}, or ValueError naming the bad entry."""
    if not isinstance(distribution, Mapping):
        raise ValueError("cohort.distribution must map settings to [low, high] ranges")
    out = {}
    for name, bounds in distribution.items():
        if name not in DRAWABLE:
            raise ValueError(f"cohort.distribution.{name}: not a patient setting; "
                             f"drawable: {', '.join(DRAWABLE)}")
        if isinstance(bounds, (str, bytes, Mapping)) or not hasattr(bounds, "__len__") \
                or len(bounds) != 2:
            raise ValueError(f"cohort.distribution.{name} must be [low, high], got {bounds!r}")
        low, high = bounds
        for value in (low, high):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f"cohort.distribution.{name} must hold two finite numbers, "
                                 f"got {bounds!r}")
        if low > high:
            raise ValueError(f"cohort.distribution.{name}: low {low} is above high {high}")
        if name in ("tumor0", "toxicity0") and low < 0:
            raise ValueError(f"cohort.distribution.{name}: an initial state is ≥ 0, got {low}")
        out[name] = (float(low), float(high))
    return out


def draw_patients(size: int, distribution: Mapping[str, Any], rng: np.random.Generator,
                  base: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """``size`` patients: ``base`` with each setting of ``distribution`` drawn uniformly.

    The settings are drawn in the order of :data:`DRAWABLE`, one ``size``-vector
    each, so that a distribution's draws do not depend on how it was written.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator")
    ranges = check_distribution(distribution)
    patients = [dict(base or {}) for _ in range(size)]
    for name in DRAWABLE:
        if name in ranges:
            values = rng.uniform(*ranges[name], size=size)
            for patient, value in zip(patients, values, strict=True):
                patient[name] = float(value)
    return patients


class Cohort(Simulator):
    """Patients treated by the same policies, in one vectorised rollout.

    Parameters
    ----------
    patients : sequence of mappings
        Each the keyword arguments of :class:`~prefpolicy.core.sim.cancer.CancerTreatment`
        (``tumor0``, ``toxicity0``, model parameters), without the horizon.
    horizon : int, default=12
        Months of treatment, the same for all.

    A rollout of P policies gives trajectories of shape (P, n, H+1) with
    ``cohort=True``.
    """

    def __init__(self, patients: Sequence[Mapping[str, Any]], horizon: int = 12):
        if isinstance(patients, Mapping) or not isinstance(patients, Sequence) or not patients:
            raise ValueError("a cohort needs a non-empty list of patients")
        members = []
        for k, patient in enumerate(patients):
            if not isinstance(patient, Mapping):
                raise ValueError(f"cohort patient {k} must be a mapping of settings")
            if "horizon" in patient:
                raise ValueError(f"cohort patient {k}: the horizon is the cohort's")
            try:
                members.append(CancerTreatment(horizon=horizon, **patient))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"cohort patient {k}: {exc}") from None
        self.members = members
        self.horizon = members[0].horizon
        self._patients = (len(members),)
        self._m0 = np.array([m.tumor0 for m in members])
        self._w0 = np.array([m.toxicity0 for m in members])
        coef = {name: np.array([getattr(m.model, name) for m in members])
                for name in ModelParams.names()}
        self._p = SimpleNamespace(**coef)
        self._p_months = SimpleNamespace(**{k: v[:, None] for k, v in coef.items()})

    @property
    def size(self) -> int:
        return len(self.members)

    def __len__(self) -> int:
        return len(self.members)

    def __repr__(self) -> str:
        return f"Cohort({len(self.members)} patients, horizon={self.horizon})"

    def config(self) -> list[dict[str, Any]]:
        """Every patient's settings (without the shared horizon)."""
        return [{k: v for k, v in m.config().items() if k != "horizon"} for m in self.members]


COHORT_KEYS = ("size", "distribution", "patients")


def check_cohort(cohort: object, patient: Mapping[str, Any]) -> None:
    """Check a config's ``cohort`` setting over the session's ``patient``; raise
    ValueError naming the problem."""
    if not isinstance(cohort, Mapping):
        raise ValueError("cohort must be a mapping such as {\"size\": 16}")
    if not cohort:
        return
    unknown = sorted(set(cohort) - set(COHORT_KEYS))
    if unknown:
        raise ValueError(f"unknown cohort setting(s): {', '.join(unknown)}; "
                         f"known: {', '.join(COHORT_KEYS)}")
    size = cohort.get("size")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int)
                             or not 1 <= size <= MAX_PATIENTS):
        raise ValueError(f"cohort.size must be an integer in [1, {MAX_PATIENTS}], got {size!r}")
    if "patients" in cohort:
        if "distribution" in cohort:
            raise ValueError("cohort: give either patients or a distribution to draw them from")
        patients = cohort["patients"]
        if isinstance(patients, (str, bytes, Mapping)) or not isinstance(patients, (list, tuple)) \
                or not 1 <= len(patients) <= MAX_PATIENTS:
            raise ValueError(f"cohort.patients must be a list of 1 … {MAX_PATIENTS} patients")
        if size is not None and size != len(patients):
            raise ValueError(f"cohort.size is {size} but {len(patients)} patients are given")
        base = {k: v for k, v in patient.items() if k != "horizon"}
        for k, one in enumerate(patients):
            if not isinstance(one, Mapping):
                raise ValueError(f"cohort.patients[{k}] must be a mapping of patient settings")
            if "horizon" in one:
                raise ValueError(f"cohort.patients[{k}].horizon: the horizon is the session's")
            try:
                CancerTreatment(**{**base, **dict(one)})
            except (TypeError, ValueError) as exc:
                raise ValueError(f"cohort.patients[{k}]: {exc}") from None
        return
    if size is None:
        raise ValueError("cohort.size is required to draw a cohort (1 … 64 patients)")
    check_distribution(cohort.get("distribution", DEFAULT_DISTRIBUTION))
