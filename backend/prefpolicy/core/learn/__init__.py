"""The learner: its settings (:mod:`.config`), the ask/tell loop over the archive of
demonstrated policies, and how each method proposes the next one.

Above :mod:`~prefpolicy.core.model`.
"""

from .cmaes import CMAES
from .config import LearnerConfig, constant_dose_params
from .defaults import METHODS
from .learner import Learner, exploration

__all__ = ["CMAES", "METHODS", "Learner", "LearnerConfig", "constant_dose_params",
           "exploration"]
