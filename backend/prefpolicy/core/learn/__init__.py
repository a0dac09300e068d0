"""The learner: its settings (:mod:`.config`), the ask/tell loop (:mod:`.learner`) over
the demonstrated policies (:mod:`.demonstrations`), and the parts a method is made of
(:mod:`.methods`): J_t (:mod:`.utility`) and how the next policy is proposed
(:mod:`.proposers`, :mod:`.improvement`); the advice beside each query (:mod:`.advice`)
and the saved state (:mod:`.saving`).

Above :mod:`~prefpolicy.core.model`.
"""

from .advice import Advisor, Recommendation
from .cmaes import CMAES
from .config import LearnerConfig, constant_dose_params
from .defaults import METHODS
from .demonstrations import Demonstrations, Featurizer
from .improvement import ExpectedImprovement
from .learner import Learner
from .methods import METHOD_PARTS, Method
from .proposers import Evolution, Proposer, SelfTraining, exploration
from .state import LearnerState
from .utility import KernelUtility, LinearUtility, NoUtility, PosteriorUtility, Utility

__all__ = ["CMAES", "METHODS", "METHOD_PARTS", "Advisor", "Demonstrations", "Evolution",
           "ExpectedImprovement", "Featurizer", "KernelUtility", "Learner", "LearnerConfig",
           "LearnerState", "LinearUtility", "Method", "NoUtility", "PosteriorUtility",
           "Proposer", "Recommendation", "SelfTraining", "Utility", "constant_dose_params",
           "exploration"]
