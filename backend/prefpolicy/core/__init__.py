"""The numerical core: simulator, policies, features, ranking and learners.

This package depends on numpy, scipy and scikit-learn only; it knows nothing
of the web service or the database.
"""

from .cancer import CancerTreatment, ModelParams, Trajectory
from .features import BinLayout, visitation
from .policy import N_PARAMS, random_params

__all__ = [
    "BinLayout",
    "CancerTreatment",
    "ModelParams",
    "N_PARAMS",
    "Trajectory",
    "random_params",
    "visitation",
]
