"""The policies a learner has demonstrated: their parameters θ, features and treatments
(on the patients shown), and the preference graph the answers make over them.

Policies are numbered in the order they were demonstrated; the archive is the first
``n_archive`` of them (the placed ones), and the last may be the candidate on show.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..answers.preferences import AnswerError, PreferenceGraph
from ..sim.cancer import Simulator, Trajectory
from ..sim.features import PEAK_LEVELS, BinLayout, peak_features, visitation
from ..sim.policy import N_PARAMS

__all__ = ["FEATURE_KINDS", "Demonstrations", "Featurizer"]

# What a learner's features of a policy are: θ itself (ppl-parametric), the paper's
# visitation μ(π) over the layout's cells, or each patient's peak levels.
FEATURE_KINDS = ("parameters", "visitation", "peaks")


@dataclass(frozen=True)
class Featurizer:
    """The features a learner fits J_t on, of policies ``theta`` and their treatments."""

    kind: str
    layout: BinLayout

    @property
    def n(self) -> int:
        """The number of features of a policy."""
        if self.kind == "parameters":
            return N_PARAMS
        return PEAK_LEVELS if self.kind == "peaks" else self.layout.n_features

    def __call__(self, theta: np.ndarray, traj: Trajectory) -> np.ndarray:
        if self.kind == "parameters":
            return np.asarray(theta, dtype=float)
        if self.kind == "peaks":
            return peak_features(traj)
        return visitation(traj, self.layout)


class Demonstrations:
    """The demonstrated policies of one run, on the patients ``env`` (see the module
    docstring); ``featurize`` gives their features."""

    def __init__(self, env: Simulator,
                 featurize: Featurizer | Callable[[np.ndarray, Trajectory], np.ndarray],
                 n_features: int):
        self.env = env
        self.featurize = featurize
        self.params = np.empty((0, N_PARAMS))
        self.features = np.empty((0, n_features))
        self.trajectories: list[Trajectory] = []
        self.graph = PreferenceGraph()

    def __len__(self) -> int:
        return len(self.params)

    def append(self, theta: np.ndarray, traj: Trajectory | None = None) -> None:
        """Add policies ``theta`` (P, 41), with their treatments if already simulated."""
        traj = traj if traj is not None else self.env.rollout(theta)
        self.params = np.concatenate([self.params, theta])
        self.features = np.concatenate([self.features, self.featurize(theta, traj)])
        self.trajectories.extend(traj[i] for i in range(len(theta)))
        self.graph.grow(len(self.params))

    def treatments(self, pids: Iterable[int]) -> Trajectory:
        """The treatments of policies ``pids`` as one batch."""
        items = [self.trajectories[i] for i in pids]

        def stack(name: str) -> np.ndarray:
            return np.stack([getattr(t, name) for t in items])

        return Trajectory(stack("tumor"), stack("toxicity"), stack("dose"), stack("survival"),
                          cohort=items[0].cohort)

    def closure(self) -> np.ndarray:
        """The transitive closure of the consistent answers, over every policy."""
        self.graph.grow(len(self.params))
        return self.graph.closure()

    def check_id(self, pid: object) -> int:
        """``pid`` as an int, if it names a demonstrated policy; else AnswerError."""
        if isinstance(pid, bool) or not isinstance(pid, (int, np.integer)):
            raise AnswerError(f"policy id {pid!r} is not an integer")
        if not 0 <= int(pid) < len(self.params):
            raise AnswerError(f"no policy {pid} in this run (ids 0 … {len(self.params) - 1})")
        return int(pid)
