"""What the learner tells the clinician beside the query: the recommendation, how sure
it is, and the chance that the next proposals find a better treatment.

A mixin of :class:`~prefpolicy.core.learn.learner.Learner` (as :mod:`~prefpolicy.core.learn.saving`
is): it reads the learner's state and never changes what the learner proposes.
"""

from __future__ import annotations

from ..answers.preferences import PreferenceGraph
from ..model import evidence
from ..model.bayes import BradleyTerryRanker


class Advice:
    """The recommendation and the stop chance of :class:`~prefpolicy.core.learn.learner.Learner`."""

    @property
    def recommended(self) -> int:
        """The policy recommended to the clinician: the best, or with
        ``recommend="evidence"`` the one every answer makes most likely the best."""
        return self.recommendation()[0]

    def recommendation(self) -> tuple[int, float | None]:
        """The recommended policy and the probability that it is the best of those
        placed (:mod:`~prefpolicy.core.model.evidence`); None where the recommendation is the
        best, from the comparisons won."""
        if self.config.recommend != "evidence":
            return self.best, None
        # The placed policies, and a candidate that answers compared already.
        shown = self._n_archive + (self._placement.step > 0)
        key = (len(self.answers), shown)
        if self._recommendation is None or self._recommendation[:2] != key:
            pid, p = evidence.recommend(self._features[:shown], self.answers,
                                        self.config.prior_scale, self.seed,
                                        numerics=self.numerics)
            self._recommendation = (*key, pid, p)
        return self._recommendation[2], self._recommendation[3]

    def improvement_chance(self) -> float | None:
        """``ppl-ei``: the posterior probability that the candidate on show is better
        than the best (fitted on the answers up to its proposal); else None."""
        if self.config.method != "ppl-ei":
            return None
        x = self._features[[self._placement.candidate]]
        mean, std = self._last_posterior().difference_moments(x, self._features[self.best])
        if std[0] > 0:
            return float(self.numerics.ndtr(mean[0] / std[0]))
        return float(mean[0] > 0)

    def _last_posterior(self) -> BradleyTerryRanker:
        """``ppl-ei``'s posterior as its last fit left it (fitted again after a restore,
        the same deterministic fit, without touching J_t)."""
        self._ensure_utility()
        if self._posterior is None:
            proposed = self.answers[: len(self.answers) - self._placement.step]
            graph = PreferenceGraph(len(self._params))
            graph.add_all(proposed)
            n = self._n_archive
            pairs = graph.pairs()
            pairs = pairs[(pairs < n).all(axis=1)]
            self._posterior = self._posterior_fit(n, pairs, proposed)
        return self._posterior
