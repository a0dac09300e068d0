"""Sessions out of and into the service: the JSON export (enough to rebuild a session),
the CSV of compared pairs, and the import that checks an export reproduces.

Their routes are `api/routes/exchange.py`'s."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterator, Mapping, Sequence
from datetime import datetime
from typing import NamedTuple

from ..core.learn.learner import Learner, LearnerConfig
from ..store import Database, Repository
from ..store.models import utcnow
from .audit import Diverged, check_after_answer, query_ids, treatments_differ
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
from .errors import Invalid, TooLarge
from .outcomes import outcome, recommended
from .records import (
    learner_record,
    new_session_id,
    open_query_id,
    refused,
    reliability_view,
    session_access,
    tell_answer,
    utility_seq,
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
# The raw text of an import: its bytes (the default of the server's setting) and its
# values (array items and object members; an import holds every policy's course and
# J_t's weights after every answer).  Every limit of an import is refused with a 413
# that names it, the bytes and values before the text is parsed, the counts of answers
# and policies from the raw text too (:func:`import_size_error`).
# A session of MAX_SESSION_ANSWERS answers of ppl (J_t's 490 weights after each: about
# 10 kB an answer, 5 × 10⁶ values) fits both.
MAX_IMPORT_BYTES = 256 * 1024 * 1024
MAX_IMPORT_VALUES = 20_000_000
# Rows an export reads at a time: a cohort's stored policy holds every patient's course
# (up to 64 patients × 121 months), an answer's snapshot J_t's weights (490 for ppl).
POLICY_BATCH = 8
ANSWER_BATCH = 256
CSV_PIECE = 1 << 16  # characters of CSV sent at a time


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
        return (f"answers: the export has {answers:,} answers; an import takes at most "
                f"{MAX_IMPORT_ANSWERS:,}, the most a session holds")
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
        raise TooLarge(problem)
    if isinstance(queries, list) and len(queries) > len(answers) + 1:
        raise Invalid(f"queries: the export has {len(queries):,}; an export of "
                      f"{len(answers)} answers has {len(answers) + 1}")
    ranked = sum(len(level) for a in answers if isinstance(a, Mapping)
                 and isinstance(a.get("ranking"), list)
                 for level in a["ranking"] if isinstance(level, list))
    if ranked > MAX_IMPORT_RANKED:
        raise TooLarge(f"answers: the rankings hold {ranked:,} ids in all; an import takes "
                       f"at most {MAX_IMPORT_RANKED:,}")
    meta = data.get("session") or {}
    try:
        config = check_config(LearnerConfig.from_dict(meta["config"])).resolved()
    except Exception:  # noqa: BLE001 - a malformed config is the full validation's to name
        return
    try:
        check_work(config, len(answers) + 1, "answers", MAX_IMPORT_SIMULATION_NS)
    except OutOfBounds as exc:
        raise TooLarge(f"answers: {len(answers)} answers to re-run {exc}") from exc


def _opened(parts: Iterator) -> Iterator:
    """``parts`` with its first item read now (what checks the session is there and the
    user's), the rest as they are taken; closing it closes ``parts``."""
    first = next(parts)

    def rest() -> Iterator:
        yield first
        yield from parts

    return rest()


def _pairs(ranking: list[list[int]]) -> Iterator[tuple[int, int, int]]:
    """(better, worse, tie) of every pair a ranking states, ties in their given order."""
    for i, level in enumerate(ranking):
        for j, x in enumerate(level):
            for y in level[j + 1:]:
                yield x, y, 1
            for lower in ranking[i + 1:]:
                for y in lower:
                    yield x, y, 0


def _taken(out: io.StringIO) -> str:
    """What ``out`` holds, emptying it."""
    text = out.getvalue()
    out.seek(0)
    out.truncate()
    return text


class _Weights:
    """J_t's weights after each answer, as an export reads them batch by batch: a
    snapshot's are stored where its placement began (:func:`utility_seq`), in the batch
    or, for a placement begun before it, read once."""

    def __init__(self, repo: Repository, sid: str):
        self.repo, self.sid = repo, sid
        self.held: tuple[int | None, list | None] = (None, None)

    def after(self, summary: Mapping, snapshots: Mapping[int, tuple]) -> list | None:
        seq = utility_seq(summary)
        if seq in snapshots:
            return snapshots[seq][1]
        if self.held[0] != seq:
            self.held = (seq, self.repo.utility(self.sid, seq))
        return self.held[1]


def copy_name(name: str) -> str:
    """An imported session's name: the original's, marked as a copy (within 200 characters)."""
    return name if name.endswith(" (copy)") else f"{name[:193]} (copy)"


class Exchange:
    """Export and import over one database; :class:`~prefpolicy.service.sessions.Service`
    holds one as ``service.exchange``."""

    def __init__(self, db: Database):
        self.db = db

    def export(self, user: str, sid: str) -> dict:
        """The JSON export as one mapping: :meth:`export_parts` put together (for a
        session small enough to hold whole; the server streams the parts)."""
        doc: dict = {"policies": [], "queries": [], "answers": []}
        for name, items in self.export_parts(user, sid):
            if name == "head":
                doc = {**items[0], **doc}
            else:
                doc[name].extend(items)
        return doc

    def export_parts(self, user: str, sid: str) -> Iterator[tuple[str, list[dict]]]:
        """The JSON export in pieces, in the document's order: ``("head", [fields])``
        (everything before its lists), then batches of ``("policies", […])``,
        ``("queries", […])`` and ``("answers", […])``.

        The session is looked up at once (a :class:`NotFound` before anything is
        sent); the rest is read from the same snapshot of the database as the pieces
        are taken, a batch at a time, so that a session of any length exports in the
        memory of one batch.  The read transaction ends with the last piece, or when
        the iterator is closed."""
        return _opened(self._export_parts(user, sid))

    def _export_parts(self, user: str, sid: str) -> Iterator[tuple[str, list[dict]]]:
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            owner = repo.owner_name(row)
            n = repo.n_answers(sid)
            yield "head", [{
                "format": EXPORT_FORMAT, "version": EXPORT_VERSION, "exported_at": utcnow(),
                "numerics": numerics(),
                "session": {"id": row.id, "name": row.name, "created_at": row.created_at,
                            "seed": row.seed, "config": row.config, "expert": row.expert,
                            "display": display_of(row)}}]
            for batch in repo.policy_batches(sid, POLICY_BATCH):
                yield "policies", [policy_view(p) for p in batch]
            for low in range(0, n + 1, ANSWER_BATCH):
                high = min(low + ANSWER_BATCH, n + 1)
                snapshots = repo.snapshots_between(sid, low, high, utility=False)
                # Each query's id: the one its answer was given to, the open one's last.
                ids = repo.query_ids(sid, low, high) + [open_query_id(row, n)] * (high > n)
                yield "queries", [{"id": ids[k - low], **{key: snapshots[k][0]["query"][key]
                                                          for key in ("kind", "step",
                                                                      "candidate", "policies")}}
                                  for k in range(low, high)]
            weights = _Weights(repo, sid)
            for batch in repo.answer_batches(sid, ANSWER_BATCH):
                snapshots = repo.snapshots_between(sid, batch[0].seq + 1, batch[-1].seq + 2)
                yield "answers", [{
                    "seq": a.seq, "query_id": a.query_id, "ranking": a.ranking,
                    "source": a.source, "expert": a.expert, "answered_at": a.created_at,
                    **{key: snapshots[a.seq + 1][0][key]
                       for key in ("sigma", "alpha", "best", "n_calls", "n_comparisons")},
                    "utility": weights.after(snapshots[a.seq + 1][0], snapshots),
                    "recommended": recommended(snapshots[a.seq + 1][0]),
                    "confidence": snapshots[a.seq + 1][0].get("confidence"),
                    # Each expert's estimated rate of mistakes after it, where estimated.
                    **_reliability(snapshots[a.seq + 1][0], owner),
                    "note": a.note,
                    # Who answered: the account's name (a row from before: the owner's).
                    "answered_by": a.answered_by or owner,
                } for a in batch]

    def export_csv(self, user: str, sid: str) -> Iterator[str]:
        """The CSV export in pieces of about :data:`CSV_PIECE` characters: one row per
        comparison pair an answer states (tied pairs in their given order), with both
        treatments' peaks and survival figure, and the answer's note.  Looked up at once
        and read as it goes, as :meth:`export_parts` is (an archive-mode answer that
        ranks a thousand treatments states half a million pairs)."""
        return _opened(self._csv(user, sid))

    def _csv(self, user: str, sid: str) -> Iterator[str]:
        with self.db.read() as repo:
            row = session_access(repo, user, sid)
            month = display_of(row)["survival_month"]
            out = io.StringIO()
            writer = csv.writer(out, lineterminator="\n")
            columns = ("peak_tumor", "peak_toxicity", f"survival_month_{month}", "rmst")
            writer.writerow(["seq", "query_id", "better_id", "worse_id", "tie", "answered_at",
                             *(f"better_{c}" for c in columns),
                             *(f"worse_{c}" for c in columns), "note"])
            yield _taken(out)
            figures = {}
            for batch in repo.policy_batches(sid, POLICY_BATCH):
                for p in batch:
                    f = outcome(p.trajectory, month)
                    figures[p.pid] = [f["peak_tumor"], f["peak_toxicity"], f["survival"],
                                      f["rmst"]]
            for batch in repo.answer_batches(sid, ANSWER_BATCH):
                for a in batch:
                    when = a.created_at.isoformat()
                    for x, y, tie in _pairs(a.ranking):
                        writer.writerow([a.seq, a.query_id, x, y, tie, when, *figures[x],
                                         *figures[y], a.note or ""])
                        if out.tell() > CSV_PIECE:
                            yield _taken(out)
            yield _taken(out)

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
            if exc.field == "answers":
                raise TooLarge(f"answers: {len(answers)} answers to re-run {exc}") from exc
            raise Invalid(f"session.config.{exc.field} {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise Invalid(f"session.config: {exc}") from exc
        try:
            expert = check_expert(meta["expert"])
            display = check_display(meta.get("display") or {}, config.patient.get("horizon", 12))
        except Invalid as exc:
            raise Invalid(f"session.{exc}") from exc
        seed = int(meta["seed"])
        for k, a in enumerate(answers):
            if a["seq"] != k:
                raise Invalid(f"answers[{k}] has seq {a['seq']}; the log must be numbered "
                              f"0, 1, … in order")
        if len(queries) != len(answers) + 1:
            raise Invalid(f"the export has {len(answers)} answers, so it needs "
                          f"{len(answers) + 1} queries (the last one open), not {len(queries)}")
        undos = undos_of(answers, queries)
        for k, a in enumerate(answers):
            if a.get("expert") is not None:
                try:
                    check_noise(a["expert"])
                except Invalid as exc:
                    raise Invalid(f"answers[{k}].{exc}") from exc
        pairs = sum(ranking_pairs(a["ranking"]) for a in answers)
        return ImportPlan(config, expert, display, seed, simulation_ns,
                          rerun_ns(config, len(answers), len(data["policies"]), pairs), undos)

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
        # Every bit the file records must come out again, where bits do not depend on the
        # machine (portable numerics) or the file comes from this kind of machine; a
        # session that predates portable numerics, recorded elsewhere, must give the same
        # policies, queries and answers, and keeps this server's last bits of J_t and of
        # the treatments (they differ by rounding, docs/architecture.md).
        every_bit = config.numerics == "portable" or data.get("numerics") == numerics()
        # The whole log is re-run before the database is touched, so that the
        # write lock is held only to store the result.
        with learner_errors():
            learner = Learner(config, plan.seed)
            steps: list[tuple[dict | None, dict]] = [(None, learner_record(learner, 0))]
            # In a request the refits and the answers' own cost get a request's 5 s on
            # top of the simulation; in a job each answer gets what an answer may take.
            meter = FitMeter(config, "answers", plan.simulation_ns,
                             plan.simulation_ns + MAX_REQUEST_NS)

            def tell(k: int, learner_now: Learner, answer: Mapping) -> None:
                nonlocal meter
                if as_job:
                    meter = FitMeter(config, "answers", proposal_ns(config), JOB_ANSWER_NS)
                meter.answer()
                # The file's name of who answered, as it is (an export from before the
                # names: the importing account, the new session's owner).
                answered_by = answer.get("answered_by") or user
                told = tell_answer(learner_now, answer["ranking"], source=answer["source"],
                                   answered_by=answered_by, by_owner=answered_by == user,
                                   expert=answer.get("expert"), note=answer.get("note"),
                                   created_at=_moment(answer["answered_at"]), meter=meter)
                told[0]["query_id"] = answer["query_id"]  # the id the session gave it
                if every_bit:
                    check_after_answer(k, learner_now, answer)  # all the export records
                steps.append(told)
                if on_progress is not None:
                    on_progress(k + 1)

            advice = (" (an import re-runs each answer within the work one answer may take)"
                      if as_job else
                      f" (an import re-runs all {len(answers)} answers in one request)")
            with refused(advice):
                try:
                    divergence = rerun(config, plan.seed, answers,
                                       [q["policies"] for q in data["queries"]],
                                       exported.get, learner=learner, on_answer=tell)
                except Diverged as exc:
                    divergence = exc.divergence
                if divergence is None and every_bit:  # every treatment and score too
                    divergence = treatments_differ(
                        learner, {int(p["id"]): p for p in data["policies"]},
                        query_ids(answers, data["queries"]))
        if divergence is not None:
            raise Invalid(in_words(divergence, data.get("numerics"),
                                   portable=config.numerics == "portable"))
        with self.db.write() as repo:
            row = repo.add_session(id=new_session_id(), owner_id=repo.ensure_user(user),
                                   name=copy_name(meta["name"]), config=config.to_dict(),
                                   expert=plan.expert, seed=plan.seed, created_at=utcnow(),
                                   display=plan.display, undos=plan.undos)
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
    undos: int  # the session's undos, as its query ids tell (see undos_of)


def undos_of(answers: list, queries: list) -> int:
    """The undos of an exported session, read off its query ids: the open query's id is
    the number of answers plus twice the undos (``SessionRow.undos``), so each id is its
    position plus twice the undos before it.  :class:`Invalid` for ids that no session
    gives (they would be reused, or not be the ones its answers name)."""
    before = 0
    for k, query in enumerate(queries):
        given = answers[k]["query_id"] if k < len(answers) else query["id"]
        where = f"answers[{k}].query_id" if k < len(answers) else f"queries[{k}].id"
        undone = given - k
        if undone < before or undone % 2:
            raise Invalid(f"{where} is {given}: a session's query ids grow by one with each "
                          f"answer and by two with each undo, from 0")
        if query["id"] != given:
            raise Invalid(f"queries[{k}].id is {query['id']}, not the id its answer names "
                          f"({given})")
        before = undone
    return before // 2


def ranking_pairs(ranking: Sequence[Sequence[int]]) -> int:
    """The ordered pairs a ranking states (levels × the levels below them)."""
    sizes = [len(level) for level in ranking]
    below, pairs = sum(sizes), 0
    for size in sizes:
        below -= size
        pairs += size * below
    return pairs


def _moment(value: str | datetime) -> datetime:
    """An answer's time: as validated (a datetime), or as stored in a job (ISO text)."""
    return datetime.fromisoformat(value) if isinstance(value, str) else value


def _reliability(summary: Mapping, owner: str) -> dict:
    """An exported answer's ``reliability`` (each expert's estimated rate of mistakes after
    it, by account name), where the session estimates them; else nothing."""
    found = reliability_view(summary, owner)
    return {} if found is None else {"reliability": found}
