"""What portable numerics cost (``prefpolicy bench``): one expert call of a new session,
portable against native numerics, side by side in one run.

A session's calls are timed from the same state in each numerics (the state grown with
it), with the settings the service gives a new session: ppl-ei with one patient (its
35,200 offspring) and on a drawn cohort of 16; and, for one patient, the same
policy-months rolled out plainly in numpy (the kernel issue's goal: a call at most 0.4 ×
that).
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..core.answers.experts import OracleExpert
from ..core.learn.learner import LearnerConfig
from ..core.numerics.arithmetic import NATIVE
from ..core.sim.cancer import CancerTreatment
from ..core.sim.policy import random_params
from ..service.checks import learner_config
from .cohort import grown
from .timing import median_seconds, tell_seconds

NAMES = ("native", "portable")
# The session kinds timed: (label, cohort size or None).
KINDS = (("one patient", None), ("cohort of 16", 16))


def new_session_config(cohort: int | None, query_mode: str = "pair") -> LearnerConfig:
    """The config the service gives a new ppl-ei session (one patient or a drawn cohort)."""
    return learner_config(method="ppl-ei", query_mode=query_mode, ranking_size=4,
                          patient={}, settings={},
                          cohort={"size": int(cohort)} if cohort else None)


def numerics_calls(kinds: Sequence[tuple[str, int | None]] = KINDS, calls: int = 10,
                   repeats: int = 3, quick: bool = False, progress=None) -> list[dict]:
    """Per kind: one call's median seconds in native and in portable numerics (timed in
    turn, one of each a repeat, so that the machine's load falls on both alike), the
    ratio, and for one patient numpy's own rollout of the call's offspring."""
    rows = []
    for label, cohort in kinds:
        config = new_session_config(cohort)
        if quick:
            config = replace(config, rounds=20, simulate=4 if config.simulate else None)
        row: dict = {"kind": label, "patients": cohort or 1, "offspring": config.budget,
                     "repeats": repeats}
        states = {}
        for name in NAMES:
            learner = grown(replace(config, numerics=name), calls)
            answer = OracleExpert().answer(learner.ask())
            states[name] = (learner.state_dict(), answer)
            tell_seconds(*states[name], 1)  # untimed: first-call set-up
        times: dict[str, list[float]] = {name: [] for name in NAMES}
        plain: list[float] = []
        theta = random_params(np.random.default_rng(0), config.budget)
        numpy_env = CancerTreatment().using(NATIVE)  # numpy's own tanh and exp
        for _ in range(repeats):
            for name in NAMES:
                times[name] += tell_seconds(*states[name], 1)
            if cohort is None:  # in the same turn, so that the load falls on all alike
                plain.append(median_seconds(lambda: numpy_env.rollout_numpy(theta), 1))
        for name in NAMES:
            row[name] = statistics.median(times[name])
        row["ratio"] = row["portable"] / row["native"]
        if cohort is None:
            row["plain_rollout"] = statistics.median(plain)
            row["portable_to_plain"] = row["portable"] / row["plain_rollout"]
        rows.append(row)
        if progress:
            progress(f"{label}: native {row['native'] * 1e3:.0f} ms, portable "
                     f"{row['portable'] * 1e3:.0f} ms a call ({row['ratio']:.2f} ×)")
    return rows


def markdown(rows: Sequence[dict]) -> str:
    lines = ["One expert call of a new ppl-ei session (the service's settings, pair mode, "
             f"after 10 policies), median of {rows[0]['repeats'] if rows else 0} repeats "
             "from the same state, timed in turn (the plain rollout in the same turns), "
             "in native "
             "numerics (numpy's, scipy's and the BLAS's: what sessions stored before the "
             "setting compute with) and portable ones (the same bits on every machine: "
             "what new sessions compute with); for one patient, the call against the same "
             "policy-months rolled out plainly in numpy (numpy's tanh and exp).", "",
             "| session | offspring | native, ms | portable, ms | portable × native | "
             "portable × plain numpy rollout |", "|---|---:|---:|---:|---:|---:|"]
    for row in rows:
        plain = row.get("portable_to_plain")
        lines.append(f"| {row['kind']} | {row['offspring']:,} | {row['native'] * 1e3:,.1f} | "
                     f"{row['portable'] * 1e3:,.1f} | {row['ratio']:.2f} | "
                     f"{'' if plain is None else f'{plain:.2f}'} |")
    return "\n".join(lines)
