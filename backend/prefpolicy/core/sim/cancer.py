"""The cancer-treatment simulator of Zhao, Kosorok & Zeng (2009).

A patient is described each month by a tumor size M_t ≥ 0 and a toxicity
(negative wellness) W_t ≥ 0; the action is a dose D_t ∈ [0, 1]:

    W_{t+1} = max(0, W_t + a1·max(M_t, M_0) + b1·(D_t − d1))
    M_{t+1} = max(0, M_t + [a2·max(W_t, W_0) − b2·(D_t − d2)]·1(M_t > 0))

A tumor that reaches zero stays at zero (the patient is cured).  The survival
curve of the hazard model λ_t = exp(μ0 + μ1·W_t + μ2·M_t) is reported
alongside, S_t = exp(−Σ_{k=1..t} λ_k), S_0 = 1; it is shown to people, the
paper's emulated expert ignores it.

State, action and parameters

==========  =======  ===============================================
name        default  meaning
==========  =======  ===============================================
tumor0      1.3      initial tumor size M_0
toxicity0   0.0      initial toxicity W_0
horizon     12       months of treatment H
a1          0.1      toxicity growth per unit of tumor
a2          0.15     tumor growth per unit of toxicity
b1          1.2      toxicity per unit of dose above d1
b2          1.2      tumor shrinkage per unit of dose above d2
d1          0.5      dose offset for toxicity
d2          0.5      dose offset for tumor
mu0         −4.0     log base hazard
mu1         1.0      hazard per unit of toxicity
mu2         1.0      hazard per unit of tumor
==========  =======  ===============================================

The simulator is deterministic and draws nothing: randomness belongs to the
learner and the experts, which pass their own seeded generators.  Every
rollout is vectorised over a leading batch axis of policies.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any, Self, cast

import numpy as np
from numpy.typing import ArrayLike

from ..numerics.arithmetic import PORTABLE, Numerics
from . import policy as _policy

# What a cohort's treatment is judged by: the mean of its patients' criterion, the worst
# patient's, or the mean of the worst fifth (CVaR 20%). For one patient they are the same.
CRITERIA = ("mean", "worst", "cvar20")
TAIL_SHARE = 0.2


def tail_mean(scores: ArrayLike, share: float = TAIL_SHARE) -> np.ndarray:
    """The mean of the worst (largest) ⌈share·n⌉ of n scores along the last axis (CVaR)."""
    scores = np.asarray(scores, dtype=float)
    k = max(1, math.ceil(share * scores.shape[-1] - 1e-9))
    return cast(np.ndarray, np.sort(scores, axis=-1)[..., -k:].mean(axis=-1))


@dataclass(frozen=True)
class ModelParams:
    """Coefficients of the transition and hazard models (see the module docstring)."""

    a1: float = 0.1
    a2: float = 0.15
    b1: float = 1.2
    b2: float = 1.2
    d1: float = 0.5
    d2: float = 0.5
    mu0: float = -4.0
    mu1: float = 1.0
    mu2: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"model parameter {f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"model parameter {f.name} must be finite, got {value!r}")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Monthly course of a treatment, for one policy or a batch of them.

    Attributes
    ----------
    tumor, toxicity, survival : ndarray of shape (…, H+1)
        State and survival probability at months 0 … H.
    dose : ndarray of shape (…, H)
        Dose given at months 0 … H−1.
    cohort : bool, default=False
        True when the last axis before the months is a cohort of patients
        treated by the same policy (:mod:`~prefpolicy.core.sim.cohort`): the arrays
        are then of shape (…, n, H+1), indexing picks policies, and
        :meth:`score` is the cohort's aggregate.
    """

    tumor: np.ndarray
    toxicity: np.ndarray
    dose: np.ndarray
    survival: np.ndarray
    cohort: bool = False

    @property
    def horizon(self) -> int:
        return int(self.dose.shape[-1])

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The policies' axes (a cohort's patient axis excluded)."""
        return self.dose.shape[:-2] if self.cohort else self.dose.shape[:-1]

    @property
    def n_patients(self) -> int:
        """Patients treated by each policy: the cohort's size, or 1."""
        return int(self.dose.shape[-2]) if self.cohort else 1

    def __len__(self) -> int:
        if not self.batch_shape:
            raise TypeError("a single trajectory has no length; index a batch instead")
        return self.batch_shape[0]

    def __getitem__(self, index: Any) -> Trajectory:
        if not self.batch_shape:
            raise TypeError("a single trajectory cannot be indexed")
        return Trajectory(self.tumor[index], self.toxicity[index], self.dose[index],
                          self.survival[index], self.cohort)

    def patient(self, k: int) -> Trajectory:
        """Patient ``k``'s own trajectory (of every policy in the batch)."""
        if not self.cohort:
            raise TypeError("a single patient's trajectory has no cohort to pick from")
        return Trajectory(self.tumor[..., k, :], self.toxicity[..., k, :], self.dose[..., k, :],
                          self.survival[..., k, :])

    def patient_scores(self) -> np.ndarray:
        """The paper's criterion per patient, shape batch + (n,) (batch + (1,) for one patient)."""
        peaks = np.maximum(self.tumor, self.toxicity).max(axis=-1)
        return cast(np.ndarray, peaks if self.cohort else peaks[..., None])

    def score(self) -> np.ndarray:
        """The paper's criterion, lower is better: max over t = 0…H of max(M_t, W_t).

        For a cohort, the mean over its patients of each one's criterion (the
        worst patient's is :meth:`worst_score`).
        """
        peaks = np.maximum(self.tumor, self.toxicity).max(axis=-1)
        return cast(np.ndarray, peaks.mean(axis=-1) if self.cohort else peaks)

    def worst_score(self) -> np.ndarray:
        """The worst patient's criterion (the criterion itself for one patient)."""
        return cast(np.ndarray, self.patient_scores().max(axis=-1))

    def tail_score(self, share: float = TAIL_SHARE) -> np.ndarray:
        """The mean criterion of the worst ``share`` of the patients (CVaR): of n
        patients, the worst ⌈share·n⌉ (the criterion itself for one patient)."""
        return tail_mean(self.patient_scores(), share)

    def criterion_score(self, criterion: str = "mean") -> np.ndarray:
        """The score a cohort is judged by (:data:`CRITERIA`): its patients' mean, the
        worst patient's, or the worst fifth's mean. The same for one patient."""
        if criterion == "mean":
            return self.score()
        if criterion == "worst":
            return self.worst_score()
        if criterion == "cvar20":
            return self.tail_score(TAIL_SHARE)
        raise ValueError(f"unknown criterion {criterion!r}; choose from {', '.join(CRITERIA)}")

    def to_dict(self) -> dict[str, list[Any]]:
        """Columns as plain lists (one trajectory), the dose of month H being None.

        A cohort's columns are lists of one list per patient, and ``patients``
        gives their number.
        """
        if self.batch_shape:
            raise ValueError("to_dict takes one trajectory; index the batch first")
        if self.cohort:
            return {"month": list(range(self.horizon + 1)), "patients": self.n_patients,
                    "tumor": self.tumor.tolist(), "toxicity": self.toxicity.tolist(),
                    "dose": [row + [None] for row in self.dose.tolist()],
                    "survival": self.survival.tolist()}
        return {
            "month": list(range(self.horizon + 1)),
            "tumor": self.tumor.tolist(),
            "toxicity": self.toxicity.tolist(),
            "dose": self.dose.tolist() + [None],
            "survival": self.survival.tolist(),
        }


# Policy × patient lanes simulated at once by a cohort's rollout (see Simulator.rollout).
_LANES = 4096


class Simulator:
    """The transition, hazard and rollout loop shared by one patient and a cohort.

    Subclasses set ``_m0``, ``_w0`` (initial states, broadcast over the batch),
    ``_p`` (the model's coefficients as attributes, broadcast like the states),
    ``_p_months`` (the same, broadcast against a months axis), ``_patients``
    (the extra batch axis of a cohort, or ``()``) and ``horizon``.
    """

    horizon: int
    _m0: Any
    _w0: Any
    _p: Any
    _p_months: Any
    _patients: tuple[int, ...] = ()
    # The arithmetic of the survival curve and of the policies' tanh (:mod:`~.numerics`).
    numerics: Numerics = PORTABLE

    def using(self, numerics: Numerics) -> Self:
        """This simulator, computing with ``numerics`` from now on."""
        self.numerics = numerics
        return self

    @property
    def cohort_size(self) -> int | None:
        """The patients a policy treats at once: a cohort's size, or None for one patient
        (whose trajectories have no patient axis)."""
        return self._patients[0] if self._patients else None

    def coefficients(self) -> np.ndarray:
        """The patients' initial states and transition coefficients as a (8, n) matrix,
        rows m0, w0, a1, a2, b1, b2, d1, d2 (n = 1 for one patient): what the compiled
        rollout (:mod:`~prefpolicy.core.sim.compiled`) needs of them."""
        n = self.cohort_size or 1
        p = self._p
        rows = (self._m0, self._w0, p.a1, p.a2, p.b1, p.b2, p.d1, p.d2)
        return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(r, dtype=float), (n,))
                                              for r in rows]))

    def step(self, tumor: ArrayLike, toxicity: ArrayLike,
             dose: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """One month of the transition model, elementwise over arrays of states."""
        p = self._p
        m = np.asarray(tumor, dtype=float)
        w = np.asarray(toxicity, dtype=float)
        d = np.asarray(dose, dtype=float)
        w_next = np.maximum(0.0, w + p.a1 * np.maximum(m, self._m0) + p.b1 * (d - p.d1))
        growth = p.a2 * np.maximum(w, self._w0) - p.b2 * (d - p.d2)
        m_next = np.maximum(0.0, m + growth * (m > 0))
        return m_next, w_next

    def survival(self, tumor: ArrayLike, toxicity: ArrayLike) -> np.ndarray:
        """Survival curve S_0 … S_H from states of shape (…, H+1)."""
        p = self._p_months
        m = np.asarray(tumor, dtype=float)
        w = np.asarray(toxicity, dtype=float)
        with np.errstate(over="ignore"):  # a hazard of inf is survival 0, its limit
            hazard = self.numerics.exp(p.mu0 + p.mu1 * w[..., 1:] + p.mu2 * m[..., 1:])
        cumulative = np.concatenate(
            [np.zeros(m.shape[:-1] + (1,)), np.cumsum(hazard, axis=-1)], axis=-1
        )
        return cast(np.ndarray, self.numerics.exp(-cumulative))

    def rollout_doses(self, doses: ArrayLike) -> Trajectory:
        """Simulate an open-loop schedule of shape (H,) or a batch of shape (P, H)."""
        d = np.asarray(doses, dtype=float)
        if d.ndim not in (1, 2) or d.shape[-1] != self.horizon:
            raise ValueError(
                f"doses must have shape ({self.horizon},) or (P, {self.horizon}) for a "
                f"{self.horizon}-month horizon, got {d.shape}"
            )
        if not np.all(np.isfinite(d)):
            raise ValueError("doses contain NaN or infinity")
        if np.any((d < 0) | (d > 1)):
            raise ValueError("doses must lie in [0, 1]")
        if self._patients:  # every patient gets the schedule
            d = np.broadcast_to(d[..., None, :], d.shape[:-1] + self._patients + d.shape[-1:])
        return self._simulate(lambda t, m, w: d[..., t], d.shape[:-1])

    def rollout(self, params: ArrayLike) -> Trajectory:
        """Simulate MLP policies of shape (41,) or (P, 41) in closed loop.

        Compiled (:mod:`~prefpolicy.core.sim.compiled`), with the bits of
        :meth:`rollout_numpy`, the reference it is tested against."""
        from . import compiled  # compiled imports this module

        theta = _policy.check_params(params)
        run = compiled.rollout(self, np.atleast_2d(theta), path=True)
        shape = np.atleast_2d(theta).shape[:1] + ((self.cohort_size,) if self._patients else ())
        months = self.horizon + 1
        assert run.tumor is not None and run.toxicity is not None and run.dose is not None
        tumor, toxicity = (a.reshape(shape + (months,)) for a in (run.tumor, run.toxicity))
        dose = run.dose.reshape(shape + (months - 1,))
        if theta.ndim == 1:
            tumor, toxicity, dose = tumor[0], toxicity[0], dose[0]
        return Trajectory(tumor, toxicity, dose, self.survival(tumor, toxicity),
                          cohort=bool(self._patients))

    def rollout_numpy(self, params: ArrayLike) -> Trajectory:
        """:meth:`rollout` in numpy alone, month by month over the whole batch: the
        reference of the compiled rollout, and what ``prefpolicy bench`` compares it with."""
        theta = _policy.check_params(params)
        n = self._patients[0] if self._patients else 1
        if self._patients and theta.ndim == 2 and len(theta) * n > _LANES and len(theta) > 1:
            # A cohort multiplies the lanes of every month's arithmetic; in blocks that
            # stay in cache the same elementwise operations run several times faster.
            block = max(1, _LANES // n)
            parts = [self.rollout_numpy(theta[i:i + block]) for i in range(0, len(theta), block)]

            def joined(name: str) -> np.ndarray:
                return np.concatenate([getattr(p, name) for p in parts])

            return Trajectory(joined("tumor"), joined("toxicity"), joined("dose"),
                              joined("survival"), cohort=bool(self._patients))
        choose = _policy.dose_function(theta, patients=self._patients[0] if self._patients
                                       else None, tanh=self.numerics.tanh)
        return self._simulate(lambda t, m, w: choose(m, w), theta.shape[:-1] + self._patients)

    def _simulate(self, choose_dose: Callable[[int, np.ndarray, np.ndarray], ArrayLike],
                  batch: tuple[int, ...]) -> Trajectory:
        h = self.horizon
        tumor = np.empty(batch + (h + 1,))
        toxicity = np.empty(batch + (h + 1,))
        dose = np.empty(batch + (h,))
        tumor[..., 0] = self._m0
        toxicity[..., 0] = self._w0
        for t in range(h):
            dose[..., t] = choose_dose(t, tumor[..., t], toxicity[..., t])
            tumor[..., t + 1], toxicity[..., t + 1] = self.step(
                tumor[..., t], toxicity[..., t], dose[..., t]
            )
        return Trajectory(tumor, toxicity, dose, self.survival(tumor, toxicity),
                          cohort=bool(self._patients))


class CancerTreatment(Simulator):
    """The simulated patient: rolls out dose schedules or MLP policies.

    Parameters
    ----------
    tumor0 : float, default=1.3
        Initial tumor size M_0 (≥ 0).
    toxicity0 : float, default=0.0
        Initial toxicity W_0 (≥ 0).
    horizon : int, default=12
        Number of monthly doses H (≥ 1).
    **model_params : float
        Any of :class:`ModelParams`' fields (a1, a2, b1, b2, d1, d2, mu0, mu1, mu2).
    """

    def __init__(self, tumor0: float = 1.3, toxicity0: float = 0.0, horizon: int = 12,
                 **model_params: float):
        unknown = sorted(set(model_params) - set(ModelParams.names()))
        if unknown:
            raise ValueError(
                f"unknown model parameter(s) {', '.join(unknown)}; "
                f"known: {', '.join(ModelParams.names())}"
            )
        for name, value in (("tumor0", tumor0), ("toxicity0", toxicity0)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and ≥ 0, got {value!r}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)):
            raise ValueError(f"horizon must be an integer, got {horizon!r}")
        if horizon < 1:
            raise ValueError(f"horizon must be at least 1 month, got {horizon}")
        self.tumor0 = float(tumor0)
        self.toxicity0 = float(toxicity0)
        self.horizon = int(horizon)
        self.model = ModelParams(**model_params)
        self._m0, self._w0 = self.tumor0, self.toxicity0
        self._p = self._p_months = self.model

    def __repr__(self) -> str:
        changed = {k: v for k, v in asdict(self.model).items()
                   if v != getattr(ModelParams, k)}
        extra = "".join(f", {k}={v!r}" for k, v in changed.items())
        return (f"CancerTreatment(tumor0={self.tumor0!r}, toxicity0={self.toxicity0!r}, "
                f"horizon={self.horizon!r}{extra})")

    def config(self) -> dict[str, float]:
        """All settings as a plain dict; ``CancerTreatment(**env.config())`` rebuilds it."""
        return {"tumor0": self.tumor0, "toxicity0": self.toxicity0,
                "horizon": self.horizon, **asdict(self.model)}

