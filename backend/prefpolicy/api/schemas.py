"""Request and response bodies of the REST API (pydantic v2).

The choices offered here (methods, query modes, expert kinds, answer
sources) mirror the core's; a test keeps them in sync.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    StringConstraints,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from .. import bounds

Method = Literal["ppl-ei", "ppl", "ppl-parametric", "es"]
QueryMode = Literal["pair", "ranking", "archive"]
NoiseKind = Literal["oracle", "stochastic", "mistake", "equal", "myopic", "skip"]
Source = Literal["human", "script", "auto"]
Role = Literal["candidate", "best", "archive"]
N_PARAMS = 41
MAX_AUTO = 200
# Policies one answer may rank: far more than a person can order, far less than
# what would make normalising a ranking cost anything.  (Archive-mode sessions
# past this size can still be answered by their emulated expert.)
MAX_RANKED = 1000


# Ids fit the database's 32-bit integer columns (a larger one would be an error there).
MAX_ID = 2**31 - 1


def _has_nul(value: Any) -> bool:
    if isinstance(value, str):
        return "\x00" in value
    if isinstance(value, dict):
        return any(_has_nul(k) or _has_nul(v) for k, v in value.items())
    if isinstance(value, list):
        return any(_has_nul(v) for v in value)
    return False


class NoNul(BaseModel):
    """Refuses text with a NUL character anywhere in the body: no database column holds one."""

    @model_validator(mode="before")
    @classmethod
    def _no_nul(cls, data: Any) -> Any:
        if _has_nul(data):
            raise ValueError("text may not contain the NUL character (\\u0000)")
        return data


class Body(NoNul):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Out(BaseModel):
    model_config = ConfigDict(allow_inf_nan=True)


# ==================================================================== requests
def _number(name: str, low, high, *, integer: bool = False, open_low: bool = False) -> dict:
    low_key = "exclusiveMinimum" if open_low else "minimum"
    return {"type": "integer" if integer else "number", low_key: low, "maximum": high,
            "title": name}


def _patient_schema(schema: dict) -> None:
    """The documented schema of a patient: the two initial values and every model
    parameter with its range (:mod:`prefpolicy.bounds`), nothing else."""
    for name, (low, high) in bounds.PATIENT.items():
        if name != "horizon":
            schema["properties"].setdefault(name, {}).update(_number(name, low, high))
    schema["additionalProperties"] = False


def settings_schema() -> dict:
    """The documented schema of ``settings``: every learner setting with its range.
    The service checks the same ranges (with messages that name them) at every entry."""
    props = {name: _number(name, low, high, integer=name in ("ranking_size", "rounds", "offspring"),
                           open_low=name in bounds.OPEN_LOW)
             for name, (low, high) in bounds.SETTINGS.items()
             if name != "ranking_size"}  # a top-level field of the body
    props["centre"] = {"enum": ["fixed", "moving"], "title": "centre"}
    props["initial_params"] = {"type": "array", "items": _number("θ_k", *bounds.PARAMETER),
                               "minItems": N_PARAMS, "maxItems": N_PARAMS,
                               "title": "initial_params"}
    props["bins"] = {"type": "object", "title": "bins", "additionalProperties": False,
                     "properties": {name: _number(name, low, high, integer=name.endswith("_bins"))
                                    for name, (low, high) in bounds.BINS.items()}}
    return {"type": "object", "properties": props, "additionalProperties": False,
            "description": "Advanced learner settings (LearnerConfig fields); unknown keys are "
                           "refused.  Ranges: see the README's table."}


class PatientIn(NoNul):
    """The simulated patient's initial state; any model parameter (a1 … mu2) may be added."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False,
                              json_schema_extra=_patient_schema)

    # The upper bounds are the service's (its message names the range); the schema shows them.
    tumor0: float = Field(1.3, ge=0, description="Initial tumor size M_0.",
                          json_schema_extra={"maximum": bounds.PATIENT["tumor0"][1]})
    toxicity0: float = Field(0.0, ge=0, description="Initial toxicity W_0.",
                             json_schema_extra={"maximum": bounds.PATIENT["toxicity0"][1]})


class NoiseIn(Body):
    """An emulated expert: the oracle, or a noisy one with its parameter."""

    kind: NoiseKind = "oracle"
    beta: float | None = Field(None, ge=0, description="stochastic: rationality β (default 10).")
    epsilon: float | None = Field(None, ge=0, le=1,
                                  description="mistake: flip probability ε (default 0.1).")
    delta: float | None = Field(None, ge=0, description="equal: tie threshold δ (default 0.1).")
    gamma: float | None = Field(None, gt=0, le=1,
                                description="myopic: weight γ per month from the end (default 0.9).")
    threshold: float | None = Field(
        None, ge=0, le=1e6,
        description="skip: declines when every shown score is above it (default 3).")


class HumanExpertIn(Body):
    kind: Literal["human"]


class EmulatedExpertIn(Body):
    kind: Literal["emulated"]
    noise: NoiseIn = NoiseIn()


ExpertIn = Annotated[HumanExpertIn | EmulatedExpertIn, Field(discriminator="kind")]


class RandomStartIn(Body):
    """The first policy is a N(0, I) draw of the 41 parameters (the paper's start)."""

    kind: Literal["random"]


class ConstantStartIn(Body):
    """The first policy gives the same dose every month: a reference treatment to improve on."""

    kind: Literal["constant"]
    dose: float = Field(0.5, ge=0.001, le=0.999,
                        description="The monthly dose, in [0.001, 0.999].")


StartIn = Annotated[RandomStartIn | ConstantStartIn, Field(discriminator="kind")]
Name = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1, max_length=200)]


class SessionIn(Body):
    name: Name
    patient: PatientIn = PatientIn()
    horizon: int = Field(12, ge=1, le=120, description="Months of treatment.")
    method: Method = "ppl-ei"
    query_mode: QueryMode = "pair"
    ranking_size: int = Field(
        4, ge=2, le=20, description="Policies shown by a ranking query, the new one included.")
    seed: int | None = Field(None, ge=0, le=2**63 - 1,
                             description="Seed of the learner; drawn (and stored) when left out.")
    expert: ExpertIn = HumanExpertIn(kind="human")
    start: StartIn = Field(
        default_factory=lambda: RandomStartIn(kind="random"),
        description="The first policy shown: a random draw, or a constant dose.")
    settings: Annotated[dict[str, Any], WithJsonSchema(settings_schema())] = Field(
        default_factory=dict,
        description="Advanced learner settings (LearnerConfig fields such as rounds, offspring, "
                    "C, centre, sigma0, prior_scale, initial_params, bins); unknown keys are "
                    "refused.")


Level = Annotated[list[StrictInt], Field(min_length=1, max_length=MAX_RANKED)]


class AnswerIn(Body):
    query_id: int = Field(ge=0, le=MAX_ID, description="Id of the query answered (the open one).")
    ranking: list[Level | StrictInt] = Field(
        min_length=1, max_length=MAX_RANKED,
        description="Levels of policy ids, best first; ids in one level are tied. "
                    f"A flat list [a, b, c] is a strict order. At most {MAX_RANKED} ids in all.")
    source: Literal["human", "script"] = "human"

    @field_validator("ranking")
    @classmethod
    def _not_too_many(cls, ranking: list) -> list:
        total = sum(len(item) if isinstance(item, list) else 1 for item in ranking)
        if total > MAX_RANKED:
            raise ValueError(f"a ranking carries at most {MAX_RANKED} policy ids; "
                             f"this one has {total}")
        return ranking


class AutoIn(Body):
    n: int = Field(1, ge=1, le=MAX_AUTO, description="Queries the emulated expert answers.")
    noise: NoiseIn | None = Field(
        None, description="The expert to use; default the session's, or the oracle.")


# ==================================================================== responses
class TrajectoryOut(Out):
    month: list[int]
    tumor: list[float]
    toxicity: list[float]
    dose: list[float | None] = Field(description="Dose of months 0 … H−1; month H has none.")
    survival: list[float]


class ShownOut(Out):
    id: int
    label: str = Field(description="A neutral name (A, B, …) in the order shown.")
    role: Role = Field(description="The new policy being placed, the current best, or another "
                                   "archive policy (a UI may hide this from the expert).")


class ShownPolicyOut(ShownOut):
    trajectory: TrajectoryOut


class QueryOut(Out):
    session_id: str
    id: int = Field(description="Query id = number of answers before it.")
    kind: QueryMode
    step: int = Field(description="Clicks already spent placing this candidate (pair mode).")
    candidate: int
    best: int
    n_answers: int
    n_calls: int = Field(description="Policies demonstrated so far (1 = the initial one).")
    n_comparisons: int
    conflicts: list[list[int]] = Field(
        description="Groups of policies the answers order in a circle; their preferences "
                    "are left out of the utility until resolved.")
    policies: list[ShownPolicyOut]


class SessionOut(Out):
    id: str
    name: str
    created_at: datetime
    seed: int
    method: Method
    query_mode: QueryMode
    ranking_size: int
    patient: dict[str, float]
    horizon: int
    expert: dict[str, Any]
    start: dict[str, Any] = Field(
        description='The first policy: {"kind": "random"}, {"kind": "constant", "dose": d} or '
                    '{"kind": "given"} (settings.initial_params).')
    config: dict[str, Any] = Field(description="The learner's full configuration.")
    n_answers: int
    n_calls: int
    n_comparisons: int
    best: int
    open_query_id: int


class HistoryEntryOut(Out):
    seq: int
    query_id: int
    kind: QueryMode
    step: int
    shown: list[ShownOut]
    ranking: list[list[int]]
    source: Source
    expert: dict[str, Any] | None = Field(description="The emulated expert of an auto answer.")
    answered_at: datetime
    sigma: float
    alpha: float
    n_calls: int
    n_comparisons: int
    best: int
    best_score: float | None = Field(
        description="Emulated sessions: the true score of the best policy after this answer.")
    conflicts: list[list[int]]


class HistoryOut(Out):
    session_id: str
    emulated: bool
    open_query_id: int
    entries: list[HistoryEntryOut]


class PolicyOut(Out):
    id: int
    first_query: int = Field(description="The first query that showed it.")
    params: list[float] = Field(description="θ[0:30] hidden weights row-major, θ[30:40] output "
                                            "weights, θ[40] output bias.")
    trajectory: TrajectoryOut
    score: float = Field(description="max over months of max(tumor, toxicity); lower is better.")


class DoseMapOut(Out):
    tumor: list[float]
    toxicity: list[float]
    dose: list[list[float]] = Field(description="Rows follow toxicity, columns tumor.")


class BestOut(PolicyOut):
    n_answers: int
    dose_map: DoseMapOut


class UtilityOut(Out):
    method: Method
    n_answers: int
    weights: list[float] | None = Field(description="J_t's weights over the visitation bins.")
    layout: dict[str, Any] | None = Field(description="The bin layout the weights follow.")
    reason: str | None = Field(description="Why there are no weights, when there are none.")


class DivergenceOut(Out):
    seq: int
    query_id: int
    what: str
    expected: Any
    got: Any


class ReplayOut(Out):
    identical: bool
    n_answers: int
    divergence: DivergenceOut | None


class HealthOut(Out):
    status: str
    version: str
    database: str


# ==================================================================== export / import
class Exported(NoNul):
    # Reading an export ignores what a later version may add.
    model_config = ConfigDict(extra="ignore")


class ExportSession(Exported):
    id: str | None = None
    name: Name
    created_at: AwareDatetime | None = None
    seed: int = Field(ge=0, le=2**63 - 1)
    config: dict[str, Any]
    expert: dict[str, Any]


class ExportPolicy(Exported):
    id: int = Field(ge=0)
    first_query: int = Field(ge=0)
    params: list[float] = Field(min_length=N_PARAMS, max_length=N_PARAMS)
    trajectory: TrajectoryOut
    score: float


class ExportQuery(Exported):
    id: int = Field(ge=0)
    kind: QueryMode
    step: int
    candidate: int
    policies: list[int]


class ExportAnswer(Exported):
    seq: int = Field(ge=0)
    query_id: int = Field(ge=0)
    ranking: list[list[StrictInt]]
    source: Source
    expert: dict[str, Any] | None = None
    answered_at: AwareDatetime
    sigma: float
    alpha: float
    best: int
    n_calls: int
    n_comparisons: int
    utility: list[float] | None = Field(description="J_t's weights after this answer (ppl).")


class ExportDoc(Exported):
    """A whole session: enough to rebuild it and check that its log reproduces it."""

    format: Literal["prefpolicy-session"]
    version: Literal[1]
    exported_at: AwareDatetime | None = None
    session: ExportSession
    policies: list[ExportPolicy]
    queries: list[ExportQuery] = Field(description="Every query, the open one last.")
    answers: list[ExportAnswer]


# ==================================================================== accounts
class SignInIn(Body):
    name: str = Field(min_length=1, max_length=100, description="User name.")
    password: str = Field(min_length=1, max_length=1024)


class LinkIn(Body):
    token: str = Field(min_length=1, max_length=200,
                       description="The one-time token of a sign-in link (`/?signin=TOKEN`).")


class IdentityOut(Out):
    name: str = Field(description="The signed-in user.")
    via: Literal["cookie", "token"] = Field(description="How the request authenticated.")


class TokenIn(Body):
    label: Annotated[str, StringConstraints(strip_whitespace=True, min_length=1,
                                            max_length=100)] = Field(
        description="What the token is for (shown in the list, never the secret).")


class TokenOut(Out):
    id: int
    label: str
    created_at: AwareDatetime


class NewTokenOut(TokenOut):
    token: str = Field(description="The secret, shown only once: send it as "
                                   "'Authorization: Bearer TOKEN'.")
