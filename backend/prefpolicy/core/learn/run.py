"""What a method's parts see of the run they serve: the :class:`Run` protocol, which
:class:`~prefpolicy.core.learn.learner.Learner` implements.

The proposers, the advisor and the saving read and change a run through it alone, so
that none of them depends on the loop's module (nor the loop on their insides).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from ..numerics.arithmetic import Numerics
from ..sim.cancer import Simulator
from ..sim.features import BinLayout
from .config import LearnerConfig
from .demonstrations import Demonstrations, Featurizer
from .state import LearnerState
from .utility import Utility

__all__ = ["Run"]


class Run(Protocol):
    """One learning run, as its parts see it."""

    config: LearnerConfig
    seed: int
    numerics: Numerics
    env: Simulator
    layout: BinLayout
    featurizer: Featurizer
    rng: np.random.Generator
    state: LearnerState
    demos: Demonstrations
    utility_model: Utility

    def fit(self, before_fit: Callable[[int, int], None] | None = None) -> None:
        """Fit J_t on the placed policies and the answers."""

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """J_t of feature rows ``x``."""

    def posterior_best(self) -> int:
        """The placed policy of the highest J_t (the best where it ties)."""
