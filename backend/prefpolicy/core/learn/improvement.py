"""``ppl-ei``'s proposer: of its self-training offspring, the one with the largest
expected improvement over the best, E[max(0, J(μ) − J(μ_best))] under J_t's posterior.

The offspring are scored from the compiled rollout's cells or peaks, on the shown
patients or on those the session simulates apart (``simulate``); one practically the
same as a treatment shown already scores −inf.  They are drawn around the best at once
(``search="sample"``: a share at σ_0, the rest at σ_t), or followed by a CMA-ES from the
best (``search="cma"``).  Every draw is the learner's generator's.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from ..answers.sameness import figures, peak_figures, practically_same
from ..model.bayes import BradleyTerryRanker, expected_improvement
from ..numerics.normal import standard_normal
from ..sim.cancer import Simulator, Trajectory
from ..sim.features import peak_levels
from ..sim.policy import N_PARAMS
from .cmaes import CMAES
from .config import LearnerConfig
from .defaults import CMA_POPSIZE
from .proposers import Proposer
from .run import Run
from .utility import PosteriorUtility

__all__ = ["ExpectedImprovement", "cma_generations"]

# The treatments shown (the archive's) and their peak figures.
Known = tuple[Trajectory, tuple[np.ndarray, np.ndarray]]


def cma_generations(budget: int) -> int:
    """Generations of ``search="cma"`` for a proposal of ``budget`` offspring:
    ⌊budget / CMA_POPSIZE⌋, at least one."""
    return max(1, budget // CMA_POPSIZE)


class ExpectedImprovement(Proposer):
    """``ppl-ei``'s proposals (see the module docstring).

    Attributes
    ----------
    simulated : Simulator or None
        The patients the offspring are scored on where not the shown ones (``simulate``).
    simulated_best : tuple or None
        (best's id, its features on ``simulated``): kept while it stays the best.
    """

    def __init__(self, config: LearnerConfig, seed: int):
        super().__init__(config, seed)
        self.simulated = config.self_training_simulator(self.seed)
        self.simulated_best: tuple[int, np.ndarray] | None = None

    def start(self, run: Run) -> None:
        run.fit()  # no answer yet: the posterior is the prior

    def propose(self, run: Run) -> None:
        cfg, state = self.config, run.state
        centre = run.demos.params[state.best]
        if cfg.search == "cma":
            run.demos.append(self.followed(run, centre)[None])
            return
        n = cfg.budget
        wide = int(round(cfg.restart_share * n))
        steps = np.repeat([state.sigma, float(cfg.sigma0)], [n - wide, wide])
        # z · step + centre as the draws are made: the same bits as in numpy's passes.
        kids = standard_normal(run.rng, (n, N_PARAMS), scale=steps, shift=centre)
        value = self.score(run, kids)
        k = int(np.argmax(value))
        run.demos.append(kids[k : k + 1])

    def score(self, run: Run, kids: np.ndarray, known: Known | None = None) -> np.ndarray:
        """Each offspring's expected improvement over the best, −inf where its treatment
        is practically the same as one shown (unless all are; ``known``: :meth:`known`,
        when a search scores many generations against the same archive).

        Scored on the patients the self-training simulates (``simulate``, else the shown
        ones) and compared with the best's treatment of them; computed from the compiled
        rollout's cells (μ) or peaks (``features="peaks"``), never the offspring's
        trajectories: the same bits as from ``env.rollout`` (:mod:`~prefpolicy.core.sim.compiled`),
        or with ``rollout="fast"`` the vectorised tanh's (:mod:`~prefpolicy.core.numerics.tanh`).
        The tolerance compares treatments of the shown patients, as the expert sees them."""
        from ..sim import compiled

        cfg = self.config
        tol, on_peaks = cfg.tolerance, cfg.features == "peaks"
        fast = cfg.rollout == "fast"
        env = self.simulated or run.env  # the patients the offspring are scored on
        result = compiled.rollout(env, kids, path=False, cells=None if on_peaks else run.layout,
                                peaks=on_peaks or (tol is not None and env is run.env),
                                fast=fast)
        patients, posterior = env.cohort_size or 1, self.posterior(run)
        reference = self.best_features(run, env)
        if on_peaks:
            assert result.peaks is not None
            peaks = np.maximum(result.peaks[:, 0], result.peaks[:, 1]).reshape(len(kids),
                                                                              patients)
            mean, std = posterior.difference_moments(peak_levels(peaks), reference)
        else:
            assert result.cells is not None
            sums = compiled.visit_sums(result.cells, patients, posterior.coef_,
                                     posterior.basis_, reference)
            mean, std = posterior.visit_moments(sums, patients * env.horizon, reference)
        value = expected_improvement(mean, std, run.numerics)
        if tol is not None:
            # A treatment practically the same as one shown already asks nothing new.
            if env is not run.env:
                result = compiled.rollout(run.env, kids, path=False, peaks=True, fast=fast)
            shown = run.env.cohort_size
            assert result.peaks is not None
            figures_ = peak_figures(result.peaks, shown or 1, shown is not None)
            same = self.shown_already(run, kids, figures_, tol, known or self.known(run))
            if not same.all():
                value = np.where(same, -np.inf, value)
        return value

    @staticmethod
    def posterior(run: Run) -> BradleyTerryRanker:
        """J_t's posterior as the last fit left it: the proposals follow every fit."""
        model = run.utility_model
        assert isinstance(model, PosteriorUtility) and model.posterior_ is not None
        return model.posterior_

    def followed(self, run: Run, centre: np.ndarray) -> np.ndarray:
        """``search="cma"``: the offspring of the highest expected improvement seen by a
        CMA-ES from ``centre`` with step σ_t, over ⌊budget / CMA_POPSIZE⌋ generations
        (at least one) of CMA_POPSIZE; one practically the same as a treatment shown
        ranks below every other."""
        search = CMAES(centre, run.state.sigma, run.rng, popsize=CMA_POPSIZE,
                       numerics=run.numerics)
        known = self.known(run) if self.config.tolerance is not None else None
        best, best_value = centre, -np.inf
        # BLAS on one thread: a 41 × 41 eigendecomposition a generation is far faster
        # than the hand-offs to the BLAS's threads while the rollout's are busy.
        with threadpool_limits(1, user_api="blas"):
            for _ in range(cma_generations(self.config.budget)):
                kids = search.ask()
                value = self.score(run, kids, known)
                k = int(np.argmax(value))
                if value[k] > best_value:
                    best_value, best = value[k], kids[k]
                search.tell(kids, -np.maximum(value, np.finfo(float).min))
        return best

    def best_features(self, run: Run, env: Simulator) -> np.ndarray:
        """The best's features on ``env``: the stored ones on the shown patients, else
        those of its treatment of the simulated ones (kept while it stays the best)."""
        best, demos = run.state.best, run.demos
        if env is run.env:
            return np.asarray(demos.features[best])
        if self.simulated_best is None or self.simulated_best[0] != best:
            theta = demos.params[best][None]
            self.simulated_best = (best, demos.featurize(theta, env.rollout(theta))[0])
        return self.simulated_best[1]

    @staticmethod
    def known(run: Run) -> Known:
        """The treatments shown (the archive's) and their peak figures."""
        known = run.demos.treatments(range(run.state.n_archive))
        return known, figures(known)[:2]

    @staticmethod
    def shown_already(run: Run, kids: np.ndarray, peaks: tuple[np.ndarray, np.ndarray],
                      tol: float,
                      known: Known) -> np.ndarray:
        """Which offspring are practically the same as a treatment shown, ``known``
        (:meth:`known`): the peaks first, then, for the few whose peaks match one, their
        whole treatments."""
        from ..sim import compiled

        treatments, known_peaks = known
        rows = np.flatnonzero(compiled.close_to_any(peaks, known_peaks, tol))
        same = np.zeros(len(kids), dtype=bool)
        if len(rows):
            same[rows] = practically_same(run.env.rollout(kids[rows]), treatments,
                                          tol).any(axis=1)
        return same
