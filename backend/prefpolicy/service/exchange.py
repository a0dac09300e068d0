"""Sessions out of and into the service: the JSON export (enough to rebuild a session),
the CSV of compared pairs, and the import that checks an export reproduces."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Mapping
from datetime import datetime
from typing import NamedTuple

from ..core.learner import Learner, LearnerConfig
from ..store import Repository
from ..store.models import utcnow
from .bounds import (
    JOB_ANSWER_NS,
    MAX_IMPORT_ANSWERS,
    MAX_IMPORT_SIMULATION_NS,
    MAX_REQUEST_NS,
    FitMeter,
    OutOfBounds,
    check_config,
    check_work,
    proposal_ns,
    rerun_ns,
)
from .checks import check_display, check_expert, check_noise, learner_errors
from .errors import Invalid
from .outcomes import outcome
from .records import (
    learner_record,
    new_session_id,
    owned_session,
    refused,
    tell_answer,
    utilities,
    write_record,
)
from .replay import in_words, numerics, rerun
from .views import display_of, policy_view, session_view

EXPORT_FORMAT = "prefpolicy-session"
EXPORT_VERSION = 1
# An import re-runs its log as a job (service/jobs.py), one answer at a time, so it
# takes as many answers as a session can grow to (bounds.MAX_IMPORT_ANSWERS): the
# server's own export always imports back.
# Each answer adds at most one policy to the archive; five times as many leaves room
# for the start, the reference and what later versions add.
MAX_IMPORT_POLICIES = 5 * MAX_IMPORT_ANSWERS
MAX_IMPORT_RANKED = 1000 * MAX_IMPORT_ANSWERS  # ids in all the answers' rankings


def import_size_error(body: bytes) -> str | None:
    """Why the raw text of an export is too large to import, read before it is parsed,
    or None.

    Every answer of an export has one ``"query_id"`` key and every policy one
    ``"first_query"``, and nothing else has either.  Their quoted forms cannot stand
    inside a JSON string, whose quotes are escaped, so counting them counts answers and
    policies (a key spelled with ``\\u`` escapes is missed, and left to
    :func:`check_import_size` after the parse): two scans of the bytes.
    """
    return _count_error(body.count(b'"query_id"'), body.count(b'"first_query"'))


def _count_error(answers: int, policies: int) -> str | None:
    """Why an export of that many answers and policies is too large to import, or None."""
    if answers > MAX_IMPORT_ANSWERS:
        return (f"answers: the export has {answers:,} answers; an import re-runs at most "
                f"{MAX_IMPORT_ANSWERS} in one request")
    if policies > MAX_IMPORT_POLICIES:
        return (f"policies: the export has {policies:,}; an import takes at most "
                f"{MAX_IMPORT_POLICIES}")
    return None


def check_import_size(data: object) -> None:
    """Refuse an export too large to import, from the lengths of its lists and its
    config's work per proposal alone: run first, before any of it is validated entry by
    entry or re-run, so that an edited export of 10⁵ answers costs no more than its
    parse.  What is malformed is left to the full validation that follows."""
    if not isinstance(data, Mapping):
        return
    answers, queries, policies = (data.get(k) for k in ("answers", "queries", "policies"))
    answers = answers if isinstance(answers, list) else []
    problem = _count_error(len(answers), len(policies) if isinstance(policies, list) else 0)
    if problem is not None:
        raise Invalid(problem)
    if isinstance(queries, list) and len(queries) > len(answers) + 1:
        raise Invalid(f"queries: the export has {len(queries):,}; an export of "
                      f"{len(answers)} answers has {len(answers) + 1}")
    ranked = sum(len(level) for a in answers if isinstance(a, Mapping)
                 and isinstance(a.get("ranking"), list)
                 for level in a["ranking"] if isinstance(level, list))
    if ranked > MAX_IMPORT_RANKED:
        raise Invalid(f"answers: the rankings hold {ranked:,} ids in all; an import takes at "
                      f"most {MAX_IMPORT_RANKED:,}")
    meta = data.get("session")
    try:
        config = check_config(LearnerConfig.from_dict(meta["config"])).resolved()
    except Exception:  # noqa: BLE001 - a malformed config is the full validation's to name
        return
    try:
        check_work(config, len(answers) + 1, "answers", MAX_IMPORT_SIMULATION_NS)
    except OutOfBounds as exc:
        raise Invalid(f"answers: {len(answers)} answers to re-run {exc}") from exc


def copy_name(name: str) -> str:
    """An imported session's name: the original's, marked as a copy (within 200 characters)."""
    return name if name.endswith(" (copy)") else f"{name[:193]} (copy)"


class Exchange:
    """Export and import over one database; :class:`~prefpolicy.service.sessions.Service`
    holds one as ``service.exchange``."""

    def __init__(self, db):
        self.db = db

    def export(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = owned_session(repo, user, sid)
            answers = repo.answers(sid)
            summaries = repo.summaries(sid)
            weights = utilities(summaries, repo.utilities(sid))
            policies = repo.policies(sid)
        queries = [{"id": k, **{key: summaries[k]["query"][key]
                                for key in ("kind", "step", "candidate", "policies")}}
                   for k in range(len(answers) + 1)]
        return {
            "format": EXPORT_FORMAT, "version": EXPORT_VERSION, "exported_at": utcnow(),
            "numerics": numerics(),
            "session": {"id": row.id, "name": row.name, "created_at": row.created_at,
                        "seed": row.seed, "config": row.config, "expert": row.expert,
                        "display": display_of(row)},
            "policies": [policy_view(p) for p in policies.values()],
            "queries": queries,
            "answers": [{
                "seq": a.seq, "query_id": a.query_id, "ranking": a.ranking,
                "source": a.source, "expert": a.expert, "answered_at": a.created_at,
                **{key: summaries[a.seq + 1][key]
                   for key in ("sigma", "alpha", "best", "n_calls", "n_comparisons")},
                "utility": weights[a.seq + 1], "note": a.note,
            } for a in answers],
        }

    def export_csv(self, user: str, sid: str) -> str:
        """One row per comparison pair an answer states (tied pairs in their given order),
        with both treatments' peaks and survival figure, and the answer's note."""
        with self.db.read() as repo:
            row = owned_session(repo, user, sid)
            answers = repo.answers(sid)
            display = display_of(row)
            figures = {pid: outcome(p.trajectory, display["survival_month"])
                       for pid, p in repo.policies(sid).items()}
        month = display["survival_month"]
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        columns = ("peak_tumor", "peak_toxicity", f"survival_month_{month}", "rmst")

        def figures_of(pid: int) -> list:
            f = figures[pid]
            return [f["peak_tumor"], f["peak_toxicity"], f["survival"], f["rmst"]]

        writer.writerow(["seq", "query_id", "better_id", "worse_id", "tie", "answered_at",
                         *(f"better_{c}" for c in columns), *(f"worse_{c}" for c in columns),
                         "note"])
        for a in answers:
            when = a.created_at.isoformat()
            for i, level in enumerate(a.ranking):
                pairs = [pair for j, x in enumerate(level)
                         for pair in [(x, y, 1) for y in level[j + 1:]]
                         + [(x, y, 0) for lower in a.ranking[i + 1:] for y in lower]]
                for x, y, tie in pairs:
                    writer.writerow([a.seq, a.query_id, x, y, tie, when, *figures_of(x),
                                     *figures_of(y), a.note or ""])
        return out.getvalue()

    def check_import(self, data: Mapping) -> ImportPlan:
        """The checks of an export that need no re-run (its format, config, expert,
        display and numbering): what a request does before it imports at once or queues
        the re-run as a job.  :class:`Invalid` names what is wrong."""
        if data.get("format") != EXPORT_FORMAT or data.get("version") != EXPORT_VERSION:
            raise Invalid(f"not a {EXPORT_FORMAT} export of version {EXPORT_VERSION}")
        meta = data["session"]
        answers, queries = data["answers"], data["queries"]
        try:
            config = check_config(LearnerConfig.from_dict(meta["config"])).resolved()
            # The re-run is bounded before it starts: one proposal per answer.
            simulation_ns = check_work(config, len(answers) + 1, "answers",
                                       MAX_IMPORT_SIMULATION_NS)
        except OutOfBounds as exc:
            raise Invalid(f"session.config.{exc.field} {exc}" if exc.field != "answers" else
                          f"answers: {len(answers)} answers to re-run {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise Invalid(f"session.config: {exc}") from exc
        try:
            expert = check_expert(meta["expert"])
            display = check_display(meta.get("display") or {}, config.patient.get("horizon", 12))
        except Invalid as exc:
            raise Invalid(f"session.{exc}") from exc
        seed = int(meta["seed"])
        for k, a in enumerate(answers):
            if a["seq"] != k or a["query_id"] != k:
                raise Invalid(f"answers[{k}] has seq {a['seq']} and query_id {a['query_id']}; "
                              f"the log must be numbered 0, 1, … in order")
        if len(queries) != len(answers) + 1:
            raise Invalid(f"the export has {len(answers)} answers, so it needs "
                          f"{len(answers) + 1} queries (the last one open), not {len(queries)}")
        for k, a in enumerate(answers):
            if a.get("expert") is not None:
                try:
                    check_noise(a["expert"])
                except Invalid as exc:
                    raise Invalid(f"answers[{k}].{exc}") from exc
        pairs = sum(ranking_pairs(a["ranking"]) for a in answers)
        return ImportPlan(config, expert, display, seed, simulation_ns,
                          rerun_ns(config, len(answers), len(data["policies"]), pairs))

    def import_session(self, user: str, data: Mapping, *, as_job: bool = False,
                       on_progress: Callable[[int], None] | None = None,
                       then: Callable[[Repository, dict], None] | None = None) -> dict:
        """Rebuild a session from :meth:`export` output, checking that its log reproduces it.

        In a request (``as_job`` false) the whole re-run is bounded as one request's work;
        in a job each answer is bounded as the answer it was (:data:`JOB_ANSWER_NS`),
        ``on_progress(k)`` is told after k answers, and ``then(repo, view)`` runs in the
        transaction that stores the session (a job's end, written with it)."""
        plan = self.check_import(data)
        config, meta, answers = plan.config, data["session"], data["answers"]
        exported = {p["id"]: p["params"] for p in data["policies"]}
        # The whole log is re-run before the database is touched, so that the
        # write lock is held only to store the result.
        with learner_errors():
            learner = Learner(config, plan.seed)
            steps = [(None, learner_record(learner, 0))]
            # In a request the refits and the answers' own cost get a request's 5 s on
            # top of the simulation; in a job each answer gets what an answer may take.
            meter = FitMeter(config, "answers", plan.simulation_ns,
                             plan.simulation_ns + MAX_REQUEST_NS)

            def tell(k: int, learner_now: Learner, answer: Mapping) -> None:
                nonlocal meter
                if as_job:
                    meter = FitMeter(config, "answers", proposal_ns(config), JOB_ANSWER_NS)
                meter.answer()
                steps.append(tell_answer(learner_now, answer["ranking"], source=answer["source"],
                                   expert=answer.get("expert"), note=answer.get("note"),
                                   created_at=_moment(answer["answered_at"]), meter=meter))
                if on_progress is not None:
                    on_progress(k + 1)

            advice = (" (an import re-runs each answer within the work one answer may take)"
                      if as_job else
                      f" (an import re-runs all {len(answers)} answers in one request)")
            with refused(advice):
                divergence = rerun(config, plan.seed, answers,
                                   [q["policies"] for q in data["queries"]],
                                   exported.get, learner=learner, on_answer=tell)
        if divergence is not None:
            raise Invalid(in_words(divergence, data.get("numerics")))
        with self.db.write() as repo:
            row = repo.add_session(id=new_session_id(), owner_id=repo.ensure_user(user),
                                   name=copy_name(meta["name"]), config=config.to_dict(),
                                   expert=plan.expert, seed=plan.seed, created_at=utcnow(),
                                   display=plan.display)
            for answer, record in steps:
                summary = write_record(repo, row.id, record, answer)
            view = session_view(row, summary)
            if then is not None:
                then(repo, view)
            return view


class ImportPlan(NamedTuple):
    """What :meth:`Exchange.check_import` found: the session to rebuild, and the
    modelled cost of its re-run (``rerun_ns``)."""

    config: LearnerConfig
    expert: dict
    display: dict
    seed: int
    simulation_ns: int
    rerun_ns: int


def ranking_pairs(ranking) -> int:
    """The ordered pairs a ranking states (levels × the levels below them)."""
    sizes = [len(level) for level in ranking]
    below, pairs = sum(sizes), 0
    for size in sizes:
        below -= size
        pairs += size * below
    return pairs


def _moment(value):
    """An answer's time: as validated (a datetime), or as stored in a job (ISO text)."""
    return datetime.fromisoformat(value) if isinstance(value, str) else value
