"""How each method proposes the next policy to demonstrate: a :class:`Proposer`.

The learner's loop (:class:`~prefpolicy.core.learn.learner.Learner`) is the same for
every method; after each placement it hands over to its proposer, which adapts its
steps, has J_t fitted and appends the next candidate to the demonstrations.

:class:`SelfTraining`
    ``ppl`` and ``ppl-parametric``: the paper's self-training, the argmax of
    J_t(x) + α_t·E_t(x) over ``rounds`` × ``offspring`` offspring around the best.
:class:`Evolution`
    ``es``: a (1+λ)-ES with no surrogate; every offspring is shown.
:class:`~prefpolicy.core.learn.improvement.ExpectedImprovement`
    ``ppl-ei``: the offspring of the largest expected improvement over the best.

A proposer reads and changes the run through its public parts (``state``, ``demos``,
``utility_model``, ``rng``, ``env``) and owns only what it declares;
:meth:`Proposer.snapshot` is that, as a saved state's ``"es"`` entry (empty for every
method but ``es``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..numerics.arithmetic import PORTABLE, Numerics
from ..numerics.normal import standard_normal
from ..sim.cancer import Trajectory
from ..sim.policy import N_PARAMS
from .config import LearnerConfig
from .run import Run
from .state import adapt

__all__ = ["Evolution", "Proposer", "SelfTraining", "exploration"]

BeforeFit = Callable[[int, int], None] | None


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
    return np.asarray((dist / denom).min(axis=1))


class Proposer:
    """A method's way of proposing policies (see the module docstring).

    The base adapts σ_t and α_t after each placement and has J_t fitted, as every
    method with a surrogate does.
    """

    def __init__(self, config: LearnerConfig, seed: int):
        self.config = config
        self.seed = int(seed)

    @staticmethod
    def per_proposal(config: LearnerConfig) -> int:
        """The policies one proposal simulates: the self-training's ``budget``."""
        return config.budget

    def start(self, run: Run) -> None:
        """Before the first proposal (the initial policy is demonstrated)."""

    def placed(self, run: Run, improved: bool, before_fit: BeforeFit = None) -> None:
        """A placement ended (``improved``: its candidate beat the best)."""
        cfg, state = self.config, run.state
        state.sigma = adapt(state.sigma, improved, cfg.increase, cfg.sigma_failures)
        state.alpha = adapt(state.alpha, improved, cfg.increase, cfg.alpha_failures)
        run.fit(before_fit)
        if cfg.recommend == "posterior" and run.utility_model.weights_ is not None:
            state.best = run.posterior_best()

    def propose(self, run: Run) -> None:
        """Append the next candidate to ``run.demos``."""
        raise NotImplementedError

    def snapshot(self) -> dict[str, Any]:
        """What the proposer owns, as plain data (a saved state's ``"es"`` entry)."""
        return {"queue": [], "improved": False}

    def restore(self, saved: Mapping[str, Any]) -> None:
        """Take back what :meth:`snapshot` gave."""


class SelfTraining(Proposer):
    """``ppl``, ``ppl-parametric``: the argmax of J_t + α_t·E_t over the offspring of
    ``rounds`` rounds around the best (``centre="moving"``: around the best offspring so
    far), or of one batch of ``budget`` (``centre="fixed"``)."""

    def propose(self, run: Run) -> None:
        cfg, state, demos = self.config, run.state, run.demos
        centre = demos.params[state.best]
        archive = demos.features[: state.n_archive]

        def objective(theta: np.ndarray) -> tuple[np.ndarray, Trajectory]:
            traj = run.env.rollout(theta)
            x = demos.featurize(theta, traj)
            return (run.evaluate(x) + state.alpha * exploration(x, archive, run.numerics),
                    traj)

        if cfg.centre == "fixed":
            kids = centre + state.sigma * standard_normal(run.rng, (cfg.budget, N_PARAMS))
            value, traj = objective(kids)
            k = int(np.argmax(value))
            demos.append(kids[k : k + 1], traj[k : k + 1])
            return
        centre_value = float(run.evaluate(demos.features[[state.best]])[0])
        best_value, best_theta, best_traj = -np.inf, None, None
        for _ in range(cfg.n_rounds):
            kids = centre + state.sigma * run.rng.standard_normal((cfg.offspring, N_PARAMS))
            value, traj = objective(kids)
            k = int(np.argmax(value))
            if value[k] > best_value:
                best_value, best_theta, best_traj = float(value[k]), kids[k], traj[k : k + 1]
            if value[k] > centre_value:
                centre, centre_value = kids[k], float(value[k])
        assert best_theta is not None  # n_rounds ≥ 1
        demos.append(best_theta[None], best_traj)


class Evolution(Proposer):
    """``es``: a (1+``offspring``)-ES around the best; each offspring is shown in turn, and
    σ adapts once a generation by whether one of them beat the best.

    Attributes
    ----------
    queue : ndarray of shape (k, 41)
        The generation's offspring not shown yet.
    improved : bool
        Whether an offspring of the generation beat the best so far.
    """

    def __init__(self, config: LearnerConfig, seed: int):
        super().__init__(config, seed)
        self.queue = np.empty((0, N_PARAMS))
        self.improved = False

    @staticmethod
    def per_proposal(config: LearnerConfig) -> int:
        """One: the offspring are shown, not searched."""
        return 1

    def placed(self, run: Run, improved: bool, before_fit: BeforeFit = None) -> None:
        self.improved |= improved

    def propose(self, run: Run) -> None:
        cfg, state = self.config, run.state
        if len(self.queue) == 0:
            if state.n_archive > 1:  # a generation just ended
                state.sigma = adapt(state.sigma, self.improved, cfg.increase,
                                    cfg.sigma_failures)
            self.improved = False
            parent = run.demos.params[state.best]
            self.queue = parent + state.sigma * run.rng.standard_normal(
                (cfg.offspring, N_PARAMS))
        theta, self.queue = self.queue[0], self.queue[1:]
        run.demos.append(theta[None], run.env.rollout(theta[None]))

    def snapshot(self) -> dict[str, Any]:
        return {"queue": self.queue.tolist(), "improved": self.improved}

    def restore(self, saved: Mapping[str, Any]) -> None:
        self.queue = np.asarray(saved["queue"], dtype=float).reshape(-1, N_PARAMS)
        self.improved = bool(saved["improved"])
