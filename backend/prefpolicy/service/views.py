"""What the API shows of a session, a query and a policy, built from stored rows."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from contextlib import closing

from scipy import special

from ..core.learn.config import LearnerConfig
from ..core.sim.cancer import CancerTreatment
from ..store import Repository
from ..store.models import PolicyRow, SessionRow
from .describe import comparison
from .outcomes import (
    alike,
    central_course,
    cohort_view,
    confidence_text,
    described,
    display_settings,
    progress_since,
    recommended,
    reference_view,
    stop_advice,
)


def labels(n: int) -> list[str]:
    """A, B, …, Z, AA, AB, …: neutral names, so that a label reveals nothing of a policy."""
    out = []
    for k in range(n):
        name, k = "", k + 1
        while k:
            k, r = divmod(k - 1, 26)
            name = chr(65 + r) + name
        out.append(name)
    return out


def session_view(row: SessionRow, summary: Mapping) -> dict:
    config = row.config
    env = CancerTreatment(**config["patient"])
    # The initial state always, the model's parameters where the session changed them.
    patient = {"tumor0": env.tumor0, "toxicity0": env.toxicity0,
               **{k: v for k, v in config["patient"].items() if k != "horizon"}}
    return {
        "id": row.id, "name": row.name, "created_at": row.created_at, "seed": row.seed,
        "method": config["method"], "query_mode": config["query_mode"],
        "ranking_size": config["ranking_size"],
        "patient": patient, "horizon": env.horizon, "expert": row.expert,
        "start": start_view(config), "config": config, "display": display_of(row),
        "n_answers": summary["n_answers"], "n_calls": summary["n_calls"],
        "n_comparisons": summary["n_comparisons"], "best": summary["best"],
        "open_query_id": summary["n_answers"] + 2 * row.undos, "cohort": cohort_of(row),
    }


def cohort_of(row: SessionRow) -> dict | None:
    """The session's cohort, its patients written out (drawn from the seed), or None."""
    if not row.config.get("cohort"):
        return None
    patients = LearnerConfig.from_dict(row.config).cohort_patients(row.seed)
    assert patients is not None  # the config has a cohort
    return {"size": len(patients), "spec": row.config["cohort"], "patients": patients}


def treatment_view(trajectory: Mapping, display: Mapping) -> dict:
    """What every view shows of a treatment: the line to draw (a cohort's median), its
    figures, and for a cohort the fan and every patient."""
    return {"trajectory": central_course(trajectory), "outcome": outcome_view(trajectory, display),
            "cohort": cohort_view(trajectory, display["survival_month"])}


def display_of(row: SessionRow) -> dict:
    """What the session's pages show, the defaults filled in."""
    return display_settings(row.display, CancerTreatment(**row.config["patient"]).horizon)


def progress_view(repo: Repository, row: SessionRow, n_answers: int, display: Mapping) -> dict:
    """Progress after ``n_answers`` answers (a replayed response shows it as it was)."""
    return progress_since(n_answers, repo.best_change(row.id, n_answers),
                          display["planned_answers"])


def outcome_view(trajectory: Mapping, display: Mapping) -> dict:
    """A treatment's figures, with the sentence that says them."""
    return described(trajectory, display["survival_month"])


def seen_before(latest_first: Iterable, since: Mapping[int, int]) -> dict[int, dict]:
    """For each policy of ``since`` shown by an earlier query: the last one, and its rank there.

    ``latest_first`` holds (seq, query id, ranking, shown) of the earlier
    answers, the latest first; ``since`` maps each policy to the answers given
    when it was proposed, before which no answer can show it.  The search stops
    once every policy is found or proposed later than the answers left.
    """
    seen: dict[int, dict] = {}
    for seq, query_id, ranking, shown in latest_first:
        if all(pid in seen or seq < first for pid, first in since.items()):
            break
        above = 0  # a tie shares its place: 1, 2, 2, 4
        for level in ranking:
            for pid in level:
                if pid in since and pid not in seen:
                    seen[pid] = {"query_id": query_id, "seq": seq, "rank": above + 1,
                                 "of": len(shown)}
            above += len(level)
    return seen


def shown_view(pids: Sequence[int], best: int) -> list[dict]:
    roles = ["candidate" if k == 0 else "best" if pid == best else "archive"
             for k, pid in enumerate(pids)]
    return [{"id": pid, "label": label, "role": role}
            for pid, label, role in zip(pids, labels(len(pids)), roles, strict=True)]


def query_view(repo: Repository, row: SessionRow, summary: Mapping, *,
               query_id: int | None = None) -> dict:
    """The query open after ``summary``'s answers as shown: trajectories come from the
    store, as first demonstrated.  Its id is ``query_id``, by default the open query's
    (``summary`` the latest); the summary's own ``query.id`` is its log position."""
    query = summary["query"]
    if query_id is None:
        query_id = summary["n_answers"] + 2 * row.undos
    stored = repo.shown(row.id, query["policies"])
    display = display_of(row)
    # In archive mode every policy is shown every time: "seen before" would say nothing.
    seen = {}
    if query["kind"] != "archive":
        with closing(repo.shown_rankings(row.id, query["id"], query["policies"])) as earlier:
            seen = seen_before(earlier, {pid: stored[pid].first_seq for pid in query["policies"]})
    # The candidate first, then the others as shown: each said to be practically the
    # same as the first one before it that it is.
    same = alike([(pid, stored[pid].trajectory) for pid in query["policies"]],
                 row.config.get("tolerance"))
    asked = row.config["ranking_size"]
    explain = None
    if query["kind"] == "ranking" and len(query["policies"]) < asked:
        explain = (f"Only {len(query['policies'])} treatments have been demonstrated so far; "
                   f"rankings show up to {asked} once there are more.")
    return {
        "session_id": row.id, "id": query_id, "kind": query["kind"], "step": query["step"],
        "candidate": query["candidate"], "best": summary["best"],
        "n_answers": summary["n_answers"], "n_calls": summary["n_calls"],
        "n_comparisons": summary["n_comparisons"], "conflicts": summary["conflicts"],
        "recommended": recommended(summary),
        "policies": [{**shown, **treatment_view(stored[shown["id"]].trajectory, display),
                      "seen": seen.get(shown["id"]), "same_as": same.get(shown["id"])}
                     for shown in shown_view(query["policies"], summary["best"])],
        "stop": stop_advice(summary),
        "reference": reference_view(row.config, row.seed, display),
        "progress": progress_view(repo, row, summary["n_answers"], display),
        "explain": explain,
        # What an undo names: the query whose answer it would drop.
        "last_query_id": repo.stored_answer(row.id, summary["n_answers"] - 1).query_id
        if summary["n_answers"] else None,
    }


def recommendation_view(repo: Repository, row: SessionRow, policy: PolicyRow,
                        summary: Mapping) -> dict:
    """The recommended policy's figures, in words, beside the reference treatment; how
    sure the recommendation is, and whether the clinician can stop."""
    display = display_of(row)
    shown = treatment_view(policy.trajectory, display)
    reference = reference_view(row.config, row.seed, display)
    confidence = summary.get("confidence")
    return {**shown, "reference": reference, "comparison": comparison(shown["outcome"], reference),
            "progress": progress_view(repo, row, summary["n_answers"], display),
            "confidence": confidence,
            "confidence_text": confidence_text(confidence, summary["n_calls"]),
            "stop": stop_advice(summary)}


def policy_view(policy: PolicyRow) -> dict:
    return {"id": policy.pid, "first_query": policy.first_seq, "params": policy.params,
            "trajectory": central_course(policy.trajectory), "score": policy.score}


POLICY_FORMAT = "prefpolicy-policy"
POLICY_LAYOUT = {
    "inputs": ["tumor M_t", "toxicity W_t", "1"],
    "hidden": {"params": [0, 30], "shape": [10, 3], "order": "row-major", "activation": "tanh"},
    "output_weights": {"params": [30, 40]},
    "output_bias": {"params": [40, 41]},
    "output": "sigmoid: the dose in (0, 1)",
    "dose": "sigmoid(θ[30:40] · tanh(θ[0:30].reshape(10, 3) @ (M_t, W_t, 1)) + θ[40])",
}


def policy_document(row: SessionRow, policy: PolicyRow, display: Mapping) -> dict:
    """A self-contained file of one policy: its parameters, their layout, the patient and
    horizon it was learned for, and the treatment it gave there."""
    return {
        "format": POLICY_FORMAT, "version": 1, "session_id": row.id, "session_name": row.name,
        "policy_id": policy.pid, "params": policy.params, "layout": POLICY_LAYOUT,
        "patient": {k: v for k, v in row.config["patient"].items() if k != "horizon"},
        "horizon": CancerTreatment(**row.config["patient"]).horizon,
        "trajectory": central_course(policy.trajectory),
        "outcome": outcome_view(policy.trajectory, display), "cohort": cohort_of(row),
    }


def start_view(config: Mapping) -> dict:
    """How the first policy was chosen, read back from the config."""
    theta = config.get("initial_params")
    if theta is None:
        return {"kind": "random"}
    if not any(theta[:-1]):
        return {"kind": "constant", "dose": round(float(special.expit(theta[-1])), 12)}
    return {"kind": "given"}
