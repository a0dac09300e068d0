"""The compiled rollout against the numpy one (``prefpolicy bench``): nanoseconds per
policy-month for 1, 16 and 64 patients, the same policies and patients side by side in
one process.

It measures the rollout of `core/sim/compiled.py`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core.learn.config import LearnerConfig
from ..core.sim import compiled
from ..core.sim.cancer import CancerTreatment
from ..core.sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients
from ..core.sim.features import BinLayout
from ..core.sim.policy import random_params
from .timing import median_seconds

KERNEL_SIZES = (1, 16, 64)


def simulator(n: int, seed: int = 0):
    """The default patient (n = 1), or a cohort of n drawn as sessions draw them."""
    if n == 1:
        return CancerTreatment()
    return Cohort(draw_patients(n, DEFAULT_DISTRIBUTION, np.random.default_rng(seed)))


def rollout_rows(sizes: Sequence[int] = KERNEL_SIZES, policies: int | None = None,
                 repeats: int = 5, progress=None) -> list[dict]:
    """Per cohort size: ``policies`` random MLP policies (default: ppl-ei's offspring of
    one call) rolled out by numpy, by the kernel (the whole trajectories), and by the
    kernel as the proposal step runs it (cells and peaks only)."""
    policies = policies or LearnerConfig().budget
    theta = random_params(np.random.default_rng(1), policies)
    rows = []
    for n in sizes:
        env = simulator(n)
        env.rollout(theta[:2])  # untimed: the kernel's first call loads it
        months = policies * n * env.horizon
        numpy_s = median_seconds(lambda: env.rollout_numpy(theta), repeats)
        path_s = median_seconds(lambda: env.rollout(theta), repeats)
        cells_s = median_seconds(lambda: compiled.rollout(env, theta, path=False, cells=BinLayout(),
                                                        peaks=True), repeats)
        fast_s = median_seconds(lambda: compiled.rollout(env, theta, path=False, cells=BinLayout(),
                                                       peaks=True, fast=True), repeats)
        row = {"patients": n, "policies": policies, "policy_months": months,
               "numpy_ns": numpy_s / months * 1e9, "kernel_ns": path_s / months * 1e9,
               "offspring_ns": cells_s / months * 1e9, "fast_ns": fast_s / months * 1e9,
               "threads": compiled.THREADS,
               "repeats": repeats}
        row["kernel_ratio"] = row["kernel_ns"] / row["numpy_ns"]
        row["offspring_ratio"] = row["offspring_ns"] / row["numpy_ns"]
        row["fast_ratio"] = row["fast_ns"] / row["numpy_ns"]
        rows.append(row)
        if progress:
            progress(f"rollout of {policies} policies on {n} patients: numpy "
                     f"{row['numpy_ns']:.0f} ns, kernel {row['kernel_ns']:.0f} ns a policy-month")
    return rows


def markdown(rows: Sequence[dict]) -> str:
    first = rows[0]
    lines = [f"{first['policies']:,} random MLP policies (one ppl-ei call's offspring) × n "
             f"patients × 12 months; medians of {first['repeats']} rollouts, the kernel on "
             f"{first['threads']} thread(s). \"Offspring\" is the kernel as the proposal step "
             "runs it: only the cells visited and the peaks, no trajectories; \"fast\" the "
             "same with the vectorised tanh (rollout=\"fast\").", "",
             "| patients | numpy, ns a policy-month | kernel | × numpy | offspring | × numpy "
             "| fast offspring | × numpy |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        fast = (f"{row['fast_ns']:.1f} | {row['fast_ratio']:.3f}" if "fast_ns" in row
                else "– | –")
        lines.append(f"| {row['patients']} | {row['numpy_ns']:.1f} | {row['kernel_ns']:.1f} | "
                     f"{row['kernel_ratio']:.3f} | {row['offspring_ns']:.1f} | "
                     f"{row['offspring_ratio']:.3f} | {fast} |")
    return "\n".join(lines)
