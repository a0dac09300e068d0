"""Batches of independent runs with an emulated expert, and the paper's Figure 1.

Runs go through joblib, so ``with joblib.parallel_config(backend="dask"):``
sends them to a Dask cluster with no change here.  Run r of every method uses
the same seeds, hence the same initial policy: methods are compared on common
random numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from joblib import Parallel, delayed
from scipy import stats

from .experts import make_expert
from .learner import Learner, LearnerConfig

CHECKPOINTS = (5, 10, 20, 40)


@dataclass(frozen=True)
class RunResult:
    """One run: ``best_scores[k]`` is the true score of the recommended policy
    after ``k + 1`` expert calls (policies demonstrated)."""

    method: str
    run: int
    best_scores: np.ndarray
    best_params: np.ndarray
    n_comparisons: int
    n_conflicts: int


def run_seeds(seed: int, run: int) -> tuple[int, int]:
    """(learner seed, expert seed) of run ``run`` of a batch seeded with ``seed``."""
    learner, expert = np.random.SeedSequence([seed, run]).generate_state(2)
    return int(learner), int(expert)


def run_once(config: LearnerConfig, run: int, calls: int, expert: Mapping | str | None = None,
             seed: int = 0) -> RunResult:
    """Let an emulated expert answer until ``calls`` policies have been demonstrated."""
    if calls < 1:
        raise ValueError(f"calls must be at least 1, got {calls}")
    learner_seed, expert_seed = run_seeds(seed, run)
    learner = Learner(config, seed=learner_seed)
    judge = make_expert(expert, np.random.default_rng(expert_seed))
    scores = [float(learner.trajectory(learner.best).score())]
    while learner.n_calls < calls:
        before = learner.n_calls
        learner.tell(judge.answer(learner.ask()))
        if learner.n_calls > before:
            scores.append(float(learner.trajectory(learner.best).score()))
    return RunResult(config.method, run, np.asarray(scores), learner.params(learner.best),
                     learner.n_comparisons, len(learner.conflicts))


def run_batch(methods: Sequence[str], runs: int, calls: int, *,
              config: LearnerConfig | None = None, expert: Mapping | str | None = None,
              seed: int = 0, jobs: int = 1,
              progress: Callable[[Iterable], Iterable] | None = None) -> list[RunResult]:
    """All ``runs`` × ``methods`` runs, in parallel over ``jobs`` workers.

    ``progress`` wraps the stream of finished runs (e.g. ``tqdm`` with a total);
    results come back sorted by method (in the order given) and run.
    """
    base = config or LearnerConfig(query_mode="archive")
    tasks = [(replace(base, method=m), r) for m in methods for r in range(runs)]
    stream = Parallel(n_jobs=jobs, return_as="generator_unordered")(
        delayed(run_once)(cfg, r, calls, expert, seed) for cfg, r in tasks)
    if progress is not None:
        stream = progress(stream)
    order = {m: i for i, m in enumerate(methods)}
    return sorted(stream, key=lambda res: (order[res.method], res.run))


def curves(results: Sequence[RunResult]) -> dict[str, np.ndarray]:
    """Per method, an array (runs, calls) of best scores."""
    out: dict[str, list[np.ndarray]] = {}
    for res in results:
        out.setdefault(res.method, []).append(res.best_scores)
    return {m: np.vstack(rows) for m, rows in out.items()}


def mean_band(values: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs and its Student-t confidence band, per expert call."""
    n = values.shape[0]
    mean = values.mean(axis=0)
    if n < 2:
        return mean, mean, mean
    half = stats.t.ppf(0.5 + level / 2, n - 1) * values.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def summary_rows(results: Sequence[RunResult], reference: str = "ppl",
                 checkpoints: Sequence[int] = CHECKPOINTS) -> list[dict]:
    """Mean best score per method at each checkpoint (and the last call), with
    one-sided Mann–Whitney p-values of ``reference`` being lower than each other method."""
    by_method = curves(results)
    last = min(v.shape[1] for v in by_method.values())
    points = sorted({c for c in checkpoints if c <= last} | {last})
    rows = []
    for calls in points:
        row: dict = {"calls": calls}
        for method, values in by_method.items():
            row[method] = float(values[:, calls - 1].mean())
        if reference in by_method:
            ref = by_method[reference][:, calls - 1]
            for method, values in by_method.items():
                if method != reference:
                    test = stats.mannwhitneyu(ref, values[:, calls - 1], alternative="less")
                    row[f"p({reference}<{method})"] = float(test.pvalue)
        rows.append(row)
    return rows
