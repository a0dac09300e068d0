"""What the learner tells the clinician beside the query: the recommendation, how sure
it is, and the chance that the candidate on show is better than the best.

An :class:`Advisor` reads the learner's state and never changes what it proposes; it
keeps only the last recommendation from evidence, which is drawn again, the same, when
read after a restore.
"""

from __future__ import annotations

from typing import NamedTuple

from ..answers.preferences import PreferenceGraph
from ..model import evidence
from ..model.agreement import PanelAgreement, panel_agreement
from .run import Run
from .utility import Fit

__all__ = ["Advisor", "Recommendation"]


class Recommendation(NamedTuple):
    """The policy recommended to the clinician and the probability that it is the best
    of those placed (None where the recommendation is the best from the comparisons
    won, ``recommend`` ≠ ``"evidence"``)."""

    policy: int
    probability: float | None


class Advisor:
    """The recommendation and the improvement chance of one run."""

    def __init__(self) -> None:
        # (answers and seconds, policies shown) → what they say: the recommendation, the
        # experts.
        self._last: tuple[tuple[int, int], evidence.Assessment] | None = None

    def recommendation(self, run: Run) -> Recommendation:
        """The best, or with ``recommend="evidence"`` the policy every answer makes most
        likely the best (:mod:`~prefpolicy.core.model.evidence`)."""
        if run.config.recommend != "evidence":
            return Recommendation(run.state.best, None)
        found = self._assessment(run)
        return Recommendation(found.policy, found.probability)

    def reliability(self, run: Run) -> tuple[evidence.Reliability, ...]:
        """Each expert's reliability as the recommendation from evidence weighs it (empty
        for another recommendation)."""
        if run.config.recommend != "evidence":
            return ()
        return self._assessment(run).experts

    def agreement(self, run: Run) -> PanelAgreement | None:
        """How the experts agree, with the panel and each other (None for another
        recommendation than from evidence)."""
        if run.config.recommend != "evidence":
            return None
        return panel_agreement(self._assessment(run))

    def _assessment(self, run: Run) -> evidence.Assessment:
        state = run.state
        # The placed policies, and a candidate that answers compared already.
        assert state.placement is not None
        shown = state.n_archive + (state.placement.step > 0)
        key = (len(state.answers) + len(state.seconds), shown)
        if self._last is None or self._last[0] != key:
            # The second opinions after the answers: a run without any weighs as before.
            answers = state.answers + [s.ranking for s in state.seconds]
            experts = state.experts + [s.expert for s in state.seconds]
            found = evidence.assess(run.demos.features[:shown], answers,
                                    run.config.prior_scale, run.seed, experts=experts,
                                    reliability=run.config.reliability, numerics=run.numerics)
            self._last = (key, found)
        return self._last[1]

    @staticmethod
    def improvement_chance(run: Run) -> float | None:
        """The posterior probability that the candidate on show is better than the best
        (fitted on the answers up to its proposal; ``ppl-ei``); None for a J_t without a
        posterior."""
        state, demos = run.state, run.demos
        assert state.placement is not None
        proposed = state.answers[: len(state.answers) - state.placement.step]

        def seen() -> Fit:
            graph = PreferenceGraph(len(demos))
            graph.add_all(proposed)
            n = state.n_archive
            pairs = graph.pairs()
            return n, pairs[(pairs < n).all(axis=1)], proposed

        posterior = run.utility_model.posterior(demos.features, seen)
        if posterior is None:
            return None
        x = demos.features[[state.placement.candidate]]
        mean, std = posterior.difference_moments(x, demos.features[state.best])
        if std[0] > 0:
            return float(run.numerics.ndtr(mean[0] / std[0]))
        return float(mean[0] > 0)
