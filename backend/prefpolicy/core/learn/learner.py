"""Preference-based policy learning and its baselines behind one ask/tell interface.

``ppl``
    The paper's method: J_t is a linear RankSVM on the state-action
    visitation features μ(π); self-training proposes the next policy as the
    argmax of J_t(μ) + α_t·E_t(μ) over 20 rounds × 11 offspring.
``ppl-parametric``
    The same with J_t learned on θ by a Gaussian-kernel RankSVM and the
    exploration term measured on θ.
``es``
    A (1+11)-ES with no surrogate: every offspring is shown to the expert.
``ppl-ei`` (beyond the paper; the default)
    J_t is a Bayesian pairwise-logistic ranker on μ(π) with a Laplace
    posterior (:mod:`~prefpolicy.core.model.bayes`); of the self-training
    offspring, the one with the largest expected improvement over the
    current best, E[max(0, J(μ) − J(μ_best))], is demonstrated.

The loop is written once; what differs between the methods is their parts
(:mod:`~prefpolicy.core.learn.methods`): J_t (:mod:`~prefpolicy.core.learn.utility`) and
the proposer (:mod:`~prefpolicy.core.learn.proposers`), composed with the
demonstrations (:mod:`~prefpolicy.core.learn.demonstrations`), the loop's state
(:class:`~prefpolicy.core.learn.state.LearnerState`) and the advisor
(:mod:`~prefpolicy.core.learn.advice`).

A run is a pure function of its :class:`LearnerConfig`, its seed and the
answers it is told: all random draws come from one ``numpy.random.Generator``
seeded at construction, and they happen only when a policy is proposed.  The
state is plain data that restores to a learner continuing exactly as the
original would: whole (:meth:`Learner.state_dict`), or without the policies'
parameters and the answers, for a caller that keeps them anyway
(:meth:`Learner.compact_state`; see :mod:`~prefpolicy.core.learn.saving`).

Usage::

    learner = Learner(LearnerConfig(method="ppl", query_mode="pair"), seed=0)
    while learner.n_calls < 60:
        query = learner.ask()            # which policies to show, and how
        learner.tell(expert.answer(query))  # a ranking, best first, ties allowed
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..answers import queries
from ..answers.preferences import AnswerError, Ranking, linear_extension, normalize_ranking
from ..answers.queries import Query
from ..answers.sameness import practically_same
from ..model.agreement import PanelAgreement
from ..model.evidence import Reliability
from ..sim.cancer import Simulator, Trajectory
from ..sim.features import BinLayout
from ..sim.policy import N_PARAMS
from . import saving
from .advice import Advisor, Recommendation
from .config import LearnerConfig, constant_dose_params
from .defaults import CENTRES, DEFAULT_C, METHODS
from .demonstrations import Demonstrations, Featurizer
from .methods import parts_of
from .proposers import Proposer, exploration
from .saving import FULL_STATE_VERSION, STATE_VERSION
from .state import LearnerState, Second

__all__ = ["CENTRES", "DEFAULT_C", "FULL_STATE_VERSION", "METHODS", "STATE_VERSION", "Learner",
           "LearnerConfig", "Recommendation", "constant_dose_params", "exploration"]


class Learner:
    """One learning run; see the module docstring.

    Parameters
    ----------
    config : LearnerConfig, optional
    seed : int, default=0
    proposer : Proposer, optional
        How the next policy is proposed; the method's (:mod:`.methods`) by default.
    featurizer : Featurizer, optional
        The features J_t is fitted on; the method's and the setting's by default.

    Attributes
    ----------
    state : LearnerState
        The loop's state: steps, best, answers, the open placement.
    demos : Demonstrations
        The demonstrated policies, their features and treatments, and the answers' graph.
    utility_model : Utility
        J_t.
    proposer : Proposer
    rng : numpy.random.Generator
        Every draw of the run.
    env : Simulator
        The patient, or the cohort, the policies are shown on.
    """

    def __init__(self, config: LearnerConfig | None = None, seed: int = 0, *,
                 proposer: Proposer | None = None, featurizer: Featurizer | None = None):
        self._assemble(config or LearnerConfig(), seed, proposer, featurizer)
        cfg = self.config
        self.rng = np.random.default_rng(self.seed)
        self.state = LearnerState(sigma=float(cfg.sigma0), alpha=float(cfg.alpha0))
        if cfg.initial_params is None:
            first = self.rng.standard_normal((1, N_PARAMS))
        else:
            first = np.asarray(cfg.initial_params, dtype=float)[None]
        self.demos.append(first)
        self.proposer.start(self)
        self._propose()

    def _assemble(self, config: LearnerConfig, seed: int, proposer: Proposer | None = None,
                  featurizer: Featurizer | None = None) -> None:
        """The run's parts, before any draw (a restore's too)."""
        self.config, self.seed = config, int(seed)
        self.numerics = config.arithmetic  # numpy's, or the same bits everywhere
        # One patient, or a cohort treated by every policy (μ and the score are its means).
        self.env: Simulator = config.simulator(self.seed)
        self.layout = BinLayout(**config.bins)
        method = parts_of(config)
        self.featurizer = featurizer or Featurizer(
            "parameters" if method.on_parameters else config.features, self.layout)
        self.demos = Demonstrations(self.env, self.featurizer, self.featurizer.n)
        self.utility_model = method.utility(config)
        self.proposer = proposer or method.proposer(config, self.seed)
        self.advisor = Advisor()

    # ------------------------------------------------------------------ public view
    @property
    def sigma(self) -> float:
        """The self-training's step σ_t."""
        return self.state.sigma

    @property
    def alpha(self) -> float:
        """The exploration term's weight α_t."""
        return self.state.alpha

    @property
    def best(self) -> int:
        """The best policy so far."""
        return self.state.best

    @property
    def answers(self) -> list[Ranking]:
        """Every answer, in order."""
        return self.state.answers

    @property
    def experts(self) -> list[str | None]:
        """Who gave each answer, in order (None: no one named)."""
        return self.state.experts

    @property
    def seconds(self) -> list[Second]:
        """The second opinions, in order (:meth:`second`)."""
        return self.state.seconds

    @property
    def n_comparisons(self) -> int:
        """The pairwise comparisons the answers stand for."""
        return self.state.n_comparisons

    @property
    def n_calls(self) -> int:
        """Policies demonstrated and placed so far (1 = the initial random policy)."""
        return self.state.n_archive

    @property
    def candidate(self) -> int:
        return self._placement.candidate

    @property
    def _placement(self) -> queries.Placement:
        placement = self.state.placement
        assert placement is not None  # opened by every proposal
        return placement

    def params(self, pid: object) -> np.ndarray:
        return np.array(self.demos.params[self.demos.check_id(pid)])

    def trajectory(self, pid: object) -> Trajectory:
        return self.demos.trajectories[self.demos.check_id(pid)]

    def treatments(self, pids: Iterable[int]) -> Trajectory:
        """The treatments of policies ``pids`` as one batch."""
        return self.demos.treatments(pids)

    def archive(self) -> list[int]:
        """Ids of the placed policies, best first, consistent with the answers."""
        return linear_extension(self.demos.closure(), range(self.state.n_archive),
                                self.state.best)

    @property
    def conflicts(self) -> list[list[int]]:
        """Groups of policies the answers order in a circle (left out of C)."""
        return self.demos.graph.cycles()

    def constraints(self) -> np.ndarray:
        """The constraint set C: (better, worse) rows of the consistent closure."""
        return self.demos.graph.pairs()

    def utility_weights(self) -> np.ndarray | None:
        """J_t's weights over its features (``ppl``, ``ppl-ei``: the posterior mean; the
        visitation cells, or the peak levels of ``features="peaks"``), else None."""
        model = self.utility_model
        if not model.linear:
            return None
        model.ensure(self.demos.features)
        return np.zeros(self.featurizer.n) if model.weights_ is None else model.weights_.copy()

    def utility(self, pids: ArrayLike) -> np.ndarray:
        """J_t of the given policies (zeros before the first constraint, and for ``es``)."""
        idx = np.asarray([self.demos.check_id(p) for p in np.atleast_1d(pids)], dtype=np.int64)
        return self.evaluate(self.demos.features[idx])

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """J_t of feature rows ``x``."""
        return self.utility_model.evaluate(x, self.demos.features)

    @property
    def recommended(self) -> int:
        """The policy recommended to the clinician: the best, or with
        ``recommend="evidence"`` the one every answer makes most likely the best."""
        return self.recommendation().policy

    def recommendation(self) -> Recommendation:
        """The recommended policy and the probability that it is the best of those
        placed (:mod:`~prefpolicy.core.model.evidence`); None where the recommendation is
        the best, from the comparisons won."""
        return self.advisor.recommendation(self)

    def reliability(self) -> tuple[Reliability, ...]:
        """Each expert's reliability as the recommendation from evidence weighs it, in
        order of first answer (``reliability="estimated"``: estimated from the answers;
        ``"fixed"``: the same lapse for all); empty where the recommendation is the best."""
        return self.advisor.reliability(self)

    def agreement(self) -> PanelAgreement | None:
        """How the experts agree with the rest of the panel and with each other, where
        they split, and who is flagged (:mod:`~prefpolicy.core.model.agreement`); None
        where the recommendation is the best."""
        return self.advisor.agreement(self)

    def improvement_chance(self) -> float | None:
        """``ppl-ei``: the posterior probability that the candidate on show is better
        than the best (fitted on the answers up to its proposal); else None."""
        return self.advisor.improvement_chance(self)

    def ask(self) -> Query:
        """The open query: which policies to show, candidate first."""
        cfg, placement = self.config, self._placement
        ids = queries.shown(cfg.query_mode, placement, cfg.ranking_size, cfg.ranking_members,
                            self._same)
        return Query(index=len(self.state.answers), kind=cfg.query_mode,
                     candidate=placement.candidate, policies=ids,
                     trajectories=tuple(self.demos.trajectories[i] for i in ids),
                     step=placement.step)

    def tell(self, ranking: object, *, expert: str | None = None,
             before_fit: Callable[[int, int], None] | None = None) -> None:
        """Take the expert's answer to the open query: levels of ids, best first.

        ``expert`` names who answered, on a panel (None: no one named); only the
        recommendation from evidence reads it, with ``reliability="estimated"``.

        Raises :class:`~prefpolicy.core.answers.preferences.AnswerError` (and changes
        nothing) when the ranking does not order exactly the shown policies.
        ``before_fit(archive, pairs)``, if given, is called with the size of the
        refit of J_t the answer leads to (policies and pairs of C) before it
        starts; should it raise, the learner is left mid-answer and must be
        discarded.
        """
        shown = self.ask().policies
        answer = normalize_ranking(ranking, shown)
        state, placement = self.state, self._placement
        state.answers.append(answer)
        state.experts.append(None if expert is None else str(expert))
        state.n_comparisons += len(shown) - 1
        self.demos.graph.add(answer)
        if placement.step == 0:
            self._judge_best(answer, placement.candidate)
        following = queries.advance(self.config.query_mode, placement, answer,
                                    self.config.placement)
        if following is not None:
            state.placement = following
            return
        state.n_archive += 1
        self.proposer.placed(self, state.improved, before_fit)
        self._propose()

    def second(self, ranking: object, *, of: int, expert: str | None = None) -> None:
        """Take another expert's answer to the query that answer ``of`` (its index)
        answered: a second opinion, given at any time after it.  It must order exactly
        the policies that query showed; it counts its clicks, weighs in the
        recommendation from evidence and in each expert's reliability, and leaves the
        search, which went on from the first answer, as it is.

        Raises :class:`~prefpolicy.core.answers.preferences.AnswerError` (changing
        nothing) for an answer that does not fit, or an ``of`` that is no answer's.
        """
        state = self.state
        if isinstance(of, bool) or not isinstance(of, (int, np.integer)) or not (
                0 <= of < len(state.answers)):
            raise AnswerError(f"a second opinion is on an answer given, 0 … "
                              f"{len(state.answers) - 1}; got {of!r}")
        shown = [pid for level in state.answers[of] for pid in level]
        answer = normalize_ranking(ranking, shown)
        state.seconds.append(Second(int(of), len(state.answers), answer,
                                    None if expert is None else str(expert)))
        state.n_comparisons += len(shown) - 1

    # ------------------------------------------------------------------ the loop
    def _judge_best(self, answer: Ranking, candidate: int) -> None:
        """The first answer of a placement shows the best: did the candidate improve?"""
        state, top = self.state, answer[0]
        state.improved = top == (candidate,)
        if state.improved:
            state.best = candidate
        elif state.best not in top:
            state.best = top[0]  # the expert now prefers another archive policy

    def posterior_best(self) -> int:
        """The archive policy of the highest posterior mean utility; the best so far
        where it ties with it."""
        best = self.state.best
        values = self.evaluate(self.demos.features[: self.state.n_archive])
        top = int(np.argmax(values))
        return best if values[best] >= values[top] else top

    def fit(self, before_fit: Callable[[int, int], None] | None = None) -> None:
        """Fit J_t on the placed policies, the pairs of C among them and the answers."""
        n = self.state.n_archive
        pairs = self.demos.graph.pairs()
        pairs = pairs[(pairs < n).all(axis=1)]
        if before_fit is not None:
            before_fit(n, len(pairs))
        self.utility_model.fit(self.demos.features, n, pairs, self.state.answers)

    def _propose(self) -> None:
        """Draw the next candidate and open its placement."""
        self.proposer.propose(self)
        state = self.state
        order = linear_extension(self.demos.closure(), range(state.n_archive), state.best)
        state.placement = queries.start(len(self.demos) - 1, order)

    @property
    def _same(self) -> Callable[[int, int], bool] | None:
        """Whether two policies' treatments are practically the same (None: no tolerance)."""
        tol = self.config.tolerance
        if tol is None:
            return None
        trajectories = self.demos.trajectories
        return lambda a, b: bool(practically_same(trajectories[a], trajectories[b], tol)[0, 0])

    # ------------------------------------------------------------------ saving
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the run, as JSON-compatible plain data
        (:mod:`~prefpolicy.core.learn.saving`, version 1)."""
        return saving.full_state(self, self.proposer.snapshot())

    def compact_state(self) -> dict[str, Any]:
        """:meth:`state_dict` without what grows with the run, for a caller that keeps
        the policies' parameters and the answers anyway (version 2)."""
        return saving.compact_state(self, self.proposer.snapshot())

    @classmethod
    def from_state(cls, state: Mapping[str, Any], *, params: Sequence[Any] | None = None,
                   answers: Sequence[Any] | None = None,
                   experts: Sequence[str | None] | None = None,
                   seconds: Sequence[Second] | None = None) -> Learner:
        """Rebuild a learner from :meth:`state_dict` or :meth:`compact_state` output
        (:func:`~prefpolicy.core.learn.saving.restore`); a compact state's ``experts``,
        who gave each of ``answers`` (None: no one named), and its ``seconds``, the
        second opinions, are the caller's too."""
        params, answers = saving.contents(state, params, answers)
        learner = cls.__new__(cls)
        learner._assemble(*saving.identity(state))
        saving.restore(learner, state, params, answers, experts, seconds)
        learner.proposer.restore(state["es"])
        return learner
