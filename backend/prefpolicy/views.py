"""What the API shows of a session, a query and a policy, built from stored rows."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from scipy import special

from .core.cancer import CancerTreatment
from .store import Repository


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


def session_view(row, summary: Mapping) -> dict:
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
        "start": start_view(config), "config": config,
        "n_answers": summary["n_answers"], "n_calls": summary["n_calls"],
        "n_comparisons": summary["n_comparisons"], "best": summary["best"],
        "open_query_id": summary["query"]["id"],
    }


def shown_view(pids: Sequence[int], best: int) -> list[dict]:
    roles = ["candidate" if k == 0 else "best" if pid == best else "archive"
             for k, pid in enumerate(pids)]
    return [{"id": pid, "label": label, "role": role}
            for pid, label, role in zip(pids, labels(len(pids)), roles)]


def query_view(repo: Repository, row, summary: Mapping) -> dict:
    """The open query as shown: trajectories come from the store, as first demonstrated."""
    query = summary["query"]
    stored = repo.policies(row.id, query["policies"])
    return {
        "session_id": row.id, "id": query["id"], "kind": query["kind"], "step": query["step"],
        "candidate": query["candidate"], "best": summary["best"],
        "n_answers": summary["n_answers"], "n_calls": summary["n_calls"],
        "n_comparisons": summary["n_comparisons"], "conflicts": summary["conflicts"],
        "policies": [{**shown, "trajectory": stored[shown["id"]].trajectory}
                     for shown in shown_view(query["policies"], summary["best"])],
    }


def policy_view(policy) -> dict:
    return {"id": policy.pid, "first_query": policy.first_seq, "params": policy.params,
            "trajectory": policy.trajectory, "score": policy.score}


def start_view(config: Mapping) -> dict:
    """How the first policy was chosen, read back from the config."""
    theta = config.get("initial_params")
    if theta is None:
        return {"kind": "random"}
    if not any(theta[:-1]):
        return {"kind": "constant", "dose": round(float(special.expit(theta[-1])), 12)}
    return {"kind": "given"}
