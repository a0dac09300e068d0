"""The documented JSON Schema of the numbers a request may send, each with its range
(:mod:`prefpolicy.service.bounds`): a patient's settings and the learner's ``settings``."""

from __future__ import annotations

from ..core.learn.config import LearnerConfig
from ..core.learn.table import plain_text, specs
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


# Settings of the body's top level, not of its ``settings``.
TOP_LEVEL = ("method", "query_mode", "ranking_size")


def settings_schema() -> dict:
    """The documented schema of ``settings``: every learner setting with its range, its
    values and its description, from the settings' table (core/learn/config.py).  The
    service checks the same ranges (with messages that name them) at every entry."""
    props: dict[str, dict] = {}
    for name, spec in specs(LearnerConfig).items():
        if name in TOP_LEVEL or spec.kind == "structure":
            continue
        if spec.kind == "choice":
            props[name] = {"enum": list(spec.choices), "title": name}
        else:
            low, high = bounds.SETTINGS[name]
            props[name] = number_schema(name, low, high, integer=spec.kind == "integer",
                                        open_low=name in bounds.OPEN_LOW)
        props[name]["description"] = plain_text(spec.doc) + (
            f" Read by {', '.join(spec.methods)}." if spec.methods else "")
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
