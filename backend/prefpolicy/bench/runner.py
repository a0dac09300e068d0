"""Speed measurements (``prefpolicy bench``): medians over repeats, never asserted in tests.

Each figure is a median over repeats; where two things are compared the
table gives their ratio.  The machine's load average is recorded with the
figures, since a busy machine slows everything measured here.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
import timeit
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from ..core.answers.experts import OracleExpert
from ..core.learn.learner import Learner, LearnerConfig
from ..core.sim.cancer import CancerTreatment
from ..core.sim.policy import random_params
from ..service.session_settings import new_session_settings
from .timing import measure_iteration, median_seconds

Progress = Callable[[str], None] | None
LEARNER_METHODS = ("ppl-ei", "ppl", "ppl-parametric")
# While a learner grows, a line this often (in expert calls) shows it is alive.
GROWTH_REPORT_EVERY = 25
LOAD_POINTS = {"start": "at the start", "learner": "before the learner",
               "api": "before the API latency", "throughput": "before the API throughput",
               "storage": "before the session storage", "fit": "before the RankSVM fit",
               "reproduce": "before reproduce", "cohort": "before the cohorts",
               "kernel": "before the compiled rollout", "jobs": "before the jobs",
               "end": "at the end"}


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (empty where the system keeps none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return []


def speed() -> dict:
    """How fast this machine runs now: a pure-Python loop and a matrix product.

    The same machine has been seen to run both twice as slow from one hour to
    the next, with a low load average: two benches compare only as these do.
    """
    def loop():
        total = 0
        for k in range(1_000_000):
            total += k
        return total

    A = np.random.default_rng(0).random((500, 500))
    python = min(timeit.repeat(loop, number=1, repeat=3))
    product = min(timeit.repeat(lambda: A @ A, number=5, repeat=3)) / 5
    return {"python_loop_ms": round(python * 1e3, 1),
            "matmul_gflops": round(2 * 500 ** 3 / product / 1e9, 1)}


def simulator_throughput(batch: int = 220, repeats: int = 50) -> dict:
    """Policy-months simulated per second, MLP policies in closed loop."""
    env = CancerTreatment()
    theta = random_params(np.random.default_rng(0), batch)
    seconds = median_seconds(lambda: env.rollout(theta), repeats)
    return {"batch": batch, "seconds": seconds,
            "policy_months_per_second": batch * env.horizon / seconds}


def grow_states(method: str, sizes: Sequence[int], query_mode: str = "archive", seed: int = 0,
                progress: bool = False, rounds: int | None = None) -> list[tuple[int, dict]]:
    """Grow one learner with the oracle; its state each time the archive reaches a size.

    The learner has the settings a new session of ``method`` gets (the product's, see
    :mod:`~prefpolicy.service.session_settings`).  With ``progress`` a line goes to
    stderr at each size and every ``GROWTH_REPORT_EVERY`` calls (this runs in worker
    processes, which share the parent's stderr).  ``rounds``, if given, replaces the
    self-training's rounds (``bench --quick``: a toy scale).
    """
    settings = new_session_settings(method)
    if rounds is not None:
        settings["rounds"] = rounds
    config = LearnerConfig(method=method, query_mode=query_mode, **settings)
    learner = Learner(config, seed=seed)
    oracle = OracleExpert()
    states = []
    start = time.perf_counter()
    targets = sorted(set(sizes))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for size in targets:
            while learner.n_calls < size:
                learner.tell(oracle.answer(learner.ask()))
                calls = learner.n_calls
                if progress and (calls % GROWTH_REPORT_EVERY == 0 or calls == size):
                    print(f"growing {method}: {calls}/{targets[-1]} expert calls, "
                          f"{time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
            states.append((size, learner.state_dict()))
    return states


def add_growth(rows: list[dict]) -> list[dict]:
    """Ratios to the smallest and the previous size, and the local exponent k in t ∝ n^k."""
    for k, row in enumerate(rows):
        row["ratio_to_smallest"] = _ratio(row["seconds"], rows[0]["seconds"])
        if k == 0:
            row["ratio_to_previous"] = row["exponent_from_previous"] = None
            continue
        prev = rows[k - 1]
        row["ratio_to_previous"] = _ratio(row["seconds"], prev["seconds"])
        row["exponent_from_previous"] = (
            math.log(row["ratio_to_previous"]) / math.log(row["archive"] / prev["archive"])
            if row["ratio_to_previous"] else None)
    return rows


def fitted_exponent(rows: Sequence[dict]) -> float | None:
    """Least-squares slope of log(seconds) on log(archive size) over all sizes."""
    points = [(math.log(r["archive"]), math.log(r["seconds"])) for r in rows if r["seconds"] > 0]
    if len(points) < 2:
        return None
    x, y = np.array(points).T
    return float(np.polyfit(x, y, 1)[0])


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None


def learner_iteration(sizes: Sequence[int] = (10, 50, 200, 400), method: str = "ppl",
                      repeats: int = 5, progress: Progress = None,
                      states: Sequence[tuple[int, dict]] | None = None) -> list[dict]:
    """One expert call at each archive size, for one method.

    One learner is grown to the largest size (unless its ``states`` are
    given) and each smaller size is measured from the state it had on the way.
    """
    if states is None:
        states = grow_states(method, sizes, progress=progress is not None)
    rows = []
    for size, state in states:
        rows.append(measure_iteration(method, size, state, repeats))
        if progress:
            progress(f"{method} archive {size}: {rows[-1]['seconds'] * 1e3:.1f} ms per call")
    return add_growth(rows)


def learner_iterations(sizes: Sequence[int], methods: Sequence[str] = LEARNER_METHODS,
                       repeats: int = 5, progress: Progress = None,
                       jobs: int | None = None, rounds: int | None = None) -> dict:
    """:func:`learner_iteration` for several methods: rows and a fitted exponent per method.

    The learners grow in parallel (one process per method: growing to a few
    hundred policies takes minutes), then every size is measured here, one
    at a time, so that no measurement shares the machine with another of ours.
    """
    from joblib import Parallel, delayed

    jobs = jobs or min(len(methods), os.cpu_count() or 1)
    if progress:
        progress(f"growing {', '.join(methods)} to {max(sizes)} policies with the oracle "
                 f"({jobs} processes) …")
    started = time.perf_counter()
    grown = Parallel(n_jobs=jobs)(delayed(grow_states)(method, sizes, progress=bool(progress),
                                                       rounds=rounds)
                                  for method in methods)
    growth_seconds = time.perf_counter() - started
    rows, exponents = [], {}
    for method, states in zip(methods, grown, strict=True):
        method_rows = learner_iteration(sizes, method, repeats, progress, states=states)
        exponents[method] = fitted_exponent(method_rows)
        rows += method_rows
    return {"rows": rows, "fitted_exponent": exponents, "growth_seconds": growth_seconds,
            "query_mode": "archive"}


def reproduce_wall_time(args: Sequence[str] = (), timeout: float = 3600) -> dict:
    """Wall time of ``prefpolicy reproduce`` (its defaults, or ``args``) in a fresh process,
    and the CPU time it and its workers used (less sensitive to a busy machine)."""
    import resource

    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-m", "prefpolicy.cli", "reproduce", *args,
                   "--out", os.path.join(tmp, "figure1")]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=tmp)
        seconds = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"prefpolicy reproduce failed ({proc.returncode}): "
                           f"{proc.stderr.strip()[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"arguments": " ".join(args) or "(defaults)", "seconds": seconds,
            "cpu_seconds": cpu, "cores": os.cpu_count()}


# ---------------------------------------------------------------------------- report
def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:,.1f}"


def _num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def markdown(results: dict) -> str:
    """The benchmark file linked from the README."""
    sim = results["simulator"]
    lines = ["# Benchmarks", "",
             "The full tables of the last benchmark run. Back to the [README](../README.md); "
             "the figures in brief are in [performance.md](performance.md).", "",
             "Written by `prefpolicy bench`; medians over repeats, one BLAS thread per process.",
             f"Machine: {results['machine']}.", "",
             "The machine's load average as the parts began, and the time into the bench: "
             "a load above the number of cores means other work shared the machine and "
             "slowed these figures.", "",
             "| when | s into the bench | 1 min | 5 min | 15 min |", "|---|---:|---:|---:|---:|"]
    elapsed = results.get("elapsed_seconds", {})
    for point, values in results.get("load_average", {}).items():
        cells = " | ".join(f"{v:.2f}" for v in values) if values else "– | – | –"
        at = f"{elapsed[point]:,.0f}" if point in elapsed else "–"
        lines.append(f"| {LOAD_POINTS.get(point, point)} | {at} | {cells} |")
    if "end" in elapsed:
        lines += ["", f"The whole bench took {elapsed['end'] / 60:.1f} minutes."]
    if results.get("speed"):
        at = results["speed"]
        first = at.get("start", {})
        last = at.get("end", first)
        lines += ["", "The machine's speed at the start and at the end (compare benches by these "
                  "before their figures): a pure-Python loop of 10⁶ additions in "
                  f"{first.get('python_loop_ms')} / {last.get('python_loop_ms')} ms, a 500 × 500 "
                  f"matrix product at {first.get('matmul_gflops')} / {last.get('matmul_gflops')} "
                  "GFlop/s on one thread."]
    lines += ["", "## Simulator", "",
              f"{sim['policy_months_per_second']:,.0f} policy-months per second "
              f"({sim['batch']} MLP policies × 12 months in {sim['seconds'] * 1e3:.2f} ms).", ""]
    learner = results["learner"]
    lines += ["## One expert call in the learner (fit J_t, then self-train the next policy)", "",
              "One learner per method grown by the oracle in `archive` mode (the whole "
              "archive ranked at every call, so C holds every pair), with a new session's "
              "settings (ppl-ei: 3200 rounds, the recommendation from evidence), measured at "
              "each size "
              f"on the way (growing took {learner['growth_seconds']:.0f} s, one process per "
              f"method); median of {learner['rows'][0]['repeats']} calls from the same state. "
              "k is the exponent in time ∝ archive^k between a size and the previous one.", "",
              "| method | archive | pairs in C | ms | × the smallest archive "
              "| × the previous size | k from the previous size |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for row in learner["rows"]:
        lines.append(f"| {row['method']} | {row['archive']} | {row['pairs']:,} | "
                     f"{_ms(row['seconds'])} | {_num(row['ratio_to_smallest'], 1)} | "
                     f"{_num(row['ratio_to_previous'], 1)} | "
                     f"{_num(row['exponent_from_previous'])} |")
    fitted = ", ".join(f"{m} {_num(k)}" for m, k in learner["fitted_exponent"].items())
    lines += ["", f"Exponent k fitted over all sizes (least squares on log–log): {fitted}."]
    if results.get("fit"):
        from .fit import markdown as fit_table

        lines += ["", "## RankSVM fit of problem (P)", "", fit_table(results["fit"])]
    if results.get("cohort"):
        from .cohort import markdown as cohort_table

        lines += ["", "## One expert call with a cohort of n patients", "",
                  cohort_table(results["cohort"])]
    if results.get("new_cohort"):
        from .cohort import new_cohort_markdown

        lines += ["", "## One expert call of a new cohort session", "",
                  new_cohort_markdown(results["new_cohort"])]
    if results.get("numerics"):
        from .numerics import markdown as numerics_table

        lines += ["", "## Portable against native numerics", "",
                  numerics_table(results["numerics"])]
    if results.get("kernel"):
        from .compiled import markdown as kernel_table

        lines += ["", "## The compiled rollout against numpy", "",
                  kernel_table(results["kernel"])]
    if results.get("api"):
        from .api import markdown as api_table

        lines += ["", "## REST API: answer → next query", "",
                  "An in-process app on a temporary SQLite file, ppl with the default "
                  f"self-training budget; median and p95 of {results['api'][0]['repeats']} "
                  "timed answers per row, each undone before the next (so the learner is "
                  "rebuilt for each), and of as many answers given in a row, as an expert "
                  "gives them (the server keeps the learner between them; the archive grows "
                  "by them, a policy per answer in archive and ranking modes), undone after.",
                  "",
                  api_table(results["api"])]
    if results.get("auth"):
        auth = results["auth"]
        lines += ["", "## Credentials", "",
                  f"Median of {auth['repeats']} in-process requests on a temporary SQLite file.",
                  "", "| request | ms |", "|---|---:|",
                  f"| `GET /api/health` (no credentials) | {auth['health_ms']:.2f} |",
                  f"| `GET /api/auth/me` with a Bearer token | {auth['token_ms']:.2f} |",
                  "| sign-in, right password (argon2 verify, a write) | "
                  f"{auth['login_ok_ms']:.1f} |",
                  f"| sign-in, wrong password | {auth['login_wrong_ms']:.1f} |"]
    if results.get("throughput"):
        from .load import throughput_markdown

        clients = results["throughput"][0]["clients"]
        lines += ["", f"## REST API under {clients} concurrent clients", "",
                  throughput_markdown(results["throughput"])]
    if results.get("jobs"):
        from .jobs import markdown as jobs_table

        lines += ["", "## Other users' answers while a replay or an import runs as a job", "",
                  jobs_table(results["jobs"])]
    if results.get("storage"):
        from .storage import markdown as storage_table

        lines += ["", "## Session storage", "", storage_table(results["storage"])]
    if results.get("reproduce"):
        rep = results["reproduce"]
        cpu = f", {rep['cpu_seconds']:.0f} CPU-seconds" if rep.get("cpu_seconds") else ""
        lines += ["", "## `prefpolicy reproduce`", "",
                  f"`prefpolicy reproduce` {rep['arguments']}: {rep['seconds']:.1f} s wall "
                  f"on {rep['cores']} cores{cpu} (one run, in a fresh process)."]
        for extra in results.get("reproduce_runs", []):
            cpu = f", {extra['cpu_seconds']:.0f} CPU-seconds" if extra.get("cpu_seconds") else ""
            lines.append(f"- {extra['seconds']:.1f} s wall{cpu}: {extra['note']}")
    return "\n".join(lines) + "\n"
