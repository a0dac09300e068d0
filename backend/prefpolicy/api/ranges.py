"""The documented JSON Schema of the numbers a request may send, each with its range
(:mod:`prefpolicy.service.bounds`): a patient's settings and the learner's ``settings``."""

from __future__ import annotations

from ..core.learn.config import SOLVERS
from ..core.learn.defaults import (
    FEATURES,
    PLACEMENTS,
    RANKING_MEMBERS,
    RECOMMENDS,
    ROLLOUTS,
    SEARCHES,
)
from ..core.model.ranking.exact import REVISIONS
from ..core.numerics.arithmetic import NUMERICS
from ..core.sim.policy import N_PARAMS
from ..service import bounds

__all__ = ["number_schema", "patient_schema", "settings_schema"]


def number_schema(name: str, low, high, *, integer: bool = False, open_low: bool = False) -> dict:
    low_key = "exclusiveMinimum" if open_low else "minimum"
    return {"type": "integer" if integer else "number", low_key: low, "maximum": high,
            "title": name}


def patient_schema(schema: dict) -> None:
    """The documented schema of a patient: the two initial values and every model
    parameter with its range (:mod:`prefpolicy.service.bounds`), nothing else."""
    for name, (low, high) in bounds.PATIENT.items():
        if name != "horizon":
            schema["properties"].setdefault(name, {}).update(number_schema(name, low, high))
    schema["additionalProperties"] = False


def _choice(name: str, values, description: str) -> dict:
    return {"enum": list(values), "title": name, "description": description}


def settings_schema() -> dict:
    """The documented schema of ``settings``: every learner setting with its range.
    The service checks the same ranges (with messages that name them) at every entry."""
    integers = ("rounds", "offspring", "simulate")
    props = {name: number_schema(name, low, high, integer=name in integers,
                                 open_low=name in bounds.OPEN_LOW)
             for name, (low, high) in bounds.SETTINGS.items()
             if name != "ranking_size"}  # a top-level field of the body
    props["centre"] = {"enum": ["fixed", "moving"], "title": "centre"}
    props["ranking_members"] = _choice(
        "ranking_members", RANKING_MEMBERS,
        "Ranking mode: the archive policies shown beside the new one and the best: spread "
        "evenly along the archive's order (its worst included) or the next best ones (top).")
    props["recommend"] = _choice(
        "recommend", RECOMMENDS,
        "Which policy is the best: winner (the candidate once it beats the best, else the "
        "expert's first), posterior (ppl-ei: the highest posterior mean utility after "
        "each refit, weighing every answer) or evidence (ppl-ei: the best moves on with "
        "the comparisons won; the recommendation is the policy every answer makes most "
        "likely the best, with that probability).")
    props["placement"] = _choice(
        "placement", PLACEMENTS,
        "Pair mode, after a candidate's first comparison (against the best): binary places "
        "a winner and goes on placing a loser in the archive's order (up to 1 + log2 n "
        "clicks); best places either (one click a proposal); confirm places a loser and "
        "compares a winner once more, with the runner-up.")
    props["features"] = _choice(
        "features", FEATURES,
        "What J_t is a function of: visitation (the paper's μ) or peaks (ppl-ei: each "
        "patient's peak of max(M, W), as the share of patients above each level).")
    props["rollout"] = _choice(
        "rollout", ROLLOUTS,
        "ppl-ei: how the self-training simulates its offspring: exact (numpy's bits) or fast "
        "(the MLP's tanh vectorised, within 4 ulp of numpy's; about 3.6 times faster a "
        "policy-month where numpy's tanh is not vectorised).")
    props["numerics"] = _choice(
        "numerics", NUMERICS,
        "The arithmetic of the session: portable (the default: the same bits on every "
        "machine, so that it replays and verifies bit for bit anywhere) or native (numpy's, "
        "scipy's and the BLAS's, whose last bits depend on the processor: what sessions "
        "stored before the setting compute with).")
    props["search"] = _choice(
        "search", SEARCHES,
        "ppl-ei: how the self-training spends its offspring: sample (all drawn around the "
        "best at once, the paper's way) or cma (a CMA-ES from the best that follows the "
        "expected improvement; new sessions on a drawn cohort).")
    props["solver"] = {"enum": list(SOLVERS), "title": "solver",
                       "description": "How ppl and ppl-parametric solve the RankSVM problem (P): "
                                      "exactly (the default) or with liblinear."}
    props["solver_revision"] = {
        "enum": list(REVISIONS), "title": "solver_revision",
        "description": "Revision of the exact solver: 3 (the default) starts large fits from "
                       "the squared hinge's solution; 2 also accepts a duality gap of at most "
                       "1e-10 of the objective and is faster on large archives than 1, which "
                       "replays sessions created before revisions were recorded."}
    props["initial_params"] = {"type": "array", "items": number_schema("θ_k", *bounds.PARAMETER),
                               "minItems": N_PARAMS, "maxItems": N_PARAMS,
                               "title": "initial_params"}
    props["bins"] = {"type": "object", "title": "bins", "additionalProperties": False,
                     "properties": {name: number_schema(name, low, high,
                                                        integer=name.endswith("_bins"))
                                    for name, (low, high) in bounds.BINS.items()}}
    return {"type": "object", "properties": props, "additionalProperties": False,
            "description": "Advanced learner settings (LearnerConfig fields); unknown keys are "
                           "refused.  Ranges: see the README's table."}
