"""The yardsticks of a cohort's policy: treatments found without an expert, by direct
optimisation of the true score on training patients, then scored on held-out ones.

- the **best constant dose**: the same dose every month, for everyone, the best of a
  grid of :data:`GRID` doses in [0, 1];
- the **best open-loop schedule**: the same H doses for everyone, the best on the
  training patients of :data:`RESTARTS` CMA-ES searches (:mod:`~prefpolicy.core.learn.cmaes`)
  of :data:`SCHEDULE_BUDGET` evaluations each, the first started at the best constant
  dose and the others at random schedules (the landscape has many local optima: single
  searches end 0.1 apart).

Both are found on :data:`TRAINING` patients drawn from the distribution with a stream
of their own (never the learner's nor the held-out patients'), for the criterion the
expert judges by. A learned closed-loop policy that does not beat them on held-out
patients has learned nothing a fixed prescription would not give.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..learn.cmaes import CMAES
from ..sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients

ANCHOR_STREAM = 0xA9C4
TRAINING = 256
GRID = 1001
SCHEDULE_BUDGET = 10_000
SCHEDULE_POPSIZE = 24
SCHEDULE_SIGMA = 0.3
RESTARTS = 4


def training_patients(size: int = TRAINING, seed: int = 0,
                      distribution: Mapping[str, Any] | None = None,
                      base: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """The patients the anchors are found on, drawn with a generator of their own."""
    rng = np.random.default_rng([ANCHOR_STREAM, int(seed)])
    return draw_patients(size, distribution or DEFAULT_DISTRIBUTION, rng, base)


def best_constant(cohort: Cohort, criterion: str = "mean", grid: int = GRID) -> float:
    """The dose of the grid whose constant treatment scores best on ``cohort``."""
    doses = np.linspace(0.0, 1.0, grid)
    schedules = np.repeat(doses[:, None], cohort.horizon, axis=1)
    scores = cohort.rollout_doses(schedules).criterion_score(criterion)
    return float(doses[int(np.argmin(scores))])


def best_schedule(cohort: Cohort, rng: np.random.Generator, start: float,
                  criterion: str = "mean", budget: int = SCHEDULE_BUDGET,
                  restarts: int = RESTARTS) -> tuple[np.ndarray, int]:
    """The best open-loop schedule of ``restarts`` CMA-ES searches of about ``budget``
    evaluations each (whole generations), the first from the constant ``start``, doses
    kept in [0, 1]; and the evaluations made."""
    best: np.ndarray | None = None
    best_value, evaluations = np.inf, 0
    for k in range(restarts):
        x0 = np.full(cohort.horizon, start) if k == 0 else rng.uniform(0, 1, cohort.horizon)
        search = CMAES(x0, SCHEDULE_SIGMA, rng, popsize=SCHEDULE_POPSIZE, bounds=(0.0, 1.0))
        while search.evaluations < budget:
            xs = search.ask()
            search.tell(xs, cohort.rollout_doses(search.feasible(xs)).criterion_score(criterion))
        evaluations += search.evaluations
        if search.best_value < best_value:
            best, best_value = search.best, search.best_value
    assert best is not None  # restarts ≥ 1, each with a best
    return best, evaluations


def anchors(held_out: Sequence[Mapping[str, Any]], seed: int = 0, horizon: int = 12,
            criterion: str = "mean", training: int = TRAINING,
            budget: int = SCHEDULE_BUDGET) -> dict[str, Any]:
    """Both anchors, found on ``training`` patients and scored on ``held_out``: each with
    its doses, its held-out mean, worst fifth and worst patient, its training score, the
    evaluations it took and the seconds."""
    train = Cohort(training_patients(training, seed), horizon)
    held = Cohort(held_out, horizon)

    def scored(doses: np.ndarray, began: float, evaluations: int,
               how: str) -> dict[str, Any]:
        on_held = held.rollout_doses(doses)
        return {"doses": np.round(doses, 6).tolist(), "how": how,
                "training": float(train.rollout_doses(doses).criterion_score(criterion)),
                "mean": float(on_held.score()), "tail": float(on_held.tail_score()),
                "worst": float(on_held.worst_score()), "evaluations": evaluations,
                "seconds": round(time.perf_counter() - began, 2)}

    began = time.perf_counter()
    dose = best_constant(train, criterion)
    constant = scored(np.full(horizon, dose), began, GRID,
                      f"a grid of {GRID} doses on {training} training patients")
    began = time.perf_counter()
    doses, evaluations = best_schedule(
        train, np.random.default_rng([ANCHOR_STREAM, int(seed), 1]), dose, criterion, budget)
    schedule = scored(doses, began, evaluations,
                      f"the best of {RESTARTS} CMA-ES searches, {evaluations:,} evaluations in "
                      f"all, on {training} training patients")
    return {"training_patients": training, "criterion": criterion,
            "constant": {"dose": dose, **constant}, "schedule": schedule}
