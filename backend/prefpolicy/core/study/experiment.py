"""Batches of independent runs with an emulated expert, and the paper's Figure 1.

Runs go through joblib, so ``with joblib.parallel_config(backend="dask"):``
sends them to a Dask cluster with no change here.  Run r of every method uses
the same seeds, hence the same initial policy: methods are compared on common
random numbers.

A method of a batch is a name of :data:`~prefpolicy.core.learn.defaults.METHODS`,
optionally with settings of its own: ``ppl-parametric:gamma=5e5`` is
PPL-Parametric with the paper's kernel width, ``ppl-ei:prior_scale=1:rounds=100``
changes two settings.  The full text is the method's label in the results.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from joblib import Parallel, delayed, effective_n_jobs
from scipy import stats

from ..answers.experts import make_expert
from ..learn.defaults import METHODS
from ..learn.learner import Learner, LearnerConfig
from ..sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients

CHECKPOINTS = (5, 10, 20, 40)
# What a clinician pays: one click per pair answered, k − 1 per ranking of k.
CLICK_CHECKPOINTS = (5, 10, 20, 40, 60, 100)
REFERENCE = "ppl-ei"
CURED = 2.0  # a best score below it: the tumor is gone early (the optimum is about 1.945)
# Seeds the held-out cohort's generator with the batch seed; a training cohort's
# generator has another stream number (see LearnerConfig.cohort_patients).
HELD_OUT_STREAM = 0x4E1D


@dataclass(frozen=True)
class RunResult:
    """One run: ``best_scores[k]`` is the true score of the recommended policy
    after ``k + 1`` expert calls (policies demonstrated), and ``click_scores[c]`` its
    true score once the expert has made ``c`` clicks (comparisons: the recommendation
    of the last answer given within them; ``click_scores[0]`` is the first policy's)."""

    method: str
    run: int
    best_scores: np.ndarray
    best_params: np.ndarray
    n_comparisons: int
    n_conflicts: int
    click_scores: np.ndarray | None = None


def parse_method(spec: str) -> tuple[str, dict[str, Any]]:
    """``"ppl-ei:prior_scale=1:rounds=100"`` → ``("ppl-ei", {"prior_scale": 1.0, "rounds": 100})``.

    Values are read as int, then float, else kept as text; raises ValueError
    for an unknown method or a malformed setting.
    """
    name, *items = [part.strip() for part in str(spec).split(":")]
    if name not in METHODS:
        raise ValueError(f"unknown method {name}; choose from {', '.join(METHODS)}")
    overrides: dict[str, Any] = {}
    for item in items:
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"method settings are name=value, got {item!r} in {spec!r}")
        for cast in (int, float, str):
            try:
                overrides[key.strip()] = cast(text.strip())
                break
            except ValueError:
                continue
    return name, overrides


def method_config(base: LearnerConfig, spec: str) -> LearnerConfig:
    """``base`` with the method and settings of a method spec (see :func:`parse_method`)."""
    name, overrides = parse_method(spec)
    return LearnerConfig.from_dict({**base.to_dict(), **overrides, "method": name})


def run_seeds(seed: int, run: int) -> tuple[int, int]:
    """(learner seed, expert seed) of run ``run`` of a batch seeded with ``seed``."""
    learner, expert = np.random.SeedSequence([seed, run]).generate_state(2)
    return int(learner), int(expert)


def run_once(config: LearnerConfig, run: int, calls: int,
             expert: Mapping[str, Any] | str | None = None, seed: int = 0,
             label: str | None = None, clicks: int | None = None) -> RunResult:
    """Let an emulated expert answer until ``calls`` policies have been demonstrated, or,
    with ``clicks``, until the expert has made that many clicks (comparisons)."""
    if clicks is None and calls < 1:
        raise ValueError(f"calls must be at least 1, got {calls}")
    if clicks is not None and clicks < 1:
        raise ValueError(f"clicks must be at least 1, got {clicks}")
    learner_seed, expert_seed = run_seeds(seed, run)
    learner = Learner(config, seed=learner_seed)
    judge = make_expert(expert, np.random.default_rng(expert_seed))
    score = float(learner.trajectory(learner.recommended).score())
    scores, by_click = [score], [score]

    def more() -> bool:
        return learner.n_calls < calls if clicks is None else learner.n_comparisons < clicks

    while more():
        before = learner.n_calls
        learner.tell(judge.answer(learner.ask()))
        score = float(learner.trajectory(learner.recommended).score())
        # The clicks of this answer bought the recommendation it left; before its last
        # click the clinician still had the one before.
        gap = learner.n_comparisons - len(by_click)
        by_click += [by_click[-1]] * gap + [score]
        if learner.n_calls > before:
            scores.append(score)
    return RunResult(label or config.method, run, np.asarray(scores),
                     learner.params(learner.recommended), learner.n_comparisons,
                     len(learner.conflicts), np.asarray(by_click))


def _run_on(threads: int | None, *args: Any) -> RunResult:
    """:func:`run_once` with the compiled rollout on ``threads`` threads (None: its own)."""
    if threads is not None:
        from ..sim import compiled  # numba is imported with the first rollout, not with the package

        compiled.set_threads(threads)
    return run_once(*args)


def run_batch(methods: Sequence[str], runs: int, calls: int, *,
              config: LearnerConfig | None = None,
              expert: Mapping[str, Any] | str | None = None,
              seed: int = 0, jobs: int = 1,
              progress: Callable[[Iterable[RunResult]], Iterable[RunResult]] | None = None,
              clicks: int | None = None,
              configs: Mapping[str, LearnerConfig] | None = None) -> list[RunResult]:
    """All ``runs`` × ``methods`` runs, in parallel over ``jobs`` workers.

    ``methods`` are method specs (see :func:`parse_method`), applied over
    ``config``, or a spec's config in ``configs`` where it has one; each run lasts
    ``calls`` expert calls, or ``clicks`` clicks when given; ``progress`` wraps the
    stream of finished runs (e.g. ``tqdm`` with a total); results come back sorted by
    method (in the order given) and run.
    """
    base = config or LearnerConfig(query_mode="archive")
    given = dict(configs or {})
    configs = {m: given[m] if m in given else method_config(base, m) for m in methods}
    tasks = [(m, r) for m in methods for r in range(runs)]
    # Runs in parallel processes each simulate on one thread: the cores are taken.
    threads = 1 if effective_n_jobs(jobs) > 1 else None
    stream = Parallel(n_jobs=jobs, return_as="generator_unordered")(
        delayed(_run_on)(threads, configs[m], r, calls, expert, seed, m, clicks)
        for m, r in tasks)
    if progress is not None:
        stream = progress(stream)
    order = {m: i for i, m in enumerate(methods)}
    return sorted(stream, key=lambda res: (order[res.method], res.run))


def curves(results: Sequence[RunResult], per: str = "call") -> dict[str, np.ndarray]:
    """Per method, an array (runs, calls) of best scores, or with ``per="click"`` (runs,
    clicks + 1); runs of unequal length (a budget of the other unit) are cut to the
    shortest of their method."""
    out: dict[str, list[np.ndarray]] = {}
    for res in results:
        scores = res.best_scores if per == "call" else res.click_scores
        assert scores is not None  # every run records its scores per click
        out.setdefault(res.method, []).append(scores)
    return {m: np.vstack([row[: min(len(r) for r in rows)] for row in rows])
            for m, rows in out.items()}


def mean_band(values: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs and its Student-t confidence band, per expert call."""
    n = values.shape[0]
    mean = values.mean(axis=0)
    if n < 2:
        return mean, mean, mean
    half = stats.t.ppf(0.5 + level / 2, n - 1) * values.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def reference_method(results: Sequence[RunResult], reference: str | None = None) -> str:
    """The method others are tested against: ``reference``, else ppl-ei when it ran,
    else the first method."""
    methods = list(curves(results))
    if reference is not None:
        return reference
    return REFERENCE if REFERENCE in methods else methods[0]


def summary_rows(results: Sequence[RunResult], reference: str | None = None,
                 checkpoints: Sequence[int] | None = None,
                 per: str = "call") -> list[dict[str, Any]]:
    """Mean best score per method at each checkpoint (and the last call or click
    every run reached), with one-sided Mann–Whitney p-values of ``reference`` (see
    :func:`reference_method`) being lower than each other method.

    ``per="call"`` counts expert calls (rows keyed ``calls``), ``per="click"`` clicks
    (rows keyed ``clicks``; checkpoints :data:`CLICK_CHECKPOINTS` by default)."""
    by_method = curves(results, per)
    reference = reference_method(results, reference)
    if checkpoints is None:
        checkpoints = CHECKPOINTS if per == "call" else CLICK_CHECKPOINTS
    # Column k of a per-call curve is after k + 1 calls; of a per-click one, after k clicks.
    shift = 1 if per == "call" else 0
    last = min(v.shape[1] for v in by_method.values()) - 1 + shift
    points = sorted({c for c in checkpoints if c <= last} | {last})
    key = "calls" if per == "call" else "clicks"
    rows = []
    for point in points:
        row: dict[str, Any] = {key: point}
        for method, values in by_method.items():
            row[method] = float(values[:, point - shift].mean())
        if reference in by_method:
            ref = by_method[reference][:, point - shift]
            for method, values in by_method.items():
                if method != reference:
                    test = stats.mannwhitneyu(ref, values[:, point - shift], alternative="less")
                    row[f"p({reference}<{method})"] = float(test.pvalue)
        rows.append(row)
    return rows


def outcomes(results: Sequence[RunResult], cured: float = CURED) -> dict[str, dict[str, Any]]:
    """Per method: runs, runs whose final best scores below ``cured``, mean clicks
    (comparisons) and mean contradictions left (cycles)."""
    out: dict[str, dict[str, Any]] = {}
    for method, values in curves(results).items():
        own = [r for r in results if r.method == method]
        out[method] = {
            "runs": len(own), "cured": int((values[:, -1] < cured).sum()),
            "clicks": float(np.mean([r.n_comparisons for r in own])),
            "conflicts": float(np.mean([r.n_conflicts for r in own])),
        }
    return out


def held_out_patients(size: int, seed: int = 0, distribution: Mapping[str, Any] | None = None,
                      base: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """A cohort of ``size`` patients to test policies on, never trained on: drawn from
    ``distribution`` (Zhao's M_0, W_0 ~ U(0, 2) by default) with a stream of its own."""
    rng = np.random.default_rng([HELD_OUT_STREAM, int(seed)])
    return draw_patients(size, distribution or DEFAULT_DISTRIBUTION, rng, base)


def generalisation(results: Sequence[RunResult], patients: Sequence[Mapping[str, Any]],
                   horizon: int = 12) -> dict[str, dict[str, Any]]:
    """Per method, each run's recommended policy treating ``patients``: the mean over runs
    of the cohort's mean score, its worst fifth's (CVaR 20%) and its worst patient's, with
    their spread."""
    cohort = Cohort(patients, horizon)
    out: dict[str, dict[str, Any]] = {}
    for method in curves(results):
        params = np.stack([r.best_params for r in results if r.method == method])
        traj = cohort.rollout(params)
        mean, worst, tail = traj.score(), traj.worst_score(), traj.tail_score()
        out[method] = {"runs": len(params), "patients": len(patients),
                       "mean": float(mean.mean()), "mean_sd": float(mean.std()),
                       "worst": float(worst.mean()), "worst_sd": float(worst.std()),
                       "tail": float(tail.mean()), "tail_sd": float(tail.std()),
                       "best_run_mean": float(mean.min())}
    return out


def constant_generalisation(dose: float, patients: Sequence[Mapping[str, Any]],
                            horizon: int = 12) -> dict[str, Any]:
    """The constant dose ``dose`` treating ``patients``: their mean and worst score."""
    traj = Cohort(patients, horizon).rollout_doses(np.full(horizon, float(dose)))
    return {"patients": len(patients), "mean": float(traj.score()),
            "worst": float(traj.worst_score()), "tail": float(traj.tail_score())}
