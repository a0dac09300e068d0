"""The persistence steps of the service: find a session, rebuild its learner from the
latest snapshot, tell it an answer, and write the answer, the snapshot and the new
policies in the caller's transaction."""

from __future__ import annotations

import math
import secrets
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from datetime import datetime
from typing import Any, TypeVar

from ..core.answers.preferences import AnswerError, normalize_ranking
from ..core.learn.learner import FULL_STATE_VERSION, Learner, LearnerConfig
from ..store import Repository
from ..store.models import SessionRow, utcnow
from .bounds import FitMeter, OutOfBounds
from .errors import Conflict, Forbidden, Invalid, NotFound, brief
from .views import query_view

T = TypeVar("T")


# The roles on a session, each allowed what the ones before it are: an observer reads,
# an expert also answers (and undoes its own last answer, runs auto), the owner also
# deletes and replays the session and changes its panel.
ROLES = ("observer", "expert", "owner")
# What a request needs of the user's role.
NEEDS = {"read": "observer", "answer": "expert", "own": "owner"}


def session_access(repo: Repository, user: str, sid: str, need: str = "read") -> SessionRow:
    """The session ``sid``, if ``user`` may do what ``need`` says on it
    (:func:`check_role`); NotFound if ``user`` has no role on it."""
    row, role = _found(repo.session_role, user, sid)
    check_role(role, need, user, sid)
    return row


def session_role(repo: Repository, user: str, sid: str) -> tuple[SessionRow, str]:
    """The session ``sid`` and ``user``'s role on it ("owner", "expert" or "observer");
    NotFound if it has none."""
    return _found(repo.session_role, user, sid)


def session_log_access(repo: Repository, user: str, sid: str, need: str = "read"
                       ) -> tuple[SessionRow, tuple, str]:
    """The session's row, its log's version (:func:`log_version`) and ``user``'s role,
    in one query, as :func:`session_access` allows."""
    row, version, role = _found(repo.session_log, user, sid)
    check_role(role, need, user, sid)
    return row, version, role


def log_version_access(repo: Repository, user: str, sid: str, need: str = "read") -> tuple:
    """The session's log version (locked in a write transaction), without its row, as
    :func:`session_access` allows."""
    version, role = _found(repo.log_version, user, sid)
    check_role(role, need, user, sid)
    return version


def check_role(role: str, need: str, user: str, sid: str) -> None:
    """Refuse (:class:`Forbidden`, naming why) a user whose ``role`` on session ``sid``
    does not allow what ``need`` ("read", "answer" or "own") says."""
    if ROLES.index(role) >= ROLES.index(NEEDS[need]):
        return
    if need == "answer":
        raise Forbidden(f"{user} is an observer of session {sid}: an observer reads the "
                        f"session, and only its owner and its experts answer, undo or run "
                        f"auto", problem="not-an-expert", role=role)
    raise Forbidden(f"{user} is {'an' if role[0] in 'aeiou' else 'a'} {role} of session "
                    f"{sid}: only its owner deletes or replays it and changes its members",
                    problem="not-the-owner", role=role)


def _found(find: Callable[[str, str], T | None], user: str, sid: str) -> T:
    """``find(user, sid)``, or NotFound when it finds nothing: no such session, or one
    the user has no role on (as if it did not exist)."""
    # An id no session can have (too long, a NUL) is no session, not a database error.
    found = find(user, sid) if len(sid) <= 32 and "\x00" not in sid else None
    if found is None:
        raise NotFound(f"no session {sid!r}")
    return found


def learner_experts(repo: Repository, row: SessionRow, n: int) -> list[str | None]:
    """Who the learner was told gave each of the session's first ``n`` answers: the
    account's name, but None (no one named, as before panels) for the owner's, and for
    a row from before the column (:attr:`~prefpolicy.store.models.AnswerRow.answered_by`),
    which is the owner's.  A session no member answered tells the learner what it told
    before panels, bit for bit."""
    names = repo.answerers(row.id, n)
    if all(name is None for name in names):
        return list(names)
    owner = repo.owner_name(row)
    return [None if name == owner else name for name in names]


def learner_after(repo: Repository, row: SessionRow, n: int) -> Learner:
    """The learner after ``n`` answers: the latest snapshot, plus any answers it lacks."""
    snapshot = repo.latest_snapshot(row.id, at_most=n)
    start = 0 if snapshot is None else snapshot.seq
    old = snapshot is not None and snapshot.state.get("version") == FULL_STATE_VERSION
    rankings = repo.rankings(row.id, n) if start < n or not old else []
    experts = learner_experts(repo, row, n) if rankings else []
    if snapshot is None:
        learner = Learner(LearnerConfig.from_dict(row.config), row.seed)
    elif old:
        learner = Learner.from_state(snapshot.state)
    else:
        # A compact state: the parameters, the answers and who gave them are the
        # tables' (append-only).
        learner = Learner.from_state(snapshot.state, answers=rankings, experts=experts,
                                     params=repo.params(row.id, snapshot.state["n_policies"]))
    for ranking, expert in zip(rankings[start:n], experts[start:n], strict=True):
        learner.tell(ranking, expert=expert)
    return learner


def utility_seq(summary: Mapping) -> int:
    """The snapshot that holds the J_t of the one summed up: the one whose answer last
    refitted it, where the open placement began (see
    :class:`~prefpolicy.store.models.SnapshotRow`)."""
    return summary["n_answers"] - summary["query"]["step"]


def utility_at(repo: Repository, row: SessionRow, seq: int) -> list | None:
    """J_t's weights as shown after ``seq`` answers (rebuilt when no snapshot keeps them)."""
    summary = repo.summary(row.id, seq)
    if summary is None:
        weights = learner_after(repo, row, seq).utility_weights()
        return None if weights is None else weights.tolist()
    return repo.utility(row.id, utility_seq(summary))


def summarize(learner: Learner) -> dict:
    query = learner.ask()
    recommended, confidence = learner.recommendation()
    # At a new candidate only (the stop advice's moment): mid-placement, a restored
    # learner would refit its posterior for nothing.
    chance = learner.improvement_chance() if query.step == 0 else None
    # Each expert's estimated rate of mistakes, where the session estimates them (a
    # summary of any other session has what it had before).
    estimated = learner.reliability() if learner.config.reliability == "estimated" else ()
    return {
        "query": {"id": query.index, "kind": query.kind, "step": query.step,
                  "candidate": int(query.candidate), "policies": [int(p) for p in query.policies]},
        "n_answers": len(learner.answers), "n_calls": learner.n_calls,
        "n_comparisons": learner.n_comparisons, "best": int(learner.best),
        "sigma": float(learner.sigma), "alpha": float(learner.alpha),
        "conflicts": [[int(p) for p in group] for group in learner.conflicts],
        # The policy recommended, and its probability of being the best (None: the
        # best from the comparisons won, as every session before these keys).
        "recommended": int(recommended), "confidence": confidence,
        # ppl-ei: the posterior probability that the candidate on show is better.
        "improvement_chance": chance,
        **({"reliability": [{"expert": r.expert, "mistake_rate": r.lapse} for r in estimated]}
           if estimated else {}),
    }


def reliability_view(summary: Mapping, owner: str) -> list[dict] | None:
    """A summary's estimated rates of mistakes by account name (the owner's answers name
    no expert: its name here); None where the session estimates none."""
    found = summary.get("reliability")
    if found is None:
        return None
    return [{"expert": owner if r["expert"] is None else r["expert"],
             "mistake_rate": r["mistake_rate"]} for r in found]


def summary_at(repo: Repository, row: SessionRow, seq: int) -> dict:
    summary = repo.summary(row.id, seq)
    return summary if summary is not None else summarize(learner_after(repo, row, seq))


def learner_record(learner: Learner, first_pid: int) -> dict:
    """What to store of the learner after its latest answer, and the policies it proposed since.

    J_t's weights only where they changed, and the state without what the
    tables keep: each record has a size that does not grow with the session.
    """
    summary = summarize(learner)
    refitted = summary["query"]["step"] == 0
    weights = learner.utility_weights() if refitted else None
    return {"summary": summary, "state": learner.compact_state(),
            "utility": None if weights is None else weights.tolist(),
            "policies": [_policy_row(learner, pid, summary["n_answers"])
                         for pid in range(first_pid, summary["query"]["candidate"] + 1)]}


def tell_answer(learner: Learner, ranking: object, *, source: str,
                answered_by: str | None = None, by_owner: bool = True,
                expert: Mapping | None = None, created_at: datetime | None = None,
                meter: FitMeter | None = None, note: str | None = None) -> tuple[dict, dict]:
    """Tell the learner an answer: the answer's log row and the record of the learner after it.

    ``answered_by`` names the account that gave it; the learner is told it as the
    answer's expert unless ``by_owner`` (the session's owner's answers name no one, as
    before panels: see :func:`learner_experts`).  With the setting
    ``reliability="fixed"``, the default, no number depends on the name.  ``expert`` is
    the emulated expert of an "auto" answer.

    ``meter`` counts the refit of J_t the answer leads to, and refuses it
    (:class:`~prefpolicy.service.bounds.OutOfBounds`) when it would cost the request too much.
    """
    query = learner.ask()
    try:
        learner.tell(ranking, expert=None if by_owner else answered_by, before_fit=meter)
    except AnswerError as exc:
        raise Invalid(f"ranking: {exc}") from exc
    answer = {"seq": query.index, "query_id": query.index,
              "shown": [int(p) for p in query.policies],
              "ranking": [list(level) for level in learner.answers[-1]], "source": source,
              "expert": None if expert is None else dict(expert),
              "created_at": created_at or utcnow(), "note": note or None,
              "answered_by": answered_by}
    return answer, learner_record(learner, int(query.candidate) + 1)


def write_record(repo: Repository, sid: str, record: dict, answer: dict | None = None) -> dict:
    _check_finite(record["policies"])
    if answer is not None:
        repo.add_answer(session_id=sid, **answer)
    repo.add_policies(sid, record["policies"])
    repo.add_snapshot(sid, record["summary"]["n_answers"], state=record["state"],
                      summary=record["summary"], utility=record["utility"])
    return record["summary"]


def _check_finite(policies: Sequence[Mapping]) -> None:
    """Refuse a patient whose model leaves the floating-point range under some policy."""
    for policy in policies:
        traj = policy["trajectory"]
        courses = [traj] if "patients" not in traj else [
            {k: traj[k][i] for k in ("tumor", "toxicity", "survival")}
            for i in range(traj["patients"])]
        for k, course in enumerate(courses):
            values = [*course["tumor"], *course["toxicity"], *course["survival"]]
            if math.isfinite(policy["score"]) and all(math.isfinite(v) for v in values):
                continue
            who = "the patient's model" if len(courses) == 1 else \
                f"the model of cohort patient {k}"
            raise Invalid(f"{who} diverges under policy {policy['pid']}: tumor, toxicity or "
                          "survival leave the range of numbers within the horizon; choose "
                          "smaller model parameters, initial state or horizon")


def tell_and_write(repo: Repository, row: SessionRow, learner: Learner, ranking: object,
                   **how: Any) -> dict:
    answer, record = tell_answer(learner, ranking, **how)
    return write_record(repo, row.id, record, answer)


def _policy_row(learner: Learner, pid: int, first_seq: int) -> dict:
    trajectory = learner.trajectory(pid)
    return {"pid": pid, "first_seq": first_seq, "params": learner.params(pid).tolist(),
            "trajectory": trajectory.to_dict(), "score": float(trajectory.score())}


def open_query_id(row: SessionRow, n: int) -> int:
    """The id of the open query of session ``row`` after ``n`` answers: ids are never
    reused, since every answer and every undo moves it on (``SessionRow.undos``)."""
    return n + 2 * row.undos


def query_id_at(repo: Repository, row: SessionRow, seq: int, n: int) -> int:
    """The id of the query at log position ``seq`` of ``n`` answers: the open one's, or
    the id its answer was given to."""
    return open_query_id(row, n) if seq >= n else repo.stored_answer(row.id, seq).query_id


def answered_again(repo: Repository, row: SessionRow, n: int, query_id: int, ranking: object, *,
                   source: str, note: str | None, answered_by: str) -> dict:
    """The response to an answer for a query other than the open one: the first
    response again if it is the answer stored for that query (given by the same
    account), else a Conflict that says what differs, or that the query is no longer
    open, with the open query's id."""
    open_id = open_query_id(row, n)
    stored = repo.answer_to(row.id, query_id)
    if stored is None:
        why = ("has not been asked yet" if query_id > open_id else
               "is no longer open: its answer was undone, and undo reopens a query with a "
               "new id")
        raise Conflict(f"query {query_id} {why}; the open query is {open_id}",
                       problem="query-not-open", open_query_id=open_id)
    try:
        given = [list(level) for level in normalize_ranking(ranking, stored.shown)]
    except AnswerError:
        given = None
    stored_by = stored.answered_by or repo.owner_name(row)
    differs = [what for what, mine, theirs in (
        ("ranking", given, stored.ranking), ("note", note or None, stored.note),
        ("source", source, stored.source), ("answerer", answered_by, stored_by))
        if mine != theirs]
    if differs:
        first = {"ranking": f"ranking {stored.ranking}", "note": f"note {brief(stored.note)}",
                 "source": f"source {stored.source!r}", "answerer": f"by {stored_by}"}
        raise Conflict(f"query {query_id} was already answered, with "
                       f"{', '.join(first[d] for d in differs)}; this answer differs in its "
                       f"{' and '.join(differs)}, and the stored one stays (undo it to answer "
                       f"again); the open query is {open_id}", problem="answer-differs",
                       open_query_id=open_id)
    seq = stored.seq + 1
    return query_view(repo, row, summary_at(repo, row, seq),
                      query_id=query_id_at(repo, row, seq, n))


def log_version(repo: Repository, sid: str, n: int) -> tuple:
    """What identifies a log of ``n`` answers: an undo followed by another answer
    gives the same count but another last answer (its row and its time)."""
    last = repo.answer_stamp(sid, n - 1) if n else None
    return (n, None) if last is None else (n, *last)


def new_session_id() -> str:
    return secrets.token_hex(8)


@contextmanager
def refused(advice: str) -> Iterator[None]:
    """A refit beyond the work one request may cost, refused as a 422 naming it."""
    try:
        yield
    except OutOfBounds as exc:
        raise Invalid(f"{exc.field}: {exc}{advice}") from exc
