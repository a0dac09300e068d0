"""The utility J_t learned from the answers: the RankSVMs (:mod:`.ranking`), the Bayesian
pairwise ranker with its Laplace posterior and expected improvement (:mod:`.bayes`), and
the recommendation from every answer with each expert's reliability (:mod:`.evidence`), and
how a panel's members agree (:mod:`.agreement`).

Above :mod:`~prefpolicy.core.answers`.
"""

from .agreement import PanelAgreement, krippendorff_alpha, panel_agreement
from .bayes import BradleyTerryRanker, expected_improvement
from .evidence import can_stop, recommend, stop_chance
from .ranking import KernelRankSVM, LinearRankSVM

__all__ = ["BradleyTerryRanker", "KernelRankSVM", "LinearRankSVM", "PanelAgreement", "can_stop",
           "expected_improvement", "krippendorff_alpha", "panel_agreement", "recommend",
           "stop_chance"]
