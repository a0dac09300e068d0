"""The four methods, each as the parts it is made of: the one place the code base reads
a method's name to choose what a run does.

=================  ===================  ===============================  ==============
method             J_t                  proposer                         features
=================  ===================  ===============================  ==============
``ppl``            LinearUtility        SelfTraining                     the setting's
``ppl-parametric`` KernelUtility        SelfTraining                     θ
``ppl-ei``         PosteriorUtility     ExpectedImprovement              the setting's
``es``             NoUtility            Evolution                        the setting's
=================  ===================  ===============================  ==============
"""

from __future__ import annotations

from dataclasses import dataclass

from .config import LearnerConfig
from .improvement import ExpectedImprovement
from .proposers import Evolution, Proposer, SelfTraining
from .utility import KernelUtility, LinearUtility, NoUtility, PosteriorUtility, Utility

__all__ = ["METHOD_PARTS", "Method", "parts_of"]


@dataclass(frozen=True)
class Method:
    """What a method is made of."""

    utility: type[Utility]
    proposer: type[Proposer]
    #: J_t is a function of θ rather than of the policy's treatment.
    on_parameters: bool = False


METHOD_PARTS = {
    "ppl-ei": Method(PosteriorUtility, ExpectedImprovement),
    "ppl": Method(LinearUtility, SelfTraining),
    "ppl-parametric": Method(KernelUtility, SelfTraining, on_parameters=True),
    "es": Method(NoUtility, Evolution),
}


def parts_of(config: LearnerConfig) -> Method:
    """The parts of ``config``'s method: the one dispatch on a method's name."""
    return METHOD_PARTS[config.method]
