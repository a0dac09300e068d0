"""The simulated patients and what a policy does to them: the cancer model (one patient
or a cohort), the MLP dosing policy, the state-action features, and the compiled
rollout (:mod:`.compiled`, imported with the first rollout, not with the package).

Above :mod:`~prefpolicy.core.numerics` only.
"""

from .cancer import CancerTreatment, ModelParams, Simulator, Trajectory
from .cohort import Cohort, draw_patients
from .features import BinLayout, peak_features, visitation
from .policy import N_PARAMS, dose_map, random_params

__all__ = ["N_PARAMS", "BinLayout", "CancerTreatment", "Cohort", "ModelParams", "Simulator",
           "Trajectory", "dose_map", "draw_patients", "peak_features", "random_params",
           "visitation"]
