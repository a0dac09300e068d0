"""ppl-ei's score of its self-training offspring: each one's expected improvement over
the best, from the compiled rollout's cells or peaks, on the shown patients or on those
the session simulates apart, and which of them are practically the same as a treatment
shown already; and (``search="cma"``) the CMA-ES that follows it.

A mixin of :class:`~prefpolicy.core.learn.learner.Learner` (as :mod:`~prefpolicy.core.learn.advice`
is): it reads the learner's state and the posterior; only the CMA-ES draws, from the
learner's generator.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from ..answers.sameness import figures, peak_figures, practically_same
from ..model.bayes import expected_improvement
from ..sim.features import peak_levels
from .cmaes import CMAES
from .defaults import CMA_POPSIZE


def cma_generations(budget: int) -> int:
    """Generations of ``search="cma"`` for a proposal of ``budget`` offspring:
    ⌊budget / CMA_POPSIZE⌋, at least one."""
    return max(1, budget // CMA_POPSIZE)


class Improvement:
    """The offspring's values of :class:`~prefpolicy.core.learn.learner.Learner`'s ``ppl-ei``."""

    def _improvement(self, kids: np.ndarray, known=None) -> np.ndarray:
        """``ppl-ei``: each offspring's expected improvement over the best, −inf where
        its treatment is practically the same as one shown (unless all are; ``known``:
        :meth:`_known`, when a search scores many generations against the same archive).

        Scored on the patients the self-training simulates (``simulate``, else the shown
        ones) and compared with the best's treatment of them; computed from the compiled
        rollout's cells (μ) or peaks (``features="peaks"``), never the offspring's
        trajectories: the same bits as from ``env.rollout`` (:mod:`~prefpolicy.core.sim.kernel`),
        or with ``rollout="fast"`` the vectorised tanh's (:mod:`~prefpolicy.core.numerics.tanh`).
        The tolerance compares treatments of the shown patients, as the expert sees them."""
        from ..sim import kernel

        tol, on_peaks = self.config.tolerance, self.config.features == "peaks"
        fast = self.config.rollout == "fast"
        env = self._simulated or self.env  # the patients the offspring are scored on
        run = kernel.rollout(env, kids, path=False, cells=None if on_peaks else self.layout,
                             peaks=on_peaks or (tol is not None and env is self.env), fast=fast)
        cohort = env.cohort_size
        patients, posterior = cohort or 1, self._posterior
        reference = self._best_features(env)
        if on_peaks:
            peaks = np.maximum(run.peaks[:, 0], run.peaks[:, 1]).reshape(len(kids), patients)
            mean, std = posterior.difference_moments(peak_levels(peaks), reference)
        else:
            sums = kernel.visit_sums(run.cells, patients, posterior.coef_, posterior.basis_,
                                     reference)
            mean, std = posterior.visit_moments(sums, patients * env.horizon, reference)
        value = expected_improvement(mean, std, self.numerics)
        if tol is not None:
            # A treatment practically the same as one shown already asks nothing new.
            if env is not self.env:
                run = kernel.rollout(self.env, kids, path=False, peaks=True, fast=fast)
            shown = self.env.cohort_size
            peaks = peak_figures(run.peaks, shown or 1, shown is not None)
            same = self._shown_already(kids, peaks, tol, known or self._known())
            if not same.all():
                value = np.where(same, -np.inf, value)
        return value

    def _followed(self, centre: np.ndarray) -> np.ndarray:
        """``search="cma"``: the offspring of the highest expected improvement seen by a
        CMA-ES from ``centre`` with step σ_t, over ⌊budget / CMA_POPSIZE⌋ generations
        (at least one) of CMA_POPSIZE; one practically the same as a treatment shown
        ranks below every other."""
        search = CMAES(centre, self.sigma, self._rng, popsize=CMA_POPSIZE,
                       numerics=self.numerics)
        known = self._known() if self.config.tolerance is not None else None
        best, best_value = centre, -np.inf
        # BLAS on one thread: a 41 × 41 eigendecomposition a generation is far faster
        # than the hand-offs to the BLAS's threads while the rollout's are busy.
        with threadpool_limits(1, user_api="blas"):
            for _ in range(cma_generations(self.config.budget)):
                kids = search.ask()
                value = self._improvement(kids, known)
                k = int(np.argmax(value))
                if value[k] > best_value:
                    best_value, best = value[k], kids[k]
                search.tell(kids, -np.maximum(value, np.finfo(float).min))
        return best

    def _best_features(self, env) -> np.ndarray:
        """The best's features on ``env``: the stored ones on the shown patients, else
        those of its treatment of the simulated ones (kept while it stays the best)."""
        if env is self.env:
            return self._features[self.best]
        if self._simulated_best is None or self._simulated_best[0] != self.best:
            theta = self._params[self.best][None]
            self._simulated_best = (self.best, self._featurize(theta, env.rollout(theta))[0])
        return self._simulated_best[1]

    def _known(self):
        """The treatments shown (the archive's) and their peak figures."""
        known = self.treatments(range(self._n_archive))
        return known, figures(known)[:2]

    def _shown_already(self, kids: np.ndarray, peaks, tol: float, known) -> np.ndarray:
        """Which offspring are practically the same as a treatment shown, ``known``
        (:meth:`_known`): the peaks first, then, for the few whose peaks match one, their
        whole treatments."""
        from ..sim import kernel

        treatments, known_peaks = known
        rows = np.flatnonzero(kernel.close_to_any(peaks, known_peaks, tol))
        same = np.zeros(len(kids), dtype=bool)
        if len(rows):
            same[rows] = practically_same(self.env.rollout(kids[rows]), treatments,
                                          tol).any(axis=1)
        return same
