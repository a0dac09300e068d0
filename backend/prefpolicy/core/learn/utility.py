"""J_t, the utility a learner fits on the demonstrated policies' features after each
placement: a linear RankSVM (``ppl``), a Gaussian-kernel RankSVM (``ppl-parametric``), a
Bayesian pairwise-logistic ranker's posterior mean (``ppl-ei``), or none (``es``).

Each is a :class:`Utility`: it owns the fitted weights (what a saved state stores as
``"utility"``) and the fit a restore left out, to be made again when J_t is first read
(the fits are deterministic, so it is the same).  None of them draws a random number.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..answers.preferences import Ranking
from ..model.bayes import BradleyTerryRanker
from ..model.ranking.estimators import KernelRankSVM, LinearRankSVM
from ..model.ranking.gram import rbf_kernel
from .config import LearnerConfig

__all__ = ["KernelUtility", "LinearUtility", "NoUtility", "PosteriorUtility", "Utility",
           "tie_pairs"]

# What a fit saw: the first n policies, the pairs of C among them and the answers.
Fit = tuple[int, np.ndarray, Sequence[Ranking]]


class Utility:
    """J_t of one run; see the module docstring.

    Attributes
    ----------
    weights_ : ndarray or None
        What the last fit gave (None before the first constraint, and always for ``es``):
        the weights over the features, or the kernel expansion's coefficients.
    pending : tuple or None
        The fit a restore left out, ``(n, pairs, answers)``: made when J_t is read.
    """

    #: Whether J_t's weights are over the features (a linear function of them).
    linear = True
    #: Whether the loop fits J_t after each placement.
    fits = True

    def __init__(self, config: LearnerConfig):
        self.config = config
        self.numerics = config.arithmetic
        self.weights_: np.ndarray | None = None
        self.pending: Fit | None = None

    def fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
            answers: Sequence[Ranking]) -> None:
        """Fit J_t on the first ``n`` rows of ``features``, the pairs of C among them and
        (``ppl-ei``) the answers' ties."""
        self.pending = None
        self.weights_ = self._fit(features, n, pairs, answers)

    def _fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
             answers: Sequence[Ranking]) -> np.ndarray | None:
        raise NotImplementedError

    def ensure(self, features: np.ndarray) -> None:
        """Make the fit a restore left out, if any."""
        if self.pending is not None:
            self.fit(features, *self.pending)

    def evaluate(self, x: np.ndarray, features: np.ndarray) -> np.ndarray:
        """J_t of the rows of ``x`` (zeros before the first constraint); ``features``: the
        demonstrated policies', which J_t was fitted on."""
        self.ensure(features)
        if self.weights_ is None:
            return np.zeros(len(x))
        return np.asarray(self.numerics.matmul(x, self.weights_))

    def posterior(self, features: np.ndarray,
                  seen: Callable[[], Fit]) -> BradleyTerryRanker | None:
        """The Bayesian posterior behind J_t as its last fit left it (``ppl-ei``); None
        for a J_t that has none.  ``seen()`` gives what that fit saw, to make it again
        where a restore left it out."""
        return None


class LinearUtility(Utility):
    """``ppl``: the paper's linear RankSVM on μ."""

    def _fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
             answers: Sequence[Ranking]) -> np.ndarray | None:
        cfg = self.config
        model = LinearRankSVM(C=cfg.svm_C, solver=cfg.solver, revision=cfg.solver_revision,
                              numerics=cfg.numerics).fit(features[:n], pairs=pairs)
        return np.asarray(model.coef_)


class KernelUtility(Utility):
    """``ppl-parametric``: a Gaussian-kernel RankSVM on θ."""

    linear = False

    def _fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
             answers: Sequence[Ranking]) -> np.ndarray | None:
        cfg = self.config
        model = KernelRankSVM(C=cfg.svm_C, gamma=cfg.gamma, solver=cfg.solver,
                              revision=cfg.solver_revision, numerics=cfg.numerics).fit(
            features[:n], pairs=pairs)
        return np.asarray(model.alpha_)

    def evaluate(self, x: np.ndarray, features: np.ndarray) -> np.ndarray:
        self.ensure(features)
        if self.weights_ is None:
            return np.zeros(len(x))
        fitted = features[: len(self.weights_)]
        gram = rbf_kernel(x, fitted, gamma=self.config.gamma, numerics=self.numerics)
        return np.asarray(self.numerics.matmul(gram, self.weights_))


class PosteriorUtility(Utility):
    """``ppl-ei``: the posterior mean of a Bayesian pairwise-logistic ranker (a Laplace
    posterior), with the answers' ties where ``tie_scale`` is set."""

    def __init__(self, config: LearnerConfig):
        super().__init__(config)
        self.posterior_: BradleyTerryRanker | None = None

    def _fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
             answers: Sequence[Ranking]) -> np.ndarray | None:
        self.posterior_ = self._posterior_fit(features, n, pairs, answers)
        # Before the first answer J is the prior's mean, 0, as for ``ppl``.
        return self.posterior_.coef_ if len(pairs) else None

    def _posterior_fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
                       answers: Sequence[Ranking]) -> BradleyTerryRanker:
        cfg = self.config
        ties = tie_pairs(n, answers) if cfg.tie_scale is not None else None
        return BradleyTerryRanker(prior_scale=cfg.prior_scale, tie_scale=cfg.tie_scale,
                                  numerics=cfg.numerics).fit(features[:n], pairs=pairs,
                                                             ties=ties)

    def posterior(self, features: np.ndarray,
                  seen: Callable[[], Fit]) -> BradleyTerryRanker | None:
        self.ensure(features)
        if self.posterior_ is None:  # after a restore: the same deterministic fit
            self.posterior_ = self._posterior_fit(features, *seen())
        return self.posterior_


class NoUtility(Utility):
    """``es``: no surrogate; every offspring is shown."""

    linear = False
    fits = False

    def _fit(self, features: np.ndarray, n: int, pairs: np.ndarray,
             answers: Sequence[Ranking]) -> np.ndarray | None:
        return None


def tie_pairs(n: int, answers: Sequence[Ranking]) -> np.ndarray:
    """Pairs of placed policies that some answer put in one level (each pair once)."""
    ties = {(min(a, b), max(a, b)) for answer in answers for level in answer
            for i, a in enumerate(level) for b in level[i + 1:] if a < n and b < n}
    return np.array(sorted(ties), dtype=np.intp).reshape(-1, 2)
