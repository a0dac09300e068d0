"""The simulator as a Gymnasium environment, for trying other agents on the same task.

``import prefpolicy.gym`` registers ``prefpolicy/CancerTreatment-v0``::

    import gymnasium as gym
    import prefpolicy.gym  # noqa: F401  (registers the environment)

    env = gym.make("prefpolicy/CancerTreatment-v0")
    obs, info = env.reset(seed=0)          # a patient of the cohort: M0, W0 ~ U(0, 2)
    obs, reward, terminated, truncated, info = env.step([0.5])

The environment is :class:`~prefpolicy.core.sim.cancer.CancerTreatment` month by month
(the same transition, in the same floating-point operations, so a rollout through it
equals ``CancerTreatment.rollout`` bit for bit):

- **observation** ``(tumor M_t, toxicity W_t)``, float64, each ≥ 0;
- **action** a dose in [0, 1] (a 1-element array; values outside are clipped);
- **reward** −(P_{t+1} − P_t), where P_t is the running peak of max(M, W) over months
  0 … t: the return of an episode is −(score − max(M_0, W_0)), so maximising it
  minimises the paper's criterion, max over months of max(tumor, toxicity);
- **info** ``survival`` S_{t+1} = exp(−Σ λ_k) of the hazard model, ``month``, ``peak``;
- the episode **terminates** at the horizon (12 months by default), or at death when
  ``sample_death=True``: each month the patient dies with probability 1 − exp(−λ_t),
  drawn from the environment's seeded generator.

``reset(seed=…, options={"patient": {"tumor0": 1.3, "toxicity0": 0.0}})`` treats a
given patient (any model parameter a1 … mu2 too); without one, a patient is drawn
from the cohort distribution of Zhao, Kosorok & Zeng (2009): M_0 and W_0 i.i.d.
uniform on (0, 2), or from ``distribution`` (a session's ``cohort.distribution``, e.g.
``{"tumor0": [0, 2], "toxicity0": [0, 2], "a2": [0.1, 0.2]}``).  A ``patient`` given
to the constructor is used at every reset.
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from .core.sim.cancer import CancerTreatment
from .core.sim.cohort import DEFAULT_DISTRIBUTION, check_distribution, draw_patients

ENV_ID = "prefpolicy/CancerTreatment-v0"
COHORT = DEFAULT_DISTRIBUTION["tumor0"]  # M_0 and W_0 are drawn uniformly from this interval


class CancerTreatmentEnv(gymnasium.Env):
    """One simulated patient treated monthly; see the module docstring."""

    metadata = {"render_modes": []}

    def __init__(self, horizon: int = 12, patient: Mapping | None = None,
                 sample_death: bool = False, distribution: Mapping | None = None):
        CancerTreatment(horizon=horizon, **dict(patient or {}))  # refuses bad settings now
        self.horizon = int(horizon)
        self.patient = None if patient is None else dict(patient)
        # The cohort a reset draws from, as a session's cohort.distribution.
        self.distribution = check_distribution(distribution or DEFAULT_DISTRIBUTION)
        self.sample_death = bool(sample_death)
        # Unbounded above in principle (a tumor left alone keeps growing): the largest float.
        self.observation_space = spaces.Box(low=0.0, high=np.finfo(np.float64).max, shape=(2,),
                                            dtype=np.float64)
        self.action_space = spaces.Box(low=0.0, high=1.0, shape=(1,), dtype=np.float64)
        self.sim: CancerTreatment | None = None

    def reset(self, *, seed: int | None = None, options: Mapping | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"patient"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {', '.join(unknown)}; known: patient")
        patient = options.get("patient", self.patient)
        if patient is None:
            patient = draw_patients(1, self.distribution, self.np_random)[0]
        if not isinstance(patient, Mapping):
            raise ValueError(f"options.patient must be a mapping such as "
                             f"{{'tumor0': 1.3, 'toxicity0': 0.0}}, got {patient!r}")
        if "horizon" in patient:
            raise ValueError("options.patient.horizon: the horizon is the environment's")
        self.sim = CancerTreatment(horizon=self.horizon, **dict(patient))
        self.month = 0
        self.tumor = np.float64(self.sim.tumor0)
        self.toxicity = np.float64(self.sim.toxicity0)
        self.peak = max(self.tumor, self.toxicity)
        self.cumulative_hazard = np.float64(0.0)
        return self._obs(), self._info(np.float64(1.0))

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if self.month >= self.horizon:
            raise RuntimeError("the episode has ended; call reset()")
        dose = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], 0.0, 1.0)
        tumor, toxicity = self.sim.step(self.tumor, self.toxicity, dose)
        self.tumor, self.toxicity = np.float64(tumor), np.float64(toxicity)
        self.month += 1
        p = self.sim.model
        with np.errstate(over="ignore"):
            hazard = self.sim.numerics.exp(p.mu0 + p.mu1 * self.toxicity + p.mu2 * self.tumor)
        self.cumulative_hazard = self.cumulative_hazard + hazard
        survival = self.sim.numerics.exp(-self.cumulative_hazard)  # the simulator's bits
        peak = max(self.peak, self.tumor, self.toxicity)
        reward = -float(peak - self.peak)
        self.peak = peak
        died = self.sample_death and self.np_random.random() < -np.expm1(-hazard)
        terminated = bool(died or self.month >= self.horizon)
        info = self._info(survival)
        info["died"] = bool(died)
        return self._obs(), reward, terminated, False, info

    def _obs(self) -> np.ndarray:
        return np.array([self.tumor, self.toxicity], dtype=np.float64)

    def _info(self, survival) -> dict:
        return {"month": self.month, "survival": float(survival), "peak": float(self.peak)}


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="prefpolicy.gym:CancerTreatmentEnv")

__all__ = ["COHORT", "ENV_ID", "CancerTreatmentEnv"]
