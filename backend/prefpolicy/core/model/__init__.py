"""The utility J_t learned from the answers: the RankSVMs (:mod:`.ranking`), the Bayesian
pairwise ranker with its Laplace posterior and expected improvement (:mod:`.bayes`), and
the recommendation from every answer (:mod:`.evidence`).

Above :mod:`~prefpolicy.core.answers`.
"""

from .bayes import BradleyTerryRanker, expected_improvement
from .evidence import can_stop, recommend, stop_chance
from .ranking import KernelRankSVM, LinearRankSVM

__all__ = ["BradleyTerryRanker", "KernelRankSVM", "LinearRankSVM", "can_stop",
           "expected_improvement", "recommend", "stop_chance"]
