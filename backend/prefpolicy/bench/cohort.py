"""The cost of a cohort (``prefpolicy bench``): one expert call with n patients per policy.

Self-training simulates every offspring on every patient, so an expert call should
grow linearly in n; the table gives the time per call and the time per patient.

It measures the calls on a cohort of `core/sim/cohort.py`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from ..core.answers.experts import OracleExpert
from ..core.learn.defaults import SEARCHES
from ..core.learn.learner import Learner, LearnerConfig
from ..core.learn.table import reads
from ..core.numerics.normal import standard_normal
from ..core.sim.policy import N_PARAMS, random_params
from ..service.session_settings import NEW_COHORT_SETTINGS, NEW_SESSION_SETTINGS
from .timing import measure_iteration, median_seconds

COHORT_SIZES = (1, 16, 64)


def cohort_calls(sizes: Sequence[int] = COHORT_SIZES, method: str = "ppl-ei", calls: int = 10,
                 repeats: int = 3, progress=None) -> list[dict]:
    """One expert call (archive mode: every answer places a policy, the method's default
    budget) after ``calls`` policies,
    with a cohort of each size (1: the one default patient, no cohort); for ppl-ei also
    with ``rollout="fast"`` (the vectorised tanh), from a session grown the same way."""
    rows = []
    for n in sizes:
        row = None
        fast = reads(LearnerConfig(method=method), "rollout")  # the methods that read it
        for rollout in ("exact", "fast") if fast else ("exact",):
            config = LearnerConfig(method=method, query_mode="archive", rollout=rollout,
                                   cohort={} if n == 1 else {"size": int(n)})
            learner = grown(config, calls)
            measured = measure_iteration(method, calls, learner.state_dict(), repeats)
            if row is None:
                row = measured
            else:
                row["fast_seconds"] = measured["seconds"]
        row["patients"] = int(n)
        # The same policy-months (the call's offspring) rolled out plainly in numpy.
        theta = random_params(np.random.default_rng(0), config.budget)
        row["plain_rollout_seconds"] = median_seconds(
            lambda: learner.env.rollout_numpy(theta), repeats)
        row["ratio_to_plain"] = row["seconds"] / row["plain_rollout_seconds"]
        # ppl-ei's normal draws of its offspring (numpy's values, compiled), which the
        # bit-for-bit rule fixes.
        rng = np.random.default_rng(0)
        row["draws_seconds"] = median_seconds(
            lambda: standard_normal(rng, (config.budget, N_PARAMS)), repeats)
        row["draws_ratio_to_plain"] = row["draws_seconds"] / row["plain_rollout_seconds"]
        if "fast_seconds" in row:
            row["fast_ratio_to_plain"] = row["fast_seconds"] / row["plain_rollout_seconds"]
        rows.append(row)
        if progress:
            progress(f"{method} with {n} patients: {row['seconds'] * 1e3:.1f} ms per call")
    first = rows[0]["seconds"] / rows[0]["patients"] if rows else 0.0
    for row in rows:
        per_patient = row["seconds"] / row["patients"]
        row["seconds_per_patient"] = per_patient
        row["per_patient_ratio"] = per_patient / first if first > 0 else None
    return rows


def grown(config: LearnerConfig, calls: int) -> Learner:
    """A learner of ``config`` (seed 0) answered by the oracle until ``calls`` calls."""
    learner, oracle = Learner(config, seed=0), OracleExpert()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        while learner.n_calls < calls:
            learner.tell(oracle.answer(learner.ask()))
    return learner


def new_cohort_calls(sizes: Sequence[int] = (16, 64), calls: int = 10, repeats: int = 3,
                     progress=None) -> list[dict]:
    """One expert call of a new ppl-ei session on a drawn cohort of each size (archive
    mode, the settings the service gives it), and the same call with the self-training's
    other search, from a session grown the same way."""
    settings = {**NEW_SESSION_SETTINGS["ppl-ei"], **NEW_COHORT_SETTINGS["ppl-ei"]}
    rows = []
    for n in sizes:
        row = {"patients": int(n), "simulate": settings.get("simulate"),
               "default": settings.get("search", "sample")}
        for search in SEARCHES:
            config = LearnerConfig(method="ppl-ei", query_mode="archive",
                                   cohort={"size": int(n)}, **{**settings, "search": search})
            learner = grown(config, calls)
            row[search] = measure_iteration("ppl-ei", calls, learner.state_dict(),
                                            repeats)["seconds"]
        rows.append(row)
        if progress:
            progress(f"a new cohort session with {n} patients: "
                     f"{row[row['default']] * 1e3:.1f} ms per call")
    return rows


def new_cohort_markdown(rows: Sequence[dict]) -> str:
    lines = ["A new ppl-ei session on a drawn cohort (the service's settings for one: J_t on "
             f"each patient's peak, the offspring scored on {rows[0]['simulate']} patients "
             "simulated apart, search "
             f"\"{rows[0]['default']}\"), one call in archive mode after 10 policies, median "
             "of the repeats from the same state; and the same call with the self-training's "
             "other search.", "",
             "| patients shown | search=\"sample\", ms | search=\"cma\", ms | cma × sample |",
             "|---:|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row['patients']} | {row['sample'] * 1e3:,.1f} | "
                     f"{row['cma'] * 1e3:,.1f} | {row['cma'] / row['sample']:.2f} |")
    return "\n".join(lines)


def markdown(rows: Sequence[dict]) -> str:
    lines = [f"{rows[0]['method']} in archive mode with its default self-training budget, after "
             f"{rows[0]['archive']} policies; median of {rows[0]['repeats']} calls from the same "
             "state.  Linear growth in n keeps the time per patient flat.  \"Plain rollout\" "
             "is numpy's rollout of as many random policies as the call's offspring on the "
             "same patients, in the same process: what the call would cost if it only "
             "simulated, month by month in numpy.  \"Fast\": the same call with "
             "rollout=\"fast\" (the vectorised tanh, new sessions' setting).  \"Draws\": "
             "the offspring's normal draws alone (numpy's values, compiled: "
             "core/numerics/normal.py; part of every call, a session's bits depend on them).", "",
             "| patients | ms per call | ms per patient | per patient, × one patient's "
             "| plain rollout, ms | call × plain rollout | fast, ms per call "
             "| fast × plain rollout | draws, ms | draws × plain rollout |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        ratio = "–" if row["per_patient_ratio"] is None else f"{row['per_patient_ratio']:.2f}"
        plain = row.get("plain_rollout_seconds")
        plain_cells = ("– | –" if plain is None else
                       f"{plain * 1e3:,.1f} | {row['ratio_to_plain']:.3f}")
        fast = row.get("fast_seconds")
        fast_cells = ("– | –" if fast is None or plain is None else
                      f"{fast * 1e3:,.1f} | {row['fast_ratio_to_plain']:.3f}")
        draws = row.get("draws_seconds")
        draw_cells = ("– | –" if draws is None or plain is None else
                      f"{draws * 1e3:,.2f} | {row['draws_ratio_to_plain']:.3f}")
        lines.append(f"| {row['patients']} | {row['seconds'] * 1e3:,.1f} | "
                     f"{row['seconds_per_patient'] * 1e3:,.2f} | {ratio} | {plain_cells} | "
                     f"{fast_cells} | {draw_cells} |")
    return "\n".join(lines)
