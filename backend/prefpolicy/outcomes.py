"""What a clinician reads off a treatment: its peaks, a survival figure that separates
treatments, the reference treatment beside it, and the session's progress.

Survival follows the simulator's hazard model (:mod:`prefpolicy.core.cancer`):
λ_t = exp(μ0 + μ1·W_t + μ2·M_t) per month, S_t = exp(−Σ_{k=1..t} λ_k).  With the
default μ0 = −4, μ1 = μ2 = 1, S at month 12 is near 0 for almost every treatment,
so the figure shown is S at a chosen month (6 by default, set per session), with
the restricted mean survival time: the expected months alive within the horizon,
∫_0^H S(t) dt by the trapezoid rule on the monthly curve.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .core.cancer import CancerTreatment
from .describe import treatment

SURVIVAL_MONTH = 6
REFERENCE_DOSE = 0.5
PLANNED_ANSWERS = 30
MAX_PLANNED = 1000
# "No better treatment found in the last N answers" is said from this many on.
STALE_AFTER = 5


def display_settings(display: Mapping | None, horizon: int) -> dict:
    """A session's display settings, the defaults filled in (a session from before has none)."""
    given = dict(display or {})
    return {
        "survival_month": min(int(given.get("survival_month", SURVIVAL_MONTH)), horizon),
        "reference": dict(given.get("reference") or {"kind": "constant", "dose": REFERENCE_DOSE}),
        "planned_answers": int(given.get("planned_answers", PLANNED_ANSWERS)),
    }


def outcome(trajectory: Mapping, survival_month: int) -> dict:
    """The figures of one treatment (a stored trajectory), lower score better."""
    tumor, toxicity = trajectory["tumor"], trajectory["toxicity"]
    survival = trajectory["survival"]
    horizon = len(tumor) - 1
    month = min(int(survival_month), horizon)
    cleared = next((t for t, m in enumerate(tumor) if m == 0), None)
    return {
        "score": max(max(tumor), max(toxicity)),
        "peak_tumor": max(tumor),
        "peak_toxicity": max(toxicity),
        "final_tumor": tumor[-1],
        "tumor_free_month": cleared,
        "survival_month": month,
        "survival": survival[month],
        "rmst": float(sum((survival[t] + survival[t + 1]) / 2 for t in range(horizon))),
    }


def described(trajectory: Mapping, survival_month: int) -> dict:
    """:func:`outcome` with the sentence that says it."""
    out = outcome(trajectory, survival_month)
    return {**out, "summary": treatment(trajectory, out)}


def reference_trajectory(patient: Mapping, reference: Mapping) -> dict | None:
    """The reference treatment's course for this patient (None: the session has none)."""
    if reference.get("kind") != "constant":
        return None
    env = CancerTreatment(**patient)
    return env.rollout_doses(np.full(env.horizon, float(reference["dose"]))).to_dict()


def reference_view(patient: Mapping, display: Mapping) -> dict | None:
    trajectory = reference_trajectory(patient, display["reference"])
    if trajectory is None:
        return None
    dose = display["reference"]["dose"]
    return {"kind": "constant", "dose": dose, "label": f"constant {dose:g}",
            "trajectory": trajectory, "outcome": described(trajectory, display["survival_month"])}


def progress(best_after: Sequence[int], planned: int) -> dict:
    """Where a session stands: ``best_after[k]`` is the best policy after k answers
    (k = 0 … n)."""
    n = len(best_after) - 1
    changed = max((k for k in range(1, n + 1) if best_after[k] != best_after[k - 1]), default=0)
    since = n - changed
    return {"n_answers": n, "planned_answers": planned, "done": n >= planned,
            "answers_since_better": since,
            "stale": since >= STALE_AFTER}
