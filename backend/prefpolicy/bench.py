"""Speed measurements (``prefpolicy bench``): medians over repeats, never asserted in tests."""

from __future__ import annotations

import statistics
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from .core.cancer import CancerTreatment
from .core.experts import OracleExpert
from .core.learner import Learner, LearnerConfig
from .core.policy import random_params


def _median_seconds(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def simulator_throughput(batch: int = 220, repeats: int = 50) -> dict:
    """Policy-months simulated per second, MLP policies in closed loop."""
    env = CancerTreatment()
    theta = random_params(np.random.default_rng(0), batch)
    seconds = _median_seconds(lambda: env.rollout(theta), repeats)
    return {"batch": batch, "seconds": seconds,
            "policy_months_per_second": batch * env.horizon / seconds}


def grown_learner(method: str, size: int, query_mode: str = "archive", seed: int = 0) -> Learner:
    """A learner whose archive holds ``size`` policies placed by the oracle."""
    learner = Learner(LearnerConfig(method=method, query_mode=query_mode), seed=seed)
    oracle = OracleExpert()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        while learner.n_calls < size:
            learner.tell(oracle.answer(learner.ask()))
    return learner


def learner_iteration(sizes: Sequence[int] = (10, 50, 200), method: str = "ppl",
                      repeats: int = 5, progress: Callable[[str], None] | None = None) -> list[dict]:
    """Seconds for one expert call (fit J_t, then self-train) at each archive size.

    The learner is grown once to the largest size; each smaller size is
    measured on the way, restoring a saved state before every repeat so that
    all repeats do the same work.
    """
    oracle = OracleExpert()
    rows = []
    learner = Learner(LearnerConfig(method=method, query_mode="archive"), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for size in sorted(sizes):
            while learner.n_calls < size:
                learner.tell(oracle.answer(learner.ask()))
            state = learner.state_dict()
            answer = oracle.answer(learner.ask())

            def one_call():
                Learner.from_state(state).tell(answer)

            restore = _median_seconds(lambda: Learner.from_state(state), repeats)
            total = _median_seconds(one_call, repeats)
            pairs = len(learner.constraints())
            rows.append({"method": method, "archive": size, "pairs": pairs,
                         "seconds": max(total - restore, 0.0), "restore_seconds": restore})
            if progress:
                progress(f"{method} archive {size}: {rows[-1]['seconds'] * 1e3:.1f} ms")
    for row in rows:
        row["ratio_to_smallest"] = row["seconds"] / rows[0]["seconds"]
    return rows


def markdown(results: dict) -> str:
    """The benchmark file linked from the README."""
    sim = results["simulator"]
    lines = ["# Benchmarks", "",
             f"Written by `prefpolicy bench`; medians over repeats, one BLAS thread per process.",
             f"Machine: {results['machine']}.", "",
             "## Simulator", "",
             f"{sim['policy_months_per_second']:,.0f} policy-months per second "
             f"({sim['batch']} MLP policies × 12 months in {sim['seconds'] * 1e3:.2f} ms).", "",
             "## One expert call in the learner (fit J_t, then self-train the next policy)", "",
             "| method | archive | pairs in C | ms | × the smallest archive |",
             "|---|---:|---:|---:|---:|"]
    for row in results["learner"]:
        lines.append(f"| {row['method']} | {row['archive']} | {row['pairs']} | "
                     f"{row['seconds'] * 1e3:.1f} | {row['ratio_to_smallest']:.1f} |")
    if results.get("api"):
        from .bench_api import markdown as api_table

        lines += ["", "## REST API: answer → next query", "", api_table(results["api"])]
    return "\n".join(lines) + "\n"
