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

from collections.abc import Callable, Sequence

import numpy as np

from ..answers import queries
from ..answers.preferences import (
    AnswerError,
    PreferenceGraph,
    Ranking,
    linear_extension,
    normalize_ranking,
)
from ..answers.queries import Query
from ..answers.sameness import practically_same
from ..model.bayes import BradleyTerryRanker
from ..model.ranking.estimators import KernelRankSVM, LinearRankSVM
from ..model.ranking.gram import rbf_kernel
from ..numerics.arithmetic import PORTABLE, Numerics
from ..numerics.normal import standard_normal
from ..sim.cancer import Trajectory
from ..sim.features import PEAK_LEVELS, BinLayout, peak_features, visitation
from ..sim.policy import N_PARAMS
from .advice import Advice
from .config import LearnerConfig, constant_dose_params
from .defaults import CENTRES, DEFAULT_C, METHODS
from .improvement import Improvement
from .saving import FULL_STATE_VERSION, STATE_VERSION, Saving

__all__ = ["CENTRES", "DEFAULT_C", "FULL_STATE_VERSION", "METHODS", "STATE_VERSION", "Learner",
           "LearnerConfig", "constant_dose_params", "exploration"]



def exploration(x: np.ndarray, archive: np.ndarray, numerics: Numerics = PORTABLE) -> np.ndarray:
    """E(x) = min over the archive of Δ(x, u) = ‖x − u‖² / (‖x‖²·‖u‖²), in ``numerics``'
    arithmetic."""
    if len(archive) == 0:
        return np.zeros(len(x))
    xx = numerics.rowdots(x, x)
    uu = numerics.rowdots(archive, archive)
    # (2x) @ archiveᵀ, as Python reads 2.0 * x @ archive.T.
    dist = np.maximum(xx[:, None] + uu[None, :] - numerics.matmul(2.0 * x, archive.T), 0.0)
    denom = np.maximum(xx[:, None] * uu[None, :], np.finfo(float).tiny)
    return (dist / denom).min(axis=1)


class Learner(Saving, Advice, Improvement):
    """One learning run; see the module docstring.

    Parameters
    ----------
    config : LearnerConfig, optional
    seed : int, default=0
    """

    def __init__(self, config: LearnerConfig | None = None, seed: int = 0):
        self.config = config or LearnerConfig()
        self.seed = int(seed)
        self._setup()
        self._rng = np.random.default_rng(self.seed)
        cfg = self.config
        self.sigma, self.alpha = float(cfg.sigma0), float(cfg.alpha0)
        self.best = 0
        self.answers: list[Ranking] = []
        self.n_comparisons = 0
        self._utility: np.ndarray | None = None
        # Set by a restore that left J_t out: what its last fit saw, to fit it again when read.
        self._pending_fit: tuple | None = None
        self._posterior: BradleyTerryRanker | None = None
        self._improved = False
        self._recommendation: tuple | None = None  # (answers, policies, pid, probability)
        self._es_queue = np.empty((0, N_PARAMS))
        self._es_improved = False
        self._n_archive = 1
        if cfg.initial_params is None:
            first = self._rng.standard_normal((1, N_PARAMS))
        else:
            first = np.asarray(cfg.initial_params, dtype=float)[None]
        self._append(first)
        if cfg.method == "ppl-ei":
            self._fit()  # no answer yet: the posterior is the prior
        self._propose()

    def _setup(self) -> None:
        # One patient, or a cohort treated by every policy (μ and the score are its means).
        self.numerics = self.config.arithmetic  # numpy's, or the same bits everywhere
        self.env = self.config.simulator(self.seed)
        # The patients the self-training scores offspring on, where not the shown ones.
        self._simulated = self.config.self_training_simulator(self.seed)
        self._simulated_best: tuple[int, np.ndarray] | None = None
        self.layout = BinLayout(**self.config.bins)
        self._graph = PreferenceGraph()
        self._params = np.empty((0, N_PARAMS))
        self._features = np.empty((0, self._n_features))
        self._trajectories: list[Trajectory] = []

    @property
    def _n_features(self) -> int:
        if self.config.features == "peaks":
            return PEAK_LEVELS
        return N_PARAMS if self.config.method == "ppl-parametric" else self.layout.n_features

    # ------------------------------------------------------------------ public view
    @property
    def n_calls(self) -> int:
        """Policies demonstrated and placed so far (1 = the initial random policy)."""
        return self._n_archive

    @property
    def candidate(self) -> int:
        return self._placement.candidate

    def _posterior_fit(self, n: int, pairs: np.ndarray,
                       answers: Sequence[Ranking]) -> BradleyTerryRanker:
        cfg = self.config
        ties = self._tie_pairs(n, answers) if cfg.tie_scale is not None else None
        return BradleyTerryRanker(prior_scale=cfg.prior_scale, tie_scale=cfg.tie_scale,
                                  numerics=cfg.numerics).fit(
            self._features[:n], pairs=pairs, ties=ties)

    def params(self, pid: int) -> np.ndarray:
        return self._params[self._check_id(pid)].copy()

    def trajectory(self, pid: int) -> Trajectory:
        return self._trajectories[self._check_id(pid)]

    def treatments(self, pids) -> Trajectory:
        """The treatments of policies ``pids`` as one batch."""
        items = [self._trajectories[i] for i in pids]
        return Trajectory(*(np.stack([getattr(t, name) for t in items])
                            for name in ("tumor", "toxicity", "dose", "survival")),
                          cohort=items[0].cohort)

    def archive(self) -> list[int]:
        """Ids of the placed policies, best first, consistent with the answers."""
        return linear_extension(self._graph_closure(), range(self._n_archive), self.best)

    @property
    def conflicts(self) -> list[list[int]]:
        """Groups of policies the answers order in a circle (left out of C)."""
        return self._graph.cycles()

    def constraints(self) -> np.ndarray:
        """The constraint set C: (better, worse) rows of the consistent closure."""
        return self._graph.pairs()

    def utility_weights(self) -> np.ndarray | None:
        """J_t's weights over its features (``ppl``, ``ppl-ei``: the posterior mean; the
        visitation cells, or the peak levels of ``features="peaks"``), else None."""
        if self.config.method not in ("ppl", "ppl-ei"):
            return None
        self._ensure_utility()
        return np.zeros(self._n_features) if self._utility is None else self._utility.copy()

    def utility(self, pids) -> np.ndarray:
        """J_t of the given policies (zeros before the first constraint, and for ``es``)."""
        idx = np.asarray([self._check_id(p) for p in np.atleast_1d(pids)], dtype=np.int64)
        return self._evaluate(self._features[idx])

    def ask(self) -> Query:
        """The open query: which policies to show, candidate first."""
        ids = queries.shown(self.config.query_mode, self._placement, self.config.ranking_size,
                            self.config.ranking_members, self._same)
        return Query(index=len(self.answers), kind=self.config.query_mode,
                     candidate=self._placement.candidate, policies=ids,
                     trajectories=tuple(self._trajectories[i] for i in ids),
                     step=self._placement.step)

    def tell(self, ranking, *, before_fit: Callable[[int, int], None] | None = None) -> None:
        """Take the expert's answer to the open query: levels of ids, best first.

        Raises :class:`~prefpolicy.core.answers.preferences.AnswerError` (and changes
        nothing) when the ranking does not order exactly the shown policies.
        ``before_fit(archive, pairs)``, if given, is called with the size of the
        refit of J_t the answer leads to (policies and pairs of C) before it
        starts; should it raise, the learner is left mid-answer and must be
        discarded.
        """
        shown = self.ask().policies
        answer = normalize_ranking(ranking, shown)
        self.answers.append(answer)
        self.n_comparisons += len(shown) - 1
        self._graph.add(answer)
        placement = self._placement
        if placement.step == 0:
            self._judge_best(answer, placement.candidate)
        following = queries.advance(self.config.query_mode, placement, answer,
                                   self.config.placement)
        if following is not None:
            self._placement = following
            return
        self._n_archive += 1
        self._after_placement(self._improved, before_fit)

    # ------------------------------------------------------------------ the loop
    def _judge_best(self, answer: Ranking, candidate: int) -> None:
        """The first answer of a placement shows the best: did the candidate improve?"""
        top = answer[0]
        self._improved = top == (candidate,)
        if self._improved:
            self.best = candidate
        elif self.best not in top:
            self.best = top[0]  # the expert now prefers another archive policy

    def _after_placement(self, improved: bool, before_fit=None) -> None:
        cfg = self.config
        if cfg.method == "es":
            self._es_improved |= improved
        else:
            self.sigma = self._adapt(self.sigma, improved, cfg.sigma_failures)
            self.alpha = self._adapt(self.alpha, improved, cfg.alpha_failures)
            self._fit(before_fit)
            if cfg.recommend == "posterior" and self._utility is not None:
                self.best = self._posterior_best()
        self._propose()

    def _posterior_best(self) -> int:
        """The archive policy of the highest posterior mean utility; the best so far
        where it ties with it."""
        values = self._evaluate(self._features[: self._n_archive])
        top = int(np.argmax(values))
        return self.best if values[self.best] >= values[top] else top

    def _adapt(self, value: float, improved: bool, failures: float) -> float:
        c = self.config.increase
        return value * c if improved else value / c ** (1.0 / failures)

    def _fit(self, before_fit=None) -> None:
        n = self._n_archive
        pairs = self._graph.pairs()
        pairs = pairs[(pairs < n).all(axis=1)]
        if before_fit is not None:
            before_fit(n, len(pairs))
        self._fit_on(n, pairs, self.answers)

    def _fit_on(self, n: int, pairs: np.ndarray, answers: Sequence[Ranking]) -> None:
        """Fit J_t on the first ``n`` policies, the pairs of C and (ppl-ei) the answers' ties."""
        cfg = self.config
        self._pending_fit = None
        if cfg.method == "ppl":
            model = LinearRankSVM(C=cfg.svm_C, solver=cfg.solver,
                                  revision=cfg.solver_revision, numerics=cfg.numerics).fit(
                self._features[:n], pairs=pairs)
            self._utility = model.coef_
        elif cfg.method == "ppl-ei":
            self._posterior = self._posterior_fit(n, pairs, answers)
            # Before the first answer J is the prior's mean, 0, as for ``ppl``.
            self._utility = self._posterior.coef_ if len(pairs) else None
        else:
            model = KernelRankSVM(C=cfg.svm_C, gamma=cfg.gamma, solver=cfg.solver,
                                  revision=cfg.solver_revision, numerics=cfg.numerics).fit(
                self._features[:n], pairs=pairs)
            self._utility = model.alpha_

    @staticmethod
    def _tie_pairs(n: int, answers: Sequence[Ranking]) -> np.ndarray:
        """Pairs of placed policies that some answer put in one level (each pair once)."""
        ties = {(min(a, b), max(a, b)) for answer in answers for level in answer
                for i, a in enumerate(level) for b in level[i + 1:] if a < n and b < n}
        return np.array(sorted(ties), dtype=np.intp).reshape(-1, 2)

    def _ensure_utility(self) -> None:
        """Fit J_t again if a restore left it out: the fit is deterministic, so it is the same."""
        if self._pending_fit is not None:
            self._fit_on(*self._pending_fit)

    def _evaluate(self, x: np.ndarray) -> np.ndarray:
        self._ensure_utility()
        if self._utility is None or self.config.method == "es":
            return np.zeros(len(x))
        if self.config.method in ("ppl", "ppl-ei"):
            return self.numerics.matmul(x, self._utility)
        fitted = self._features[: len(self._utility)]
        return self.numerics.matmul(rbf_kernel(x, fitted, gamma=self.config.gamma,
                                               numerics=self.numerics), self._utility)

    def _propose(self) -> None:
        """Draw the next candidate and open its placement."""
        if self.config.method == "es":
            theta = self._next_offspring()
            traj = self.env.rollout(theta[None])
            self._append(theta[None], traj)
        else:
            self._self_train()
        order = linear_extension(self._graph_closure(), range(self._n_archive), self.best)
        self._placement = queries.start(len(self._params) - 1, order)

    def _next_offspring(self) -> np.ndarray:
        cfg = self.config
        if len(self._es_queue) == 0:
            if self._n_archive > 1:  # a generation just ended
                self.sigma = self._adapt(self.sigma, self._es_improved, cfg.sigma_failures)
            self._es_improved = False
            parent = self._params[self.best]
            self._es_queue = parent + self.sigma * self._rng.standard_normal(
                (cfg.offspring, N_PARAMS))
        theta, self._es_queue = self._es_queue[0], self._es_queue[1:]
        return theta

    def _self_train(self) -> None:
        cfg = self.config
        centre = self._params[self.best]
        if cfg.method == "ppl-ei" and cfg.search == "cma":
            self._append(self._followed(centre)[None])
            return
        if cfg.method == "ppl-ei":
            n = cfg.budget
            wide = int(round(cfg.restart_share * n))
            steps = np.repeat([self.sigma, float(cfg.sigma0)], [n - wide, wide])
            # z · step + centre as the draws are made: the same bits as in numpy's passes.
            kids = standard_normal(self._rng, (n, N_PARAMS), scale=steps, shift=centre)
            value = self._improvement(kids)
            k = int(np.argmax(value))
            self._append(kids[k : k + 1])
            return
        archive = self._features[: self._n_archive]

        def objective(theta):
            traj = self.env.rollout(theta)
            x = self._featurize(theta, traj)
            return (self._evaluate(x) + self.alpha * exploration(x, archive, self.numerics),
                    traj)

        if cfg.centre == "fixed":
            kids = centre + self.sigma * standard_normal(self._rng, (cfg.budget, N_PARAMS))
            value, traj = objective(kids)
            k = int(np.argmax(value))
            self._append(kids[k : k + 1], traj[k : k + 1])
            return
        centre_value = float(self._evaluate(self._features[[self.best]])[0])
        best_value, best_theta, best_traj = -np.inf, None, None
        for _ in range(cfg.n_rounds):
            kids = centre + self.sigma * self._rng.standard_normal((cfg.offspring, N_PARAMS))
            value, traj = objective(kids)
            k = int(np.argmax(value))
            if value[k] > best_value:
                best_value, best_theta, best_traj = float(value[k]), kids[k], traj[k : k + 1]
            if value[k] > centre_value:
                centre, centre_value = kids[k], float(value[k])
        self._append(best_theta[None], best_traj)

    @property
    def _same(self) -> Callable[[int, int], bool] | None:
        """Whether two policies' treatments are practically the same (None: no tolerance)."""
        tol = self.config.tolerance
        if tol is None:
            return None
        return lambda a, b: bool(practically_same(self._trajectories[a],
                                                  self._trajectories[b], tol)[0, 0])

    def _featurize(self, theta: np.ndarray, traj: Trajectory) -> np.ndarray:
        if self.config.method == "ppl-parametric":
            return np.asarray(theta, dtype=float)
        if self.config.features == "peaks":
            return peak_features(traj)
        return visitation(traj, self.layout)

    def _append(self, theta: np.ndarray, traj: Trajectory | None = None) -> None:
        traj = traj if traj is not None else self.env.rollout(theta)
        self._params = np.concatenate([self._params, theta])
        self._features = np.concatenate([self._features, self._featurize(theta, traj)])
        self._trajectories.extend(traj[i] for i in range(len(theta)))
        self._graph.grow(len(self._params))

    def _graph_closure(self) -> np.ndarray:
        self._graph.grow(len(self._params))
        return self._graph.closure()

    def _check_id(self, pid) -> int:
        if isinstance(pid, bool) or not isinstance(pid, (int, np.integer)):
            raise AnswerError(f"policy id {pid!r} is not an integer")
        if not 0 <= int(pid) < len(self._params):
            raise AnswerError(f"no policy {pid} in this run (ids 0 … {len(self._params) - 1})")
        return int(pid)
