"""What a clinician reads off a treatment: its peaks, a survival figure that separates
treatments, the reference treatment beside it, and the session's progress.

Survival follows the simulator's hazard model (:mod:`prefpolicy.core.sim.cancer`):
λ_t = exp(μ0 + μ1·W_t + μ2·M_t) per month, S_t = exp(−Σ_{k=1..t} λ_k).  With the
default μ0 = −4, μ1 = μ2 = 1, S at month 12 is near 0 for almost every treatment,
so the figure shown is S at a chosen month (6 by default, set per session), with
the restricted mean survival time: the expected months alive within the horizon,
∫_0^H S(t) dt by the trapezoid rule on the monthly curve.

A cohort's treatment (a stored trajectory with ``patients``: one list per patient)
is read the same way per patient; its figures are the means over the patients
(the mean survival curve is the cohort's survival), with the worst patient's
score beside the mean, and it is drawn as a fan: the median and the 10–90%
band of each month.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from functools import lru_cache

import numpy as np

from ..core.answers.sameness import TOLERANCE, practically_same
from ..core.learn.config import LearnerConfig
from ..core.model.evidence import FEW, can_stop, stop_chance
from ..core.sim.cancer import Trajectory, tail_mean
from .describe import cohort_treatment, treatment

SURVIVAL_MONTH = 6
BAND = (10, 50, 90)  # the percentiles of a cohort's fan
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


def is_cohort(trajectory: Mapping) -> bool:
    return "patients" in trajectory


def patient_course(trajectory: Mapping, k: int) -> dict:
    """Patient ``k``'s course of a cohort's treatment, as one patient's trajectory."""
    return {"month": trajectory["month"],
            **{name: trajectory[name][k] for name in ("tumor", "toxicity", "dose", "survival")}}


def _percentiles(trajectory: Mapping, name: str) -> np.ndarray:
    values = np.array([[np.nan if v is None else v for v in row] for row in trajectory[name]])
    return np.percentile(values, BAND, axis=0)


def central_course(trajectory: Mapping) -> Mapping:
    """The trajectory to draw as one line: a cohort's monthly median, else the trajectory."""
    if not is_cohort(trajectory):
        return trajectory
    out = {"month": trajectory["month"]}
    for name in ("tumor", "toxicity", "survival"):
        out[name] = _percentiles(trajectory, name)[1].tolist()
    out["dose"] = _percentiles(trajectory, "dose")[1][:-1].tolist() + [None]
    return out


def cohort_view(trajectory: Mapping, survival_month: int) -> dict | None:
    """A cohort's fan (10th, 50th, 90th percentiles by month), its worst patient and
    every patient's course and figures; None for one patient."""
    if not is_cohort(trajectory):
        return None
    band = {}
    for name in ("tumor", "toxicity", "dose", "survival"):
        low, mid, high = (row.tolist() for row in _percentiles(trajectory, name))
        if name == "dose":
            low, mid, high = low[:-1], mid[:-1], high[:-1]
        band[name] = {"p10": low, "p50": mid, "p90": high}
    patients = []
    for k in range(trajectory["patients"]):
        course = patient_course(trajectory, k)
        patients.append({"index": k, "tumor0": course["tumor"][0],
                         "toxicity0": course["toxicity"][0], "trajectory": course,
                         "outcome": _one_outcome(course, survival_month)})
    worst = max(range(len(patients)), key=lambda k: patients[k]["outcome"]["score"])
    return {"size": len(patients), "band": band, "worst": worst, "patients": patients}


def outcome(trajectory: Mapping, survival_month: int) -> dict:
    """The figures of one treatment (a stored trajectory), lower score better; for a
    cohort the means over its patients, and the worst patient's score."""
    if not is_cohort(trajectory):
        one = _one_outcome(trajectory, survival_month)
        return {**one, "patients": 1, "worst_score": one["score"], "tail_score": one["score"],
                "worst_patient": None, "tumor_free_share": None}
    each = [_one_outcome(patient_course(trajectory, k), survival_month)
            for k in range(trajectory["patients"])]
    scores = [o["score"] for o in each]
    worst = int(np.argmax(scores))

    def mean(name: str) -> float:
        return float(np.mean([o[name] for o in each]))

    return {"score": mean("score"), "peak_tumor": mean("peak_tumor"),
            "peak_toxicity": mean("peak_toxicity"), "final_tumor": mean("final_tumor"),
            "tumor_free_month": None, "survival_month": each[0]["survival_month"],
            "survival": mean("survival"), "survival_end": mean("survival_end"),
            "rmst": mean("rmst"), "patients": len(each),
            "worst_score": scores[worst], "worst_patient": worst,
            "tail_score": float(tail_mean(scores)),
            "tumor_free_share": float(np.mean([o["tumor_free_month"] is not None
                                               for o in each]))}


def _one_outcome(trajectory: Mapping, survival_month: int) -> dict:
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
        "survival_end": survival[-1],
        "rmst": float(sum((survival[t] + survival[t + 1]) / 2 for t in range(horizon))),
    }


def described(trajectory: Mapping, survival_month: int) -> dict:
    """:func:`outcome` with the sentence that says it."""
    out = outcome(trajectory, survival_month)
    if is_cohort(trajectory):
        return {**out, "summary": cohort_treatment(central_course(trajectory), out)}
    return {**out, "summary": treatment(trajectory, out)}


def reference_trajectory(config: Mapping, seed: int, reference: Mapping) -> dict | None:
    """The reference treatment's course for the session's patient or cohort (None: the
    session has none)."""
    if reference.get("kind") != "constant":
        return None
    env = LearnerConfig.from_dict(config).simulator(seed)
    return env.rollout_doses(np.full(env.horizon, float(reference["dose"]))).to_dict()


def reference_view(config: Mapping, seed: int, display: Mapping) -> dict | None:
    """The reference treatment as the views show it: a pure function of the session's
    config and seed and what it displays, kept for the last sessions asked (every
    query shows it).  The dict is shared between calls: read it, do not change it."""
    return _reference_view(json.dumps(config, sort_keys=True), seed,
                           json.dumps(display["reference"], sort_keys=True),
                           display["survival_month"])


@lru_cache(maxsize=256)
def _reference_view(config: str, seed: int, reference: str, survival_month: int
                    ) -> dict | None:
    display = {"reference": json.loads(reference), "survival_month": survival_month}
    config = json.loads(config)
    trajectory = reference_trajectory(config, seed, display["reference"])
    if trajectory is None:
        return None
    dose = display["reference"]["dose"]
    return {"kind": "constant", "dose": dose, "label": f"constant {dose:g}",
            "trajectory": central_course(trajectory),
            "outcome": described(trajectory, display["survival_month"]),
            "cohort": cohort_band(trajectory, display["survival_month"])}


def cohort_band(trajectory: Mapping, survival_month: int) -> dict | None:
    """:func:`cohort_view` without the patients (what a reference line needs)."""
    view = cohort_view(trajectory, survival_month)
    return None if view is None else {k: v for k, v in view.items() if k != "patients"}


def progress(best_after: Sequence[int], planned: int) -> dict:
    """Where a session stands: ``best_after[k]`` is the best policy after k answers
    (k = 0 … n)."""
    n = len(best_after) - 1
    changed = max((k for k in range(1, n + 1) if best_after[k] != best_after[k - 1]), default=0)
    return progress_since(n, changed, planned)


def progress_since(n: int, changed: int, planned: int) -> dict:
    """Where a session stands after ``n`` answers, the best policy last changed
    by answer ``changed`` (0 if never)."""
    since = n - changed
    return {"n_answers": n, "planned_answers": planned, "done": n >= planned,
            "answers_since_better": since,
            "stale": since >= STALE_AFTER}


def recommended(summary: Mapping) -> int:
    """The policy a summary recommends (one stored before the key: its best)."""
    return int(summary.get("recommended", summary["best"]))


def stop_advice(summary: Mapping) -> dict | None:
    """Whether the clinician can stop, from the posterior (``ppl-ei``; None for other
    methods and summaries stored before the figure): the chance that the next
    :data:`~prefpolicy.core.model.evidence.FEW` proposals find a better treatment, and how
    sure the recommendation is (:func:`~prefpolicy.core.model.evidence.can_stop`)."""
    p = summary.get("improvement_chance")
    if p is None or summary["query"]["step"] != 0:
        return None
    chance, confidence = stop_chance(p), summary.get("confidence")
    percent = max(1, round(100 * chance)) if chance >= 0.005 else 0
    said = "below 1%" if percent == 0 else f"about {percent}%"
    stop = can_stop(chance, confidence)
    if stop:
        text = (f"You can stop: the chance that the next {FEW} treatments include a better "
                f"one is {said}. You may go on answering.")
    elif can_stop(chance, None):
        text = (f"The chance that the next {FEW} treatments include a better one is {said}, "
                f"but your answers do not yet agree on the best: answering on is advised.")
    else:
        text = f"The chance that the next {FEW} treatments include a better one is {said}."
    return {"can_stop": stop, "chance": chance, "few": FEW, "text": text}


def confidence_text(confidence: float | None, n_shown: int) -> str | None:
    """How sure the recommendation is, in words (None: no figure)."""
    if confidence is None:
        return None
    percent = min(99, max(1, round(100 * confidence)))
    return (f"From all your answers, the probability that this is the best of the "
            f"{n_shown} treatments shown is about {percent}%.")


def as_trajectory(trajectory: Mapping) -> Trajectory:
    """A stored trajectory (``Trajectory.to_dict``) as the core's, a batch of one."""
    cohort = is_cohort(trajectory)
    dose = [row[:-1] for row in trajectory["dose"]] if cohort else trajectory["dose"][:-1]
    def one(values: object) -> np.ndarray:
        return np.asarray([values], dtype=float)

    return Trajectory(one(trajectory["tumor"]), one(trajectory["toxicity"]), one(dose),
                      one(trajectory["survival"]), cohort=cohort)


def alike(shown: Sequence[tuple[int, Mapping]], tolerance: float | None) -> dict[int, int]:
    """For each shown treatment (id, stored trajectory) practically the same as one
    shown before it in the list, that one's id (the session's tolerance, else the
    default one)."""
    tol = TOLERANCE if tolerance is None else float(tolerance)
    if len(shown) < 2:
        return {}
    parts = [as_trajectory(traj) for _, traj in shown]
    def joined(name: str) -> np.ndarray:
        return np.concatenate([getattr(t, name) for t in parts])

    batch = Trajectory(joined("tumor"), joined("toxicity"), joined("dose"), joined("survival"),
                       cohort=parts[0].cohort)
    same = np.tril(practically_same(batch, batch, tol), k=-1)  # each against those before
    ids = [pid for pid, _ in shown]
    return {ids[k]: ids[int(np.argmax(same[k]))] for k in np.flatnonzero(same.any(axis=1))}


COVERAGE_CAVEAT = ("The policy was learned only along the paths of the treatments shown in this "
                   "session; in the states they never reached its dose is an extrapolation, "
                   "and a policy learned on one patient may treat others worse than a constant "
                   "dose.")


def coverage(trajectories: Sequence[Mapping], tumor: np.ndarray,
             toxicity: np.ndarray) -> dict:
    """Which points of a (toxicity, tumor) grid the session's treatments visited: a point
    is visited when a month of some treatment (of some patient) lies within one grid step
    of it, either way.  Rows follow toxicity, columns tumor, as the dose map."""
    states = []
    for traj in trajectories:
        m, w = np.asarray(traj["tumor"], float), np.asarray(traj["toxicity"], float)
        states.append(np.stack([m.ravel(), w.ravel()], axis=1))
    points = np.concatenate(states) if states else np.empty((0, 2))
    step_m = tumor[1] - tumor[0] if len(tumor) > 1 else 1.0
    step_w = toxicity[1] - toxicity[0] if len(toxicity) > 1 else 1.0
    # Each state marks the grid points around it; states off the grid mark none.
    cols = np.rint(points[:, 0] / step_m).astype(np.int64)
    rows = np.rint(points[:, 1] / step_w).astype(np.int64)
    visited = np.zeros((len(toxicity), len(tumor)), dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = rows + dr, cols + dc
            inside = (r >= 0) & (r < len(toxicity)) & (c >= 0) & (c < len(tumor))
            visited[r[inside], c[inside]] = True
    return {"visited": visited.tolist(), "share": float(visited.mean()),
            "tumor": ([float(points[:, 0].min()), float(points[:, 0].max())]
                      if len(points) else None),
            "toxicity": [float(points[:, 1].min()), float(points[:, 1].max())]
            if len(points) else None,
            "states": int(len(points)), "text": COVERAGE_CAVEAT}
