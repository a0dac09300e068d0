"""Validation of what creates a session: the learner's settings (in their ranges,
see :mod:`prefpolicy.service.bounds`), its first policy and its expert; and the guard that
turns an arithmetic failure of the learner into a refusal."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np

from ..core.answers.experts import expert_spec, make_expert
from ..core.answers.preferences import AnswerError
from ..core.learn.config import constant_dose_params
from ..core.learn.defaults import (
    DEFAULT_NUMERICS,
    DEFAULT_SOLVER,
    SOLVER_REVISION,
)
from ..core.learn.learner import LearnerConfig
from ..core.learn.table import specs
from . import bounds, outcomes
from .bounds import OutOfBounds, check_config
from .errors import Invalid, ServiceError, brief
from .session_settings import new_session_settings

TOP_LEVEL_SETTINGS = ("method", "query_mode", "ranking_size", "patient", "cohort")


def learner_config(*, method: str, query_mode: str, ranking_size: int, patient: Mapping,
                   settings: Mapping, cohort: Mapping | None = None) -> LearnerConfig:
    """The learner's config from the session body, with ``settings`` as advanced overrides."""
    clash = [key for key in TOP_LEVEL_SETTINGS if key in settings]
    if clash:
        raise Invalid(f"settings.{clash[0]} is set by the top-level field, not in settings")
    settings = _integral(settings)
    defaults = new_session_settings(method, cohort=cohort, given=settings)
    try:
        # A new session gets today's solver, portable numerics and its method's
        # new-session settings;
        # from_dict reads a config without them as it was stored.
        config = LearnerConfig.from_dict({"solver": DEFAULT_SOLVER,
                                          "solver_revision": SOLVER_REVISION,
                                          "numerics": DEFAULT_NUMERICS,
                                          **defaults, **settings,
                                          "method": method, "query_mode": query_mode,
                                          "ranking_size": ranking_size, "patient": dict(patient),
                                          "cohort": dict(cohort or {})})
    except (TypeError, ValueError) as exc:
        raise Invalid(_named(str(exc))) from exc
    return check_settings(config)


INTEGER_SETTINGS = ("rounds", "offspring")


def _integral(settings: Mapping) -> dict:
    """``settings`` with whole floats (``11.0``) of integer settings as integers, as JSON
    Schema counts them."""
    def whole(value: Any) -> Any:
        return int(value) if isinstance(value, float) and value.is_integer() else value

    out = {k: whole(v) if k in INTEGER_SETTINGS else v for k, v in settings.items()}
    if isinstance(out.get("bins"), Mapping):
        out["bins"] = {k: whole(v) if k.endswith("_bins") else v for k, v in out["bins"].items()}
    return out


def _named(message: str) -> str:
    """The core's message ("sigma0 must be …") with the field's place in the request."""
    name, _, rest = message.partition(" ")
    if name.startswith("cohort"):  # already the request's path
        return message
    field = name.split("[")[0]
    if field in bounds.PATIENT:
        return f"{_request_field('patient.' + name)} {rest}"
    if field in specs(LearnerConfig) and field not in TOP_LEVEL_SETTINGS:
        return f"{_request_field(name)} {rest}"
    return message


def _request_field(field: str) -> str:
    """Where a config field is set in a creation request."""
    if field == "patient.horizon":
        return "horizon"
    if field.startswith(("patient.", "cohort")) or field == "ranking_size":
        return field
    return f"settings.{field}"


@contextmanager
def learner_errors() -> Iterator[None]:
    """Turn an arithmetic failure of the learner into a refusal (422) that names it.

    Every write runs in a transaction that an exception rolls back, so the
    session is left as it was.  An answer that does not fit its query is a
    refusal of its own, raised as it is.
    """
    try:
        yield
    except (ServiceError, AnswerError, OutOfBounds):
        raise
    except (ArithmeticError, ValueError, RuntimeWarning, np.linalg.LinAlgError) as exc:
        raise Invalid(f"the learner cannot go on with these settings: "
                      f"{type(exc).__name__}: {exc}") from exc


def start_settings(start: Mapping, settings: Mapping) -> dict:
    """``settings`` with the first policy that ``start`` asks for."""
    kind = start.get("kind")
    if kind == "random":
        return dict(settings)
    if kind != "constant":
        raise Invalid(f"start.kind must be random or constant, got {brief(kind)}")
    if settings.get("initial_params") is not None:
        raise Invalid("settings.initial_params and a constant start both give the first policy; "
                      "send one of them")
    try:
        theta = constant_dose_params(start.get("dose", 0.5))
    except ValueError as exc:
        raise Invalid(f"start.dose: {exc}") from exc
    return {**settings, "initial_params": theta.tolist()}


def check_settings(config: LearnerConfig) -> LearnerConfig:
    """``config`` with its method defaults written out, if every number is in its range."""
    try:
        check_config(config)
    except OutOfBounds as exc:
        raise Invalid(f"{_request_field(exc.field)} {exc}") from exc
    return config.resolved()


def check_display(display: Mapping, horizon: int) -> dict:
    """What the session's pages show, each value in its range (the survival month
    within the horizon); the defaults for what is left out."""
    if not isinstance(display, Mapping):
        raise Invalid(f"display must be an object, got {brief(display)}")
    defaults = outcomes.display_settings(None, horizon)
    month = display.get("survival_month", defaults["survival_month"])
    if isinstance(month, bool) or not isinstance(month, int) or not 1 <= month <= horizon:
        raise Invalid(f"survival_month must be an integer in [1, {horizon}] (the horizon), "
                      f"got {brief(month)}")
    planned = display.get("planned_answers", defaults["planned_answers"])
    if isinstance(planned, bool) or not isinstance(planned, int) or \
            not 1 <= planned <= outcomes.MAX_PLANNED:
        raise Invalid(f"planned_answers must be an integer in [1, {outcomes.MAX_PLANNED}], "
                      f"got {brief(planned)}")
    reference = display.get("reference") or defaults["reference"]
    kind = reference.get("kind") if isinstance(reference, Mapping) else None
    if kind == "none":
        reference = {"kind": "none"}
    elif kind == "constant":
        dose = reference.get("dose", outcomes.REFERENCE_DOSE)
        try:
            bounds.check_number("reference.dose", dose, *bounds.DOSE)
        except OutOfBounds as exc:
            raise Invalid(f"{exc.field} {exc}") from exc
        reference = {"kind": "constant", "dose": float(dose)}
    else:
        raise Invalid(f"reference must be {{\"kind\": \"constant\", \"dose\": d}} or "
                      f"{{\"kind\": \"none\"}}, got {brief(reference)}")
    return {"survival_month": month, "reference": reference, "planned_answers": planned}


def check_noise(noise: Mapping) -> dict:
    """An emulated expert spec core accepts, e.g. ``{"kind": "mistake", "epsilon": 0.1}``."""
    if not isinstance(noise, Mapping):
        raise Invalid(f"expert noise must be an object such as {{\"kind\": \"oracle\"}}, "
                      f"got {brief(noise)}")
    spec = {k: v for k, v in noise.items() if v is not None}
    try:
        spec = expert_spec(spec)
        make_expert(dict(spec), np.random.default_rng(0))
    except (TypeError, ValueError) as exc:
        raise Invalid(f"expert noise: {exc}") from exc
    return spec


def check_expert(expert: Mapping) -> dict:
    if not isinstance(expert, Mapping):
        raise Invalid(f"expert must be an object such as {{\"kind\": \"human\"}}, "
                      f"got {brief(expert)}")
    kind = expert.get("kind")
    if kind == "human":
        return {"kind": "human"}
    if kind == "emulated":
        return {"kind": "emulated", "noise": check_noise(expert.get("noise") or {"kind": "oracle"})}
    raise Invalid(f"expert kind must be human or emulated, got {brief(kind)}")
