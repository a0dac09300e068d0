"""Timing shared by every bench: medians of wall time over repeats, and one expert call
timed from a stored learner state (restored untimed before each repeat)."""

from __future__ import annotations

import statistics
import time
import warnings
from collections.abc import Callable

from ..core.answers.experts import OracleExpert
from ..core.learn.learner import Learner


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    """The median wall time of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure_iteration(method: str, size: int, state: dict, repeats: int) -> dict:
    """Seconds for one expert call (fit J_t, then self-train) from ``state``.

    The state is restored before every repeat, untimed, so that all repeats do
    the same work; the restore itself is timed apart.  (A difference of two
    medians, restore + tell less restore, is swamped by the restore's noise
    once the restore costs about as much as the call.)
    """
    learner = Learner.from_state(state)
    answer = OracleExpert().answer(learner.ask())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Learner.from_state(state).tell(answer)  # untimed: lazy imports and first-call set-up
        restore = median_seconds(lambda: Learner.from_state(state), repeats)
        calls = tell_seconds(state, answer, repeats)
    return {"method": method, "archive": size, "pairs": len(learner.constraints()),
            "seconds": statistics.median(calls), "restore_seconds": restore,
            "repeats": repeats}


def tell_seconds(state: dict, ranking, repeats: int) -> list[float]:
    """``tell(ranking)`` timed alone, each time on a learner freshly restored from ``state``."""
    times = []
    for _ in range(repeats):
        learner = Learner.from_state(state)
        start = time.perf_counter()
        learner.tell(ranking)
        times.append(time.perf_counter() - start)
    return times
