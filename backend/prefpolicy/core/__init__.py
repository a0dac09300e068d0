"""The numerical core: the simulated patients, the answers, the learned utility and the
learner, in subpackages by concern, each importing only those below it:

=============  =========================================================================
``numerics``   the arithmetic of a run: numpy's, or the same bits on every machine
``sim``        the cancer model, one patient or a cohort; the policy; the features; the
               compiled rollout
``answers``    queries, rankings and the preference graph; sameness; emulated experts
``model``      J_t: the RankSVMs, the Bayesian ranker, the recommendation from evidence
``learn``      the learner's settings, its ask/tell loop and the methods' proposers
``study``      experiments over many runs and the limits they are measured against
=============  =========================================================================

This package depends on numpy, scipy, numba and scikit-learn only; it knows nothing of
the web service or the database.
"""

from .learn import Learner, LearnerConfig
from .sim import (
           N_PARAMS,
           BinLayout,
           CancerTreatment,
           ModelParams,
           Trajectory,
           random_params,
           visitation,
)

__all__ = ["N_PARAMS", "BinLayout", "CancerTreatment", "Learner", "LearnerConfig",
           "ModelParams", "Trajectory", "random_params", "visitation"]
