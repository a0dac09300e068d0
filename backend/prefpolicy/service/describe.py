"""A treatment and a learned utility in plain words, for the pages and the exports.

"full dose in months 0–1, then low dose, about 0.3–0.4, in months 2–11; tumor 0 by
month 3; peak toxicity 1.95; survival 0.31 at month 6 and 0.02 at month 12, the end,
8.9 of 12 months alive on average."
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np

from ..core.sim.features import BinLayout

# Doses within this of a run's first dose belong to the run.
STEP = 0.1


def _months(a: int, b: int) -> str:
    return f"month {a}" if a == b else f"months {a}–{b}"


# A dose's phase, in the words a clinician uses: the first whose floor it reaches.
PHASES = ((0.9, "full"), (0.7, "high"), (0.4, "moderate"), (0.1, "low"), (0.0, "no"))
# Schedules of more phases than this are told as a trend instead.
MAX_PHASES = 4


def _phase(x: float) -> str:
    return next(name for floor, name in PHASES if x >= floor)


def _phase_words(name: str, values: list[float], a: int, b: int) -> str:
    if name in ("full", "no"):
        return f"{name} dose in {_months(a, b)}"
    lo, hi = f"{min(values):.1f}", f"{max(values):.1f}"
    about = lo if lo == hi else f"{lo}–{hi}"
    return f"{name} dose, about {about}, in {_months(a, b)}"


def schedule(doses: Sequence[float | None]) -> str:
    """The dose schedule in words: its phases (full, high, moderate, low or no dose, with
    their months), or, past four phases, its runs of about the same dose or its trend."""
    d = [float(x) for x in doses if x is not None]
    if not d:
        return "no dose"
    phases: list[list] = []  # [name, first month, last month, doses]
    for t, x in enumerate(d):
        name = _phase(x)
        if phases and phases[-1][0] == name:
            phases[-1][2] = t
            phases[-1][3].append(x)
        else:
            phases.append([name, t, t, [x]])
    if len(phases) <= MAX_PHASES:
        return ", then ".join(_phase_words(name, values, a, b) for name, a, b, values in phases)
    return _runs(d)


def _runs(d: list[float]) -> str:
    """Runs of about the same dose, or a trend."""
    runs: list[list] = []  # [first month, last month, doses]
    for t, x in enumerate(d):
        if runs and abs(x - runs[-1][2][0]) <= STEP / 2:
            runs[-1][1] = t
            runs[-1][2].append(x)
        else:
            runs.append([t, t, [x]])
    level = [sum(r[2]) / len(r[2]) for r in runs]
    if len(runs) <= 3:
        parts = [f"about {v:.1f} in {_months(a, b)}"
                 for (a, b, _), v in zip(runs, level, strict=True)]
        return parts[0] + "".join(f", then {p.removeprefix('about ')}" for p in parts[1:])
    first, last = runs[0], runs[-1]
    # In plain Python: numpy's overhead on a dozen numbers is most of the time here.
    steps = [b - a for a, b in itertools.pairwise(level)]
    start = f"about {level[0]:.1f} in {_months(first[0], first[1])}, then "
    if all(s < 0 for s in steps) or all(s > 0 for s in steps):
        trend = "tapering" if steps[0] < 0 else "rising"
        return f"{start}{trend} to {level[-1]:.1f} by month {last[0]}"
    return (f"{start}varying between {min(d):.1f} and {max(d):.1f}, ending at "
            f"{level[-1]:.1f} in {_months(last[0], last[1])}")


def outcome_words(out: Mapping, horizon: int) -> str:
    """What the treatment does: the tumor, the peak toxicity, the survival figure."""
    if out["tumor_free_month"] is not None:
        tumor = f"tumor 0 by month {out['tumor_free_month']}"
    else:
        tumor = f"tumor {out['final_tumor']:.2f} at month {horizon} (peak {out['peak_tumor']:.2f})"
    end = (f" and {out['survival_end']:.2f} at month {horizon}, the end"
           if "survival_end" in out and out["survival_month"] < horizon else "")
    return (f"{tumor}; peak toxicity {out['peak_toxicity']:.2f}; survival "
            f"{out['survival']:.2f} at month {out['survival_month']}{end}, {out['rmst']:.1f} of "
            f"{horizon} months alive on average")


def treatment(trajectory: Mapping, out: Mapping) -> str:
    """A whole treatment in one sentence."""
    return f"{schedule(trajectory['dose'])}; {outcome_words(out, len(trajectory['tumor']) - 1)}"


def cohort_treatment(median: Mapping, out: Mapping) -> str:
    """A cohort's treatment in one sentence: the median schedule and the cohort's figures."""
    horizon = len(median["tumor"]) - 1
    n = out["patients"]
    return (f"median dose {schedule(median['dose'])}; over {n} patients: mean peak "
            f"{out['score']:.2f}, worst fifth {out['tail_score']:.2f}, worst patient "
            f"{out['worst_score']:.2f} (patient {out['worst_patient'] + 1}); tumor 0 within "
            f"{horizon} months for {round(out['tumor_free_share'] * n)} of {n}; mean survival "
            f"{out['survival']:.2f} "
            f"at month {out['survival_month']}, {out['rmst']:.1f} of {horizon} months alive "
            f"on average")


def comparison(out: Mapping, reference: Mapping | None) -> str | None:
    """The recommendation beside the reference: "peak 2.41 vs 2.74 for constant 0.5"."""
    if reference is None:
        return None
    ref = reference["outcome"]
    verdict = ("better than" if out["score"] < ref["score"] else
               "the same as" if out["score"] == ref["score"] else "worse than")
    mean = "mean " if out.get("patients", 1) > 1 else ""
    worst = (f"; worst fifth {out['tail_score']:.2f} vs {ref['tail_score']:.2f}; worst "
             f"patient {out['worst_score']:.2f} vs {ref['worst_score']:.2f}" if mean else "")
    return (f"{mean}peak {out['score']:.2f} vs {ref['score']:.2f} for {reference['label']} "
            f"({verdict} the reference){worst}; {mean}survival at month "
            f"{out['survival_month']} {out['survival']:.2f} vs {ref['survival']:.2f}")


def utility_regions(weights: Sequence[float] | None, layout: BinLayout, top: int = 3) -> list[dict]:
    """The cells J_t rewards and penalises most: where the state is, what dose, and the weight.

    A cell's weight is what one month spent there adds to J_t (its feature is the
    fraction of months spent in it), so the largest weights are what the learner
    has come to prefer and the most negative what it avoids.
    """
    if weights is None:
        return []
    w = np.asarray(weights, dtype=float)
    if not np.any(w):
        return []
    tumor, toxicity, dose = layout.labels("tumor"), layout.labels("toxicity"), layout.labels("dose")
    order = np.argsort(-w, kind="stable")
    picked = [i for i in order[:top] if w[i] > 0] + [i for i in order[::-1][:top] if w[i] < 0]
    out = []
    for i in picked:
        a, b, c = (int(v) for v in layout.cell(int(i)))
        kind = "rewards" if w[i] > 0 else "penalises"
        out.append({"kind": kind, "weight": float(w[i]), "tumor": tumor[a],
                    "toxicity": toxicity[b], "dose": dose[c],
                    "text": f"J_t {kind} a dose of {dose[c]} while tumor is {tumor[a]} and "
                            f"toxicity {toxicity[b]}"})
    return out
