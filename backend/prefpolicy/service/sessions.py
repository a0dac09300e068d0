"""The operations on sessions, over one database: create, list, query, answer, undo,
auto, replay, history, the best policy and its files.

An answer reads the session and its latest snapshot, tells the learner the answer with
no transaction open (the fit and the self-training: the long part), and writes the
answer, the snapshot and the new policies in a short write transaction that first
checks that the log has not moved meanwhile (optimistic concurrency, see
``Service._advance``).  Nothing needs to be kept in memory between calls, so any server
process can serve any request; the learner the last answer left is kept only as a cache
(:mod:`.learner_cache`).  ``auto`` is one such answer after another; an import re-runs the
whole log before it opens its one transaction.

A session is a pure function of its config, its seed and its answer log; the learner
snapshot stored with each answer is a cache of that log, and the emulated expert's
answer at log position k is drawn with ``default_rng([seed, 1, k])`` so that no random
state needs storing either.

The refusals are those of :mod:`.errors`; the checks of a request live in
:mod:`.checks` and :mod:`.bounds`, the persistence steps in :mod:`.records`, log
re-runs in :mod:`.replay`, export and import in :mod:`.exchange` (held as
``service.exchange``) and what is shown in :mod:`.views`.

Their routes are `api/routes/sessions.py`'s.
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .. import __version__
from ..core.learn.learner import Learner, LearnerConfig
from ..core.learn.methods import parts_of
from ..core.sim.features import BinLayout
from ..core.sim.policy import dose_map
from ..store import Database, IntegrityError
from ..store.models import LOCAL_USER, SessionRow, utcnow
from .audit import verify
from .bounds import MAX_SESSION_ANSWERS, AnswerMeter, FitMeter, OutOfBounds, check_work
from .checks import (
    check_display,
    check_expert,
    check_noise,
    learner_config,
    learner_errors,
    start_settings,
)
from .describe import utility_regions
from .errors import Conflict, Forbidden, Invalid, NotFound, ServiceError
from .exchange import Exchange
from .keys import Reply, once
from .learner_cache import LearnerCache
from .members import Members
from .outcomes import COVERAGE_CAVEAT, coverage, recommended
from .records import (
    answered_again,
    learner_after,
    learner_record,
    log_version,
    log_version_access,
    new_session_id,
    open_query_id,
    refused,
    reliability_view,
    session_access,
    session_log_access,
    summary_at,
    tell_answer,
    utility_at,
    write_record,
)
from .replay import emulated_answer
from .views import (
    display_of,
    outcome_view,
    policy_document,
    policy_view,
    query_view,
    recommendation_view,
    session_view,
    shown_view,
)

DOSE_MAP_POINTS = 29


def _learned_on(shown: Sequence[Mapping], config: Mapping) -> dict:
    """The states a policy file says its policy was learned on."""
    seen = coverage(shown, *dose_map_grid(config))
    return {"tumor": seen["tumor"], "toxicity": seen["toxicity"], "states": seen["states"]}


def dose_map_grid(config: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """The (tumor, toxicity) points the dose map is drawn on: the feature bins' extent."""
    layout = BinLayout(**config["bins"])
    return (np.linspace(0.0, layout.tumor_width * layout.tumor_bins, DOSE_MAP_POINTS),
            np.linspace(0.0, layout.toxicity_width * layout.toxicity_bins, DOSE_MAP_POINTS))
# Times an answer is worked out again when the log moved while it was computed.
RETRIES = 3
PEAKS_UTILITY = ("this session's utility J_t weighs each patient's peak of tumor and "
                 "toxicity (features=peaks), not the visitation cells")
NO_UTILITY = {
    "es": "the (1+λ)-ES learns no utility: every offspring is shown to the expert",
    "ppl-parametric": "ppl-parametric learns J_t on the 41 policy parameters with a "
                      "Gaussian-kernel RankSVM, so it has no weights over the visitation features",
}


class SessionFull(Conflict):
    """The session holds the most answers a session may."""

    PROBLEM = "session-full"


LIVE_ADVICE = ("; with this solver the session cannot grow further here (export it to go on "
               "in Python, where the learner has no such limit)")


class Service:
    """The operations of the REST API, over one database; export and import are its
    ``exchange``'s (:class:`~prefpolicy.service.exchange.Exchange`), the panels its
    ``members``' (:class:`~prefpolicy.service.members.Members`)."""

    def __init__(self, db: Database, learners: LearnerCache | None = None):
        self.db = db
        self.learners = LearnerCache() if learners is None else learners
        self.exchange = Exchange(db)
        self.members = Members(db, self.learners)

    def once(self, user: str, route: str, key: str | None, body: Mapping,
             run: Callable[[], Reply]) -> Reply:
        """``run()``'s reply once per Idempotency-Key (see :mod:`.keys`)."""
        return once(self.db, user, route, key, body, run)

    # ================================================================ sessions
    def create_session(self, user: str, *, name: str, patient: Mapping, horizon: int,
                       method: str, query_mode: str, ranking_size: int = 4,
                       seed: int | None = None, expert: Mapping | None = None,
                       start: Mapping | None = None, settings: Mapping | None = None,
                       display: Mapping | None = None, cohort: Mapping | None = None) -> dict:
        if "horizon" in patient:
            raise Invalid("patient.horizon: the horizon is the top-level field horizon")
        display = check_display(display or {}, horizon)
        start = dict(start or {"kind": "random"})
        if start.get("kind") == "reference":
            if display["reference"]["kind"] != "constant":
                raise Invalid("start: the session has no reference treatment to start from")
            start = {"kind": "constant", "dose": display["reference"]["dose"]}
        settings = start_settings(start, settings or {})
        config = learner_config(method=method, query_mode=query_mode, ranking_size=ranking_size,
                                patient={**patient, "horizon": horizon}, settings=settings,
                                cohort=cohort)
        expert = check_expert(expert or {"kind": "human"})
        # Drawn here, then stored: the session is reproducible from what is saved.
        seed = secrets.randbelow(2**31) if seed is None else int(seed)
        with learner_errors():
            initial = learner_record(Learner(config, seed), 0)
        with self.db.write() as repo:
            row = repo.add_session(id=new_session_id(), owner_id=repo.ensure_user(user),
                                   name=name, config=config.to_dict(), expert=expert, seed=seed,
                                   created_at=utcnow(), display=display)
            return session_view(row, write_record(repo, row.id, initial))

    def sessions(self, user: str, after: tuple | None = None, limit: int | None = None
                 ) -> list[dict]:
        """The user's sessions, newest first: the first ``limit`` (all if None) after the
        one whose (created_at, id) is ``after``."""
        with self.db.read() as repo:
            return [session_view(row, summary)
                    for row, summary in repo.sessions(user, after, limit)]

    def session(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            return session_view(row, summary_at(repo, row, repo.n_answers(sid)))

    def delete_session(self, user: str, sid: str) -> None:
        with self.db.write() as repo:
            session_access(repo, user, sid, "own")
            repo.delete_session(sid)

    # ================================================================ queries
    def query(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row, (n, *_), _ = session_log_access(repo, user, sid)
            return query_view(repo, row, summary_at(repo, row, n))

    def answer(self, user: str, sid: str, query_id: int, ranking: object, source: str = "human",
               note: str | None = None) -> dict:
        """Record an answer to the open query and return the next one.

        An answer to an already answered query returns that answer's response
        again when it is the same answer, and is a :class:`Conflict` otherwise.
        """
        def decide(row: SessionRow, learner: Learner, by_owner: bool) -> tuple[dict, dict]:
            config = learner.config
            with learner_errors(), refused(LIVE_ADVICE):
                meter = FitMeter(config, "ranking", check_work(config, 1, "ranking"))
                return tell_answer(learner, ranking, source=source, answered_by=user,
                                   by_owner=by_owner, meter=meter, note=note)

        view = self._advance(user, sid, decide, asked=(query_id, ranking, source, note))
        assert view is not None  # asked for the view
        return view

    def _advance(self, user: str, sid: str,
                 decide: Callable[[SessionRow, Learner, bool], Any], *,
                 asked: tuple | None = None,
                 view: bool = True) -> dict | None:
        """One answer, the learner's work done with no transaction open.

        The session and its latest snapshot are read, ``decide(row, learner,
        by_owner)`` tells the learner the answer of ``user`` (its owner or not; the fit
        and the self-training: the long part), and the result is written in a short
        transaction that first checks that the log has not moved meanwhile
        (optimistic concurrency).
        If it has, an answer to a given query (``asked``: its id, ranking, source
        and note) is judged against what is stored now, exactly as if it had come
        later (the same answer again: the same response; another, or a query no
        longer open: 409); otherwise the work is done again on the new state.
        ``view=False`` returns nothing instead of the next query.
        """
        for _ in range(RETRIES):
            with self.db.read() as repo:
                row, version, role = session_log_access(repo, user, sid, "answer")
                n = version[0]
                if n >= MAX_SESSION_ANSWERS and (asked is None
                                                 or asked[0] == open_query_id(row, n)):
                    raise SessionFull(f"session {sid} holds {n:,} answers, the most a session "
                                      f"may (so that its export imports back whole); export "
                                      f"it to go on in Python, where the learner has no such "
                                      f"limit")
                if asked is not None and asked[0] != open_query_id(row, n):
                    query_id, ranking, source, note = asked
                    return answered_again(repo, row, n, query_id, ranking, source=source,
                                          note=note, answered_by=user)
                learner = self.learners.take(sid, version)
                if learner is None:
                    with learner_errors():
                        learner = learner_after(repo, row, n)
            answer, record = decide(row, learner, role == "owner")
            answer["query_id"] = open_query_id(row, n)
            written = None
            try:
                with self.db.write() as repo:
                    if log_version_access(repo, user, sid, "answer") == version:
                        summary = write_record(repo, sid, record, answer)
                        written = log_version(repo, sid, n + 1)
            except IntegrityError:
                # A writer that did not queue on the session's row stored answer n first.
                written = None
            if written is not None:
                # Committed: the learner is the one the log's new version restores to.
                self.learners.put(sid, written, learner)
                return self._next_query(user, sid, summary, written) if view else None
        raise Conflict(f"session {sid} kept changing while the answer was computed; "
                       f"reload the open query and answer again", problem="session-busy")

    def _next_query(self, user: str, sid: str, summary: Mapping, written: tuple) -> dict:
        """The query after an answer just committed, read once the write lock is released.

        It shows only rows of that answer and earlier ones, which later answers
        leave alone: while the answer is still in the log (``written``, its
        version, still names it) the view is the one the write transaction would
        have read.  Undone in between, the answer's policies may be gone: then
        the session is shown as it is now, as a reload would.
        """
        with self.db.read() as repo:
            if log_version(repo, sid, written[0]) == written:
                return query_view(repo, session_access(repo, user, sid), summary)
            row, (n, *_), _ = session_log_access(repo, user, sid)
            return query_view(repo, row, summary_at(repo, row, n))

    def undo(self, user: str, sid: str, query_id: int) -> dict:
        """Drop the answer to query ``query_id``, which must be the last one; the query
        it answered opens again, with a new id.

        Safe to retry: sent again once it has succeeded, with nothing answered
        since, it drops nothing and returns the same query.  Any other query is a
        Conflict that names the last answered one.  An expert undoes only an answer
        of its own; the owner, any.
        """
        with self.db.write() as repo:
            row = session_access(repo, user, sid, "answer")
            n = repo.n_answers(sid)
            last = repo.answer(sid, n - 1) if n else None
            if last is not None and last.query_id == query_id:
                owner = repo.owner_name(row)
                given_by = last.answered_by or owner
                if user not in (owner, given_by):
                    raise Forbidden(f"the answer to query {query_id} was given by "
                                    f"{given_by}: an expert undoes only its own answers, "
                                    f"the session's owner any", problem="not-your-answer",
                                    answered_by=given_by)
                repo.delete_answer(sid, n - 1)
                repo.delete_snapshots_after(sid, n - 1)
                repo.delete_policies_after(sid, n - 1)
                repo.count_undo(row, query_id)
                return query_view(repo, row, summary_at(repo, row, n - 1))
            if row.undone_query_id == query_id and (last is None or last.query_id < query_id):
                return query_view(repo, row, summary_at(repo, row, n))  # already undone
            open_id = open_query_id(row, n)
            if last is None:
                raise Conflict(f"session {sid} has no answer to undo; the open query is "
                               f"{open_id}", problem="nothing-to-undo", open_query_id=open_id)
            raise Conflict(f"query {query_id} is not the last answered query: an undo drops "
                           f"only the last answer, that of query {last.query_id} (the open "
                           f"query is {open_id})", problem="undo-not-last",
                           open_query_id=open_id, last_query_id=last.query_id)

    def auto(self, user: str, sid: str, n: int, noise: Mapping | None = None) -> dict:
        """Let an emulated expert answer ``n`` queries; returns the open query after them.

        The expert is ``noise`` if given, else the session's emulated expert,
        else (human sessions) the oracle.  Each answer is its own transaction,
        so that a long run never holds the database's write lock for long;
        should it fail part-way, the answers given so far stay.  The answers
        are as many as fit in one request's work, each priced just before it
        is given (:class:`~.bounds.AnswerMeter`), at most ``n``; where the next
        does not fit, ``auto_stopped`` says why.
        """
        with self.db.read() as repo:
            row = session_access(repo, user, sid, "answer")
        if noise is not None:
            spec = check_noise(noise)
        elif row.expert["kind"] == "emulated":
            spec = dict(row.expert["noise"])
        else:
            spec = {"kind": "oracle"}
        # Each answer is priced just before it is given, against what is left of the
        # request's work; the run stops where the next would not fit, and n only caps it.
        meter = AnswerMeter(LearnerConfig.from_dict(row.config), "n")

        def decide(row: SessionRow, learner: Learner, by_owner: bool) -> tuple[dict, dict]:
            with learner_errors():
                return tell_answer(learner, emulated_answer(spec, row.seed, learner),
                                   source="auto", answered_by=user, by_owner=by_owner,
                                   expert=spec, meter=meter)

        stopped = None
        for given in range(n):
            try:
                meter.next_answer()
                # Reloaded every time: another client may have answered or undone in between.
                self._advance(user, sid, decide, view=False)
            except OutOfBounds as exc:
                if given == 0:  # priced as the same ranking through /answers would be
                    raise Invalid(f"n: the first answer {exc}{LIVE_ADVICE}") from exc
                stopped = f"after {given} of {n} answers: the next {exc}"
                break
            except SessionFull as exc:
                if given == 0:
                    raise
                stopped = f"after {given} of {n} answers: {exc}"
                break
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            view = query_view(repo, row, summary_at(repo, row, repo.n_answers(sid)))
        return {**view, "auto_stopped": stopped}

    # ================================================================ reading
    def history(self, user: str, sid: str, after: int | None = None,
                limit: int | None = None) -> dict:
        """Every answered query (the first ``limit`` after seq ``after``; all of them
        if both are None), with the learner after it."""
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            answers = repo.answers(sid, after, limit)
            owner = repo.owner_name(row)
            if after is None and limit is None:
                n, summaries = len(answers), repo.summaries(sid)
            else:
                n = repo.n_answers(sid)
                summaries = {seq: summary for seq, (summary, _) in repo.snapshots_between(
                    sid, answers[0].seq, answers[-1].seq + 2, utility=False).items()
                } if answers else {}
            emulated = row.expert["kind"] == "emulated"
            display = display_of(row)
            bests = {recommended(summaries[a.seq + 1]) for a in answers}
            best_rows = repo.policies(sid, sorted(bests))
            outcomes = {pid: outcome_view(p.trajectory, display) for pid, p in best_rows.items()}
            entries = []
            for a in answers:
                before, then = summaries[a.seq], summaries[a.seq + 1]
                entries.append({
                    "seq": a.seq, "query_id": a.query_id, "kind": before["query"]["kind"],
                    "step": before["query"]["step"],
                    "shown": shown_view(a.shown, before["best"]), "ranking": a.ranking,
                    "source": a.source, "expert": a.expert, "answered_at": a.created_at,
                    "sigma": then["sigma"], "alpha": then["alpha"],
                    "n_calls": then["n_calls"], "n_comparisons": then["n_comparisons"],
                    "best": then["best"], "recommended": recommended(then),
                    "conflicts": then["conflicts"],
                    "recommended_score": (best_rows[recommended(then)].score if emulated
                                          else None),
                    "recommended_outcome": outcomes[recommended(then)], "note": a.note,
                    "answered_by": a.answered_by or owner,
                    "reliability": reliability_view(then, owner),
                })
                # The names before (the recommended policy's, despite "best").
                entries[-1]["best_score"] = entries[-1]["recommended_score"]
                entries[-1]["best_outcome"] = entries[-1]["recommended_outcome"]
            return {"session_id": sid, "emulated": emulated,
                    "open_query_id": open_query_id(row, n),
                    "entries": entries}

    def policy(self, user: str, sid: str, pid: int) -> dict:
        with self.db.read() as repo:
            session_access(repo, user, sid)
            policy = repo.policy(sid, pid)
            if policy is None:
                raise NotFound(f"session {sid} has no policy {pid} "
                               f"(policies 0 … {repo.n_policies(sid) - 1})")
            return policy_view(policy)

    def policy_file(self, user: str, sid: str, pid: int) -> dict:
        """A policy on its own: what running it needs, anywhere (see ``policy_document``)."""
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            policy = repo.policy(sid, pid)
            if policy is None:
                raise NotFound(f"session {sid} has no policy {pid} "
                               f"(policies 0 … {repo.n_policies(sid) - 1})")
            shown = [p.trajectory for p in repo.policies(sid).values()]
        return {**policy_document(row, policy, display_of(row)),
                "learned_on": _learned_on(shown, row.config), "caveat": COVERAGE_CAVEAT}

    def best(self, user: str, sid: str) -> dict:
        """The recommended policy, its treatment, and its dose over a (tumor, toxicity) grid."""
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            summary = summary_at(repo, row, repo.n_answers(sid))
            policy = repo.policy(sid, recommended(summary))
            assert policy is not None  # the recommended policy is stored
            recommendation = recommendation_view(repo, row, policy, summary)
            shown = [p.trajectory for p in repo.policies(sid).values()]
        tumor, toxicity = dose_map_grid(row.config)
        doses = dose_map(np.asarray(policy.params, dtype=float), tumor, toxicity)
        return {**policy_view(policy), "n_answers": summary["n_answers"],
                "dose_map": {"tumor": tumor.tolist(), "toxicity": toxicity.tolist(),
                             "dose": doses.tolist(),
                             "coverage": coverage(shown, tumor, toxicity)}, **recommendation}

    def utility(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            n = repo.n_answers(sid)
            weights = utility_at(repo, row, n)
        method = row.config["method"]
        linear = parts_of(LearnerConfig.from_dict(row.config)).utility.linear
        if not linear or row.config.get("features") == "peaks":
            reason = NO_UTILITY.get(method, PEAKS_UTILITY)
            return {"method": method, "n_answers": n, "weights": None, "layout": None,
                    "reason": reason, "regions": []}
        layout = BinLayout(**row.config["bins"])
        weights = np.asarray(weights, dtype=float).tolist()
        return {"method": method, "n_answers": n, "weights": weights,
                "layout": layout.to_dict(), "reason": None,
                "regions": utility_regions(weights, layout)}

    def health(self) -> dict:
        with self.db.read() as repo:
            repo.ping()
        return {"status": "ok", "version": __version__, "database": self.db.engine.dialect.name}

    # ================================================================ replay, export, import
    def replay(self, user: str, sid: str,
               on_progress: Callable[[int], None] | None = None) -> dict:
        """Re-run the log from config and seed and compare everything stored, as the
        offline verifier compares an export (:func:`~prefpolicy.service.audit.verify`, on
        this session's export): every query's policies and their parameters, every
        emulated answer, σ, α, the best, the counts and J_t's weights after every answer,
        and every policy's treatment and score (``on_progress(k)`` told after k answers:
        a job's progress).  Only the session's owner replays it."""
        with self.db.read() as repo:
            session_access(repo, user, sid, "own")
        doc = self.exchange.export(user, sid)
        found = verify(doc, on_progress=on_progress, exact_floats=False)["first_divergence"]
        divergence = None if found is None else {
            "seq": found["seq"], "query_id": found["query_id"], "what": found["what"],
            "expected": found["recorded"], "got": found["replayed"]}
        return {"identical": divergence is None, "n_answers": len(doc["answers"]),
                "divergence": divergence}


__all__ = ["Conflict", "Invalid", "LOCAL_USER", "NotFound", "Service", "ServiceError"]
