"""The RankSVM utility J_t: scikit-learn style estimators (:mod:`.estimators`) and the
parts of the exact solver that fits them.

- :mod:`.estimators`: ``LinearRankSVM``, ``KernelRankSVM``, ``pairs_from_levels``;
- :mod:`.exact`: the certified exact solve of problem (P), over working sets;
- :mod:`.ipm`: its interior-point steps;
- :mod:`.pairs`: the pair differences D, applied without being formed;
- :mod:`.rows`: duplicate rows and pairs merged before the fit;
- :mod:`.start`: the squared hinge's start of revision 3 on;
- :mod:`.base`: what the estimators share.
"""

from .estimators import SOLVERS, KernelRankSVM, LinearRankSVM, pairs_from_levels

__all__ = ["LinearRankSVM", "KernelRankSVM", "pairs_from_levels", "SOLVERS"]
