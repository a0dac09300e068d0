"""Response bodies of the REST API (pydantic v2); re-exported by :mod:`.schemas`.

The client returns the same models (`client/responses.py`)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Method = Literal["ppl-ei", "ppl", "ppl-parametric", "es"]
QueryMode = Literal["pair", "ranking", "archive"]
Source = Literal["human", "script", "auto"]
Role = Literal["candidate", "best", "archive"]


class Out(BaseModel):
    model_config = ConfigDict(allow_inf_nan=True)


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


class FiguresOut(Out):
    """What a clinician reads off one patient's treatment (see the README: the hazard model)."""

    score: float = Field(description="max over months of max(tumor, toxicity); lower is better.")
    peak_tumor: float
    peak_toxicity: float
    final_tumor: float
    tumor_free_month: int | None = Field(description="The first month the tumor is 0, if any.")
    survival_month: int
    survival: float = Field(description="Survival probability at survival_month.")
    survival_end: float = Field(description="Survival probability at the end of the horizon.")
    rmst: float = Field(description="Expected months alive within the horizon (restricted "
                                    "mean survival time).")


class OutcomeOut(FiguresOut):
    """A treatment's figures; for a cohort, the means over its patients (the first month the
    tumor is 0 is then None, and ``tumor_free_share`` says for how many it is)."""

    patients: int = Field(description="Patients treated: 1, or the cohort's size.")
    worst_score: float = Field(description="The worst patient's score (the score for one).")
    worst_patient: int | None = Field(description="The cohort's worst patient (0-based).")
    tail_score: float = Field(description="The mean score of the cohort's worst fifth of "
                                          "patients, ⌈n/5⌉ of n (CVaR 20%; the score for one).")
    tumor_free_share: float | None = Field(
        description="The share of the cohort whose tumor reaches 0 within the horizon.")
    summary: str = Field(description="The treatment in plain words.")


class BandOut(Out):
    p10: list[float]
    p50: list[float]
    p90: list[float]


class CohortBandOut(Out):
    size: int
    band: dict[Literal["tumor", "toxicity", "dose", "survival"], BandOut] = Field(
        description="The 10th, 50th and 90th percentiles over the patients, by month.")
    worst: int = Field(description="The patient with the worst score (0-based).")


class PatientOut(Out):
    index: int
    tumor0: float
    toxicity0: float
    trajectory: TrajectoryOut
    outcome: FiguresOut


class CohortViewOut(CohortBandOut):
    patients: list[PatientOut]


class SessionCohortOut(Out):
    size: int
    spec: dict[str, Any] = Field(description="The cohort as the session was created with it.")
    patients: list[dict[str, float]] = Field(
        description="Every patient's settings (drawn from the session's seed, or given).")


class SeenOut(Out):
    query_id: int = Field(description="The last earlier query that showed this treatment.")
    seq: int = Field(description="That query's place in the log (0 = the first): the "
                                 "history's answer #seq + 1.")
    rank: int = Field(
        description="Its place there, 1 = best; tied ones share a place (1, 2, 2, 4).")
    of: int = Field(description="How many treatments that query showed.")


class ReferenceOut(Out):
    kind: Literal["constant"]
    dose: float
    label: str
    trajectory: TrajectoryOut = Field(description="Its course (a cohort's monthly median).")
    outcome: OutcomeOut
    cohort: CohortBandOut | None = Field(None, description="Its fan over a cohort.")


class ProgressOut(Out):
    n_answers: int
    planned_answers: int
    done: bool = Field(description="The planned answers are given.")
    answers_since_better: int = Field(description="Answers since the best treatment changed.")
    stale: bool = Field(description="No better treatment for several answers.")


class DisplayOut(Out):
    survival_month: int
    reference: dict[str, Any]
    planned_answers: int


class ShownPolicyOut(ShownOut):
    trajectory: TrajectoryOut = Field(description="Its course (a cohort's monthly median).")
    outcome: OutcomeOut
    cohort: CohortViewOut | None = Field(None, description="Its fan and every patient's course, "
                                                           "for a cohort session.")
    seen: SeenOut | None = Field(description="Set when an earlier query showed it (not in "
                                             "archive mode, which shows every one).")
    same_as: int | None = Field(
        None, description="The id of a treatment shown before it in this query that it is "
                          "practically the same as (peaks and survival within the session's "
                          "tolerance, else 0.02), or null.")


class StopOut(Out):
    can_stop: bool = Field(description="True when the chance is below 5%: the page says "
                                       "\"You can stop\"; answering may go on.")
    chance: float = Field(description="The posterior's chance that one of the next `few` "
                                      "treatments proposed is better than the best, in [0, 1].")
    few: int = Field(description="How many next proposals the chance is about.")
    text: str = Field(description="The advice in words.")


class QueryOut(Out):
    session_id: str
    id: int = Field(description="The query's id: never reused within the session (a "
                                "query reopened by undo gets a new one); the number of "
                                "answers before it in a session that was never undone.")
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
    recommended: int = Field(description="The policy recommended now (the best, or with "
                                         "recommend=evidence the one every answer makes "
                                         "most likely the best).")
    policies: list[ShownPolicyOut]
    stop: StopOut | None = Field(description="ppl-ei, at a new candidate: whether the "
                                             "clinician can stop; else null.")
    reference: ReferenceOut | None
    progress: ProgressOut
    explain: str | None = Field(description="Why the query shows fewer treatments than asked.")
    last_query_id: int | None = Field(
        description="The id of the last answered query (what an undo names), or null.")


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
    display: DisplayOut
    n_answers: int
    n_calls: int
    n_comparisons: int
    best: int
    open_query_id: int
    cohort: SessionCohortOut | None = Field(None, description="The session's virtual cohort.")


class ExpertRateOut(Out):
    expert: str
    mistake_rate: float = Field(description="The share of its comparisons the "
                                            "recommendation takes to be mistaken.")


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
    best: int = Field(description="The policy the comparisons rank first after this answer: "
                                  "the self-training's centre. Not what is recommended with "
                                  "recommend=evidence (`recommended`).")
    recommended: int = Field(description="The policy recommended after this answer (the best "
                                         "but with recommend=evidence).")
    recommended_score: float | None = Field(
        description="Emulated sessions: the true score of the recommended policy after this "
                    "answer (lower is better); null for a human expert.")
    recommended_outcome: OutcomeOut = Field(
        description="The recommended treatment's figures after this answer.")
    best_score: float | None = Field(
        description="The same as `recommended_score` (the recommended policy's, despite its "
                    "name): kept for the scripts written before it.", deprecated=True)
    best_outcome: OutcomeOut = Field(
        description="The same as `recommended_outcome`: kept for the scripts written before "
                    "it.", deprecated=True)
    note: str | None
    conflicts: list[list[int]]
    answered_by: str | None = Field(
        None, description="The user name of the account that gave the answer (an answer "
                          "stored before the names: the session's owner's; an imported "
                          "one: the name in the file).")
    reliability: list[ExpertRateOut] | None = Field(
        None, description="Each expert's estimated rate of mistakes after this answer, by "
                          "account name, in order of first answer (sessions with "
                          "reliability=estimated; else null).")


class MemberOut(Out):
    username: str
    role: Literal["owner", "expert", "observer"] = Field(
        description="owner: every right; expert: reads, answers, undoes its own last "
                    "answer, runs auto; observer: reads.")
    added_at: datetime = Field(description="When it was added (the owner: the session's "
                                           "creation).")


class MembersOut(Out):
    session_id: str
    role: Literal["owner", "expert", "observer"] = Field(
        description="The role of the account asking.")
    members: list[MemberOut] = Field(description="The owner first, then the members in the "
                                                 "order they were added.")


class PanelMemberOut(Out):
    username: str
    role: Literal["owner", "expert", "observer"] | None = Field(
        description="Its role; null for an account that answered and was removed since "
                    "(its answers stay in the log and count).")
    answers: int = Field(description="Answers it gave.")
    comparisons: int | None = Field(
        description="The comparisons its answers stated among the treatments weighed "
                    "(null where the session weighs no answer by who gave it).")
    mistake_rate: float | None = Field(
        description="The share of its comparisons the recommendation takes to be mistaken: "
                    "estimated from the answers (reliability=estimated), else 0.1 for all.")
    mistake_interval: list[float] | None = Field(
        description="The 90% interval of its rate of mistakes, [low, high].")
    agreement: float | None = Field(
        description="How far the rest of the panel backs its answers: for each comparison "
                    "it stated, the probability the other answers give it, averaged (1: "
                    "all backed; 0.5: the others say nothing of them; 0: all contradicted).")
    contradicted: int | None = Field(
        description="Its comparisons that the other answers make more likely wrong than "
                    "right.")
    flagged: bool = Field(description="Its answers run against the panel's: 5 comparisons "
                                      "or more, and an agreement below 0.5.")


class SplitOut(Out):
    policies: list[int] = Field(description="The two treatments, by id.")
    for_first: list[str] = Field(description="Who put the first above the second.")
    for_second: list[str] = Field(description="Who put the second above the first.")


class PanelOut(Out):
    session_id: str
    n_answers: int
    reliability: Literal["fixed", "estimated"] | None = Field(
        description="How the recommendation weighs each member's answers (the session's "
                    "setting); null where it weighs no answer by who gave it (`reason`).")
    reason: str | None = None
    members: list[PanelMemberOut] = Field(
        description="The owner, the members in the order they were added, then anyone who "
                    "answered and was removed since.")
    alpha: float | None = Field(
        description="Krippendorff's alpha (nominal) over the pairs of treatments two "
                    "members or more compared: 1 when they always agree, 0 as often as "
                    "chance, below 0 less; null where no pair was compared by two.")
    shared_pairs: int = Field(description="The pairs of treatments two members or more "
                                          "compared.")
    splits: list[SplitOut] = Field(description="The pairs members ordered both ways, with "
                                               "who said which.")
    recommended: int = Field(description="The recommended treatment's policy id.")
    probability: float | None = Field(
        description="The probability that it is the best of those shown (null where the "
                    "recommendation is the winner of the comparisons).")


class HistoryOut(Out):
    session_id: str
    emulated: bool
    open_query_id: int
    entries: list[HistoryEntryOut] = Field(description="The page's answered queries, oldest "
                                                       "first.")
    next: str | None = Field(None, description="The next page's address (its `limit` and "
                                               "`cursor`), or null on the last.")


class SessionPageOut(Out):
    """A page of the user's sessions, newest first."""

    items: list[SessionOut]
    next: str | None = Field(description="The next page's address (its `limit` and "
                                         "`cursor`), or null on the last.")


class PolicyOut(Out):
    id: int
    first_query: int = Field(description="The first query that showed it.")
    params: list[float] = Field(description="θ[0:30] hidden weights row-major, θ[30:40] output "
                                            "weights, θ[40] output bias.")
    trajectory: TrajectoryOut
    score: float = Field(description="max over months of max(tumor, toxicity); lower is better.")


class CoverageOut(Out):
    visited: list[list[bool]] = Field(
        description="Per grid point (rows toxicity, columns tumor): whether a month of some "
                    "treatment of the session (of some patient) lies within one grid step.")
    share: float = Field(description="The share of the grid visited.")
    tumor: list[float] | None = Field(description="The tumor sizes visited: [lowest, highest].")
    toxicity: list[float] | None = Field(description="The toxicities visited: "
                                                     "[lowest, highest].")
    states: int = Field(description="The months (of every patient) they were read off.")
    text: str = Field(description="What the dose outside them is: the caveat in words.")


class DoseMapOut(Out):
    tumor: list[float]
    toxicity: list[float]
    dose: list[list[float]] = Field(description="Rows follow toxicity, columns tumor.")
    coverage: CoverageOut = Field(description="Where the session's treatments went: the "
                                              "policy was learned only there.")


class BestOut(PolicyOut):
    n_answers: int
    dose_map: DoseMapOut
    outcome: OutcomeOut
    cohort: CohortViewOut | None = Field(None, description="Its fan and every patient's course.")
    reference: ReferenceOut | None
    comparison: str | None = Field(description="The recommendation beside the reference.")
    progress: ProgressOut
    confidence: float | None = Field(
        None, description="recommend=evidence: the probability, from every answer, that this "
                          "is the best of the treatments shown; else null.")
    confidence_text: str | None = Field(None, description="The same in words.")
    stop: StopOut | None = Field(None, description="Whether the clinician can stop (as the "
                                                   "query says).")


class RegionOut(Out):
    kind: Literal["rewards", "penalises"]
    weight: float
    tumor: str
    toxicity: str
    dose: str
    text: str


class UtilityOut(Out):
    method: Method
    n_answers: int
    weights: list[float] | None = Field(description="J_t's weights over the visitation bins.")
    layout: dict[str, Any] | None = Field(description="The bin layout the weights follow.")
    reason: str | None = Field(description="Why there are no weights, when there are none.")
    regions: list[RegionOut] = Field(
        description="The cells J_t rewards and penalises most, in words (empty before the "
                    "first answer).")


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


class ImportedOut(Out):
    session_id: str = Field(description="The new session's id.")
    session: SessionOut


class JobOut(Out):
    """Long work (a replay, an import) run outside the request that asked for it."""

    id: str
    kind: Literal["replay", "import"]
    state: Literal["queued", "running", "done", "failed"] = Field(
        description="queued → running → done or failed; a job whose worker stopped is "
                    "queued again once, then failed, never left running.")
    done: int = Field(description="Answers re-run so far (written every second or so).")
    total: int = Field(description="Answers to re-run.")
    session_id: str | None = Field(description="The session replayed, or the one an import "
                                               "made (once done).")
    result: ReplayOut | ImportedOut | None = Field(
        description="Once done: a replay's result (as GET /replay gives it), or the "
                    "imported session and its id.")
    error: str | None = Field(description="Once failed: why, in the words a request would "
                                          "have answered (an export that does not reproduce).")
    attempts: int = Field(description="Times a worker took it.")
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class HealthOut(Out):
    status: str
    version: str
    database: str




class LearnedOnOut(Out):
    tumor: list[float] | None = Field(description="[lowest, highest] tumor size visited.")
    toxicity: list[float] | None = Field(description="[lowest, highest] toxicity visited.")
    states: int = Field(description="Months of treatment (of every patient) read.")


class PolicyFileOut(Out):
    format: Literal["prefpolicy-policy"]
    version: Literal[1]
    session_id: str
    session_name: str
    policy_id: int
    params: list[float] = Field(description="The 41 parameters θ.")
    layout: dict[str, Any] = Field(description="How θ computes a dose from (tumor, toxicity).")
    patient: dict[str, float] = Field(description="The patient it was learned for.")
    horizon: int
    cohort: SessionCohortOut | None = Field(description="The cohort it was learned for, if any.")
    trajectory: TrajectoryOut = Field(description="The treatment it gave that patient (a "
                                                  "cohort's monthly median).")
    outcome: OutcomeOut
    learned_on: LearnedOnOut = Field(description="The states the session's treatments "
                                                 "visited: where the policy was learned.")
    caveat: str = Field(description="What its dose is outside them, in words.")
