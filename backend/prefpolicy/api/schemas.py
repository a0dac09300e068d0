"""Request bodies of the REST API (pydantic v2), and every response body re-exported
from :mod:`.responses`.

The choices offered here (methods, query modes, expert kinds, answer
sources) mirror the core's; a test keeps them in sync.
"""

from __future__ import annotations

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
from pydantic_core import PydanticCustomError

from ..core.sim.cohort import DRAWABLE, MAX_PATIENTS
from ..core.sim.policy import N_PARAMS
from ..service import bounds
from ..service.errors import Invalid, TooLarge
from ..service.exchange import check_import_size
from ..service.outcomes import MAX_PLANNED, PLANNED_ANSWERS, REFERENCE_DOSE, SURVIVAL_MONTH
from ..store.models import MAX_NOTE
from .ranges import patient_schema, settings_schema
from .responses import (  # noqa: F401  (every body of the API, importable from here)
    BestOut,
    DisplayOut,
    DivergenceOut,
    DoseMapOut,
    HealthOut,
    HistoryEntryOut,
    HistoryOut,
    ImportedOut,
    JobOut,
    MemberOut,
    MembersOut,
    Method,
    Out,
    OutcomeOut,
    PanelMemberOut,
    PanelOut,
    PolicyFileOut,
    PolicyOut,
    ProgressOut,
    QueryMode,
    QueryOut,
    ReferenceOut,
    RegionOut,
    ReplayOut,
    Role,
    SeenOut,
    SessionOut,
    SessionPageOut,
    ShownOut,
    ShownPolicyOut,
    Source,
    SplitOut,
    TrajectoryOut,
    UtilityOut,
)

NoiseKind = Literal["oracle", "stochastic", "mistake", "equal", "myopic", "skip"]
MAX_AUTO = 200
# Policies one answer may rank: far more than a person can order, far less than
# what would make normalising a ranking cost anything.  (Archive-mode sessions
# past this size can still be answered by their emulated expert.)
MAX_RANKED = 1000


# The type of a validation error about the body as a whole, whose message names its field.
WHOLE_BODY = "whole_body"
# The same, for a body over a limit of its size (answered 413).
TOO_LARGE = "too_large"

# Ids fit the database's 32-bit integer columns (a larger one would be an error there).
MAX_ID = 2**31 - 1


def _has_nul(value: Any) -> bool:
    # A loop over a stack, not recursion: the body limits bound the depth, and this
    # walk must not be the next thing to meet Python's recursion limit.
    todo = [value]
    while todo:
        item = todo.pop()
        if isinstance(item, str):
            if "\x00" in item:
                return True
        elif isinstance(item, dict):
            todo.extend(item.keys())
            todo.extend(item.values())
        elif isinstance(item, list):
            todo.extend(item)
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


# ==================================================================== requests
class PatientIn(NoNul):
    """The simulated patient's initial state; any model parameter (a1 … mu2) may be added."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False,
                              json_schema_extra=patient_schema)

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
    gamma: float | None = Field(
        None, gt=0, le=1, description="myopic: weight γ per month from the end (default 0.9).")
    threshold: float | None = Field(
        None, ge=0, le=1e6,
        description="skip: declines when every shown score is above it (default 3).")
    criterion: Literal["mean", "worst", "cvar20"] | None = Field(
        None, description="What a cohort's treatment is judged by: its patients' mean score "
        "(mean, the default), the worst patient's (worst) or the mean of the worst fifth "
        "(cvar20). The same for one patient; every kind but myopic takes it.")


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


class ReferenceStartIn(Body):
    """The first policy is the session's reference treatment (a constant dose)."""

    kind: Literal["reference"]


StartIn = Annotated[RandomStartIn | ConstantStartIn | ReferenceStartIn,
                    Field(discriminator="kind")]


class ConstantReferenceIn(Body):
    """A constant dose every month, drawn beside every treatment shown."""

    kind: Literal["constant"]
    dose: float = Field(REFERENCE_DOSE, ge=0.001, le=0.999,
                        description="The monthly dose, in [0.001, 0.999].")


class NoReferenceIn(Body):
    kind: Literal["none"]


ReferenceIn = Annotated[ConstantReferenceIn | NoReferenceIn, Field(discriminator="kind")]
Note = Annotated[str, StringConstraints(max_length=MAX_NOTE)]
Name = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1, max_length=200)]


Drawable = Literal[DRAWABLE]
Range = Annotated[list[float], Field(min_length=2, max_length=2,
                                     description="[low, high] of a uniform draw.")]


class CohortIn(Body):
    """A virtual cohort: every policy treats each of its patients; J_t learns from their mean
    visitation and the score is the mean of the patients' scores (the worst shown beside)."""

    model_config = ConfigDict(allow_inf_nan=False)

    size: int | None = Field(None, ge=1, le=MAX_PATIENTS,
                             description=f"Patients drawn, 1 … {MAX_PATIENTS}.")
    distribution: dict[Drawable, Range] | None = Field(
        None, description="Uniform ranges of the drawn settings over the session's patient; "
                          "default {\"tumor0\": [0, 2], \"toxicity0\": [0, 2]} (Zhao et al. "
                          "2009). The draws are seeded by the session's seed.")
    patients: list[dict[str, float]] | None = Field(
        None, max_length=MAX_PATIENTS,
        description="The patients themselves instead of a draw: each a mapping of patient "
                    "settings (tumor0, toxicity0, a1 … mu2) over the session's patient.")


class SessionIn(Body):
    # The defaults that are objects are factories, not values: a schema's object default
    # beside a $ref or a oneOf is what client generators refuse (openapi-python-client
    # leaves the operation out); each description says the default instead.
    name: Name
    patient: PatientIn = Field(
        default_factory=PatientIn,
        description="The patient treated: its initial tumor size and toxicity (default 1.3 "
                    "and 0) and any of the model's parameters (default Zhao et al. 2009's).")
    horizon: int = Field(12, ge=1, le=120, description="Months of treatment.")
    method: Method = "ppl-ei"
    query_mode: QueryMode = "pair"
    ranking_size: int = Field(
        4, ge=2, le=20, description="Policies shown by a ranking query, the new one included.")
    seed: int | None = Field(None, ge=0, le=2**63 - 1,
                             description="Seed of the learner; drawn (and stored) when left out.")
    expert: ExpertIn = Field(
        default_factory=lambda: HumanExpertIn(kind="human"),
        description='Who answers: {"kind": "human"} (the default) or an emulated expert.')
    start: StartIn = Field(
        default_factory=lambda: RandomStartIn(kind="random"),
        description="The first policy shown: a random draw, a constant dose, or the reference.")
    survival_month: int | None = Field(
        None, ge=1, le=120,
        description=f"The month whose survival probability the pages show, in [1, horizon] "
                    f"(default {SURVIVAL_MONTH}, or the horizon if shorter).")
    reference: ReferenceIn = Field(
        default_factory=lambda: ConstantReferenceIn(kind="constant"),
        description=f"A reference treatment shown beside every treatment: a constant dose "
                    f"(default {REFERENCE_DOSE}) or none.")
    planned_answers: int = Field(
        PLANNED_ANSWERS, ge=1, le=MAX_PLANNED,
        description="The answers planned for the session: its progress is shown against it, "
                    "and it is done when they are given (answering may go on).")
    cohort: CohortIn | None = Field(
        None, description="Treat a virtual cohort instead of one patient (see CohortIn).")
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
        description="Levels of policy ids, best first; ids in one level are tied. A tie states "
                    "no preference: J_t learns nothing from it (unless ppl-ei's tie_scale is "
                    "set), and in pair mode it ends the placement beside the other policy. "
                    f"A flat list [a, b, c] is a strict order. At most {MAX_RANKED} ids in all.")
    source: Literal["human", "script"] = "human"
    note: Note | None = Field(None, description=f"A free-text note with the answer (plain text, "
                                                f"at most {MAX_NOTE} characters); kept in the "
                                                f"log, the history and the export.")

    @field_validator("ranking")
    @classmethod
    def _not_too_many(cls, ranking: list) -> list:
        total = sum(len(item) if isinstance(item, list) else 1 for item in ranking)
        if total > MAX_RANKED:
            raise ValueError(f"a ranking carries at most {MAX_RANKED} policy ids; "
                             f"this one has {total}")
        return ranking


class UndoIn(Body):
    query_id: int = Field(ge=0, le=MAX_ID, description="Id of the query whose answer to drop: "
                                                       "the last answered one (the open "
                                                       "query's `last_query_id`).")


class AutoIn(Body):
    n: int = Field(1, ge=1, le=MAX_AUTO, description="Queries the emulated expert answers.")
    noise: NoiseIn | None = Field(
        None, description="The expert to use; default the session's, or the oracle.")


class MemberIn(Body):
    username: Annotated[str, StringConstraints(min_length=1, max_length=100)] = Field(
        description="The user name of the account to put on the session's panel.")
    role: Literal["expert", "observer"] = Field(
        description="expert: answers (and undoes its own last answer, runs auto); "
                    "observer: reads.")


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
    display: dict[str, Any] | None = None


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


class ExportRate(Exported):
    expert: Annotated[str, StringConstraints(max_length=100)]
    mistake_rate: float = Field(ge=0.0, le=1.0)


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
    recommended: int | None = Field(
        None, ge=0, description="The policy recommended after this answer (absent from "
                                "exports before it was recorded: then not compared).")
    confidence: float | None = Field(
        None, ge=0.0, le=1.0, description="The probability that the recommended policy is "
                                          "the best of those placed (recommend=\"evidence\"); "
                                          "null where the recommendation is the best.")
    note: Note | None = None
    answered_by: Annotated[str, StringConstraints(max_length=100)] | None = Field(
        None, description="The user name of the account that gave the answer, as it was "
                          "where the session was exported (absent from exports before it "
                          "was recorded: imported as the importing account's).")
    reliability: list[ExportRate] | None = Field(
        None, max_length=1000,
        description="Each expert's estimated rate of mistakes after this answer, by account "
                    "name (sessions with reliability=estimated; absent otherwise): a replay "
                    "or an import compares them.")


class ExportNumerics(Exported):
    numpy: str = Field(max_length=50, description="numpy's version.")
    vector_instructions: list[Annotated[str, Field(max_length=50)]] | None = Field(
        None, max_length=20, description="The vector instructions numpy's functions dispatched "
                                   "to (none: its baseline; null: not known).")


class ExportHead(Exported):
    """What an export holds before its lists: what it is, and the session's settings."""

    format: Literal["prefpolicy-session"]
    version: Literal[1]
    exported_at: AwareDatetime | None = None
    numerics: ExportNumerics | None = Field(
        None, description="What the session's bits depend on beyond its log, where it was "
                          "exported; an import that does not reproduce names a difference.")
    session: ExportSession


class ExportDoc(ExportHead):
    """A whole session: enough to rebuild it and check that its log reproduces it.

    Its size is checked first, from the lengths of its lists, before any entry is
    validated (:func:`~prefpolicy.service.exchange.check_import_size`)."""

    @model_validator(mode="before")
    @classmethod
    def _not_too_large(cls, data: Any) -> Any:
        try:
            check_import_size(data)
        except Invalid as exc:
            # Its own type: the message names the field itself (see the app's handler);
            # over a limit of an import's size, a 413.
            raise PydanticCustomError(TOO_LARGE if isinstance(exc, TooLarge) else WHOLE_BODY,
                                      str(exc)) from exc
        return data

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


class TokenPageOut(Out):
    """A page of the user's API tokens, oldest first."""

    items: list[TokenOut]
    next: str | None = Field(description="The next page's address (its `limit` and "
                                         "`cursor`), or null on the last.")


class NewTokenOut(TokenOut):
    token: str = Field(description="The secret, shown only once: send it as "
                                   "'Authorization: Bearer TOKEN'.")
