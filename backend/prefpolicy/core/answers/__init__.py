"""What the expert is asked and says: the queries and how a candidate is placed, the
answers as rankings and the preference graph they make, which treatments are
practically the same, and the emulated experts.

Above :mod:`~prefpolicy.core.sim`.
"""

from .experts import Expert, expert_spec, make_expert
from .preferences import AnswerError, PreferenceGraph, Ranking, linear_extension, normalize_ranking
from .queries import QUERY_MODES, Placement, Query
from .sameness import TOLERANCE, practically_same

__all__ = ["QUERY_MODES", "TOLERANCE", "AnswerError", "Expert", "Placement", "PreferenceGraph",
           "Query", "Ranking", "expert_spec", "linear_extension", "make_expert",
           "normalize_ranking", "practically_same"]
