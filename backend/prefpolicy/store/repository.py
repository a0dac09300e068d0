"""Every query and every commit of the service: nothing else touches a database session
(the accounts' rows are in :mod:`~prefpolicy.store.account_rows`).

``Database.read()`` and ``Database.write()`` open one transaction each and
hand out a :class:`Repository` bound to it; leaving the block commits (write)
or ends the snapshot (read), an exception rolls everything back.

Writers to one session queue up on every database.  SQLite does it for all
writers at once (``BEGIN IMMEDIATE``).  Elsewhere a write transaction locks
the session's row when it first reads it (:meth:`Repository.session`):
without that, on PostgreSQL's default READ COMMITTED an undo and an answer
that both read "n answers" would both commit, leaving a hole in the log, and
an answer racing ``auto`` would fail on the log's UNIQUE key.  Different
sessions still write in parallel.

A read transaction sees one snapshot of the database, as it does on SQLite
(see :func:`~prefpolicy.store.engine.reader`).
"""

from __future__ import annotations

import json
from collections.abc import Generator, Iterator, Sequence
from contextlib import contextmanager
from datetime import datetime
from functools import lru_cache
from typing import NamedTuple

import orjson
from sqlalchemy import (
    Text,
    bindparam,
    case,
    cast,
    delete,
    func,
    insert,
    or_,
    select,
    text,
    update,
)
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from .account_rows import AccountRows
from .engine import make_engine, reader, write_lock, writer
from .models import (
    AnswerRow,
    IdempotencyKeyRow,
    JobRow,
    PolicyRow,
    SessionMember,
    SessionRow,
    SnapshotRow,
    User,
)

__all__ = ["Database", "IntegrityError", "Repository", "Shown", "loads"]


def loads(text: str):
    """``json.loads`` of a column whose integers are ids and counts (parameters,
    rankings, trajectories), parsed by orjson: the same values, floats to the bit,
    fourteen times as fast on the policies' parameters.  Not for a learner's state,
    whose generator holds 128-bit integers (orjson reads those as floats).  A text
    orjson refuses (the NaN or Infinity ``json.dumps`` writes) goes to json."""
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError:
        return json.loads(text)


# The statements of an answer's path, built once with parameters.  SQLAlchemy
# compiles a statement once per shape anyway, but building one and computing
# its cache key costs Python hundreds of microseconds, and an answer runs about
# fifteen; a built statement keeps its key.
_ANSWERS, _POLICIES, _SNAPSHOTS = AnswerRow.__table__, PolicyRow.__table__, SnapshotRow.__table__
_COUNT = (select(func.count()).select_from(_ANSWERS)
          .where(_ANSWERS.c.session_id == bindparam("sid")).scalar_subquery())
_LAST = (_ANSWERS.c.session_id == SessionRow.id) & (_ANSWERS.c.seq == _COUNT - 1)
# The role of account ``user`` on session ``sid``: "owner", its member row's role, or
# NULL for an account with no access (or no account of that name).
_USER_ID = select(User.id).where(User.name == bindparam("user")).scalar_subquery()
_MEMBER_ROLE = (select(SessionMember.role)
                .where(SessionMember.session_id == SessionRow.id,
                       SessionMember.user_id == _USER_ID).scalar_subquery())
_ROLE = case((SessionRow.owner_id == _USER_ID, "owner"), else_=_MEMBER_ROLE)
_VISIBLE = (SessionRow.id == bindparam("sid")) & _ROLE.is_not(None)
_SESSION_LOG = (select(SessionRow, _ROLE, _COUNT, _ANSWERS.c.id, _ANSWERS.c.created_at)
                .outerjoin(_ANSWERS, _LAST).where(_VISIBLE))
_SESSION = select(SessionRow, _ROLE).where(_VISIBLE)
_SESSION_FOR_UPDATE = _SESSION.with_for_update(of=SessionRow, key_share=True)
_SESSION_LOCKED = (select(SessionRow.id).where(_VISIBLE)
                   .with_for_update(of=SessionRow, key_share=True))
_LOG_VERSION = (select(_ROLE, _COUNT, _ANSWERS.c.id, _ANSWERS.c.created_at)
                .select_from(SessionRow).outerjoin(_ANSWERS, _LAST).where(_VISIBLE))
_ANSWER_STAMP = select(_ANSWERS.c.id, _ANSWERS.c.created_at).where(
    _ANSWERS.c.session_id == bindparam("sid"), _ANSWERS.c.seq == bindparam("seq"))
_BEST_NOW = select(_SNAPSHOTS.c.best).where(
    _SNAPSHOTS.c.session_id == bindparam("sid"), _SNAPSHOTS.c.seq == bindparam("n")
).scalar_subquery()
_BEST_CHANGE = select(
    func.count(case((_SNAPSHOTS.c.best.is_(None), 1))),
    func.max(case((_SNAPSHOTS.c.best != _BEST_NOW, _SNAPSHOTS.c.seq)))
).where(_SNAPSHOTS.c.session_id == bindparam("sid"), _SNAPSHOTS.c.seq <= bindparam("n"))
_SHOWN = (select(_POLICIES.c.pid, _POLICIES.c.first_seq, cast(_POLICIES.c.trajectory, Text))
          .where(_POLICIES.c.session_id == bindparam("sid"),
                 _POLICIES.c.pid.in_(bindparam("pids", expanding=True)))
          .order_by(_POLICIES.c.pid))
_ANSWER_FIELDS = ("seq", "query_id", "ranking", "source", "expert", "created_at", "note",
                  "answered_by")
_POLICY_FIELDS = ("pid", "first_seq", "params", "trajectory", "score")
_INSERT_ANSWER, _INSERT_POLICIES, _INSERT_SNAPSHOT = \
    insert(_ANSWERS), insert(_POLICIES), insert(_SNAPSHOTS)


@lru_cache(maxsize=64)
def _shown_rankings(likes: int | None):
    """The batch query of :meth:`Repository.shown_rankings`, matching ``likes`` ids."""
    ranking = cast(_ANSWERS.c.ranking, Text)
    where = [_ANSWERS.c.session_id == bindparam("sid"), _ANSWERS.c.seq < bindparam("top")]
    if likes is not None:
        where.append(or_(*(ranking.like(bindparam(f"like{k}")) for k in range(likes))))
    return (select(_ANSWERS.c.seq, _ANSWERS.c.query_id, ranking, cast(_ANSWERS.c.shown, Text))
            .where(*where).order_by(_ANSWERS.c.seq.desc()).limit(bindparam("size")))


def _version(n: int, last: int | None, at) -> tuple:
    """A log's version as :func:`~prefpolicy.service.records.log_version` writes it."""
    return (n, None) if last is None else (n, last, at)


class Shown(NamedTuple):
    """A policy as a query shows it."""

    first_seq: int  # the answers given when it was proposed
    trajectory: dict  # Trajectory.to_dict()


class Database:
    """A database URL made usable: an engine and its read and write transactions."""

    def __init__(self, url: str):
        self.url = url
        self.engine = make_engine(url)
        # Rows stay readable after commit: the service builds responses from them.
        self._read = sessionmaker(reader(self.engine), expire_on_commit=False)
        self._write = sessionmaker(writer(self.engine), expire_on_commit=False)
        self._write_lock = write_lock(self.engine)

    @contextmanager
    def read(self) -> Iterator[Repository]:
        with self._read() as session, session.begin():
            yield Repository(session)

    @contextmanager
    def write(self) -> Iterator[Repository]:
        with self._write_lock, self._write() as session, session.begin():
            yield Repository(session, write=True)

    def dispose(self) -> None:
        self.engine.dispose()


class Repository(AccountRows):
    """Queries and changes inside one transaction (users, tokens and failed sign-ins
    in :class:`~prefpolicy.store.account_rows.AccountRows`)."""

    def __init__(self, session: Session, *, write: bool = False):
        self._s = session
        self._write = write

    def ping(self) -> None:
        self._s.execute(text("SELECT 1"))

    # ---------------------------------------------------------------- sessions
    def add_session(self, **fields) -> SessionRow:
        return self._added(SessionRow(**fields))

    def _added(self, row):
        self._s.add(row)
        self._s.flush()
        return row

    def session(self, user: str, sid: str) -> SessionRow | None:
        """The session ``sid`` if ``user`` (a user name) owns it or is on its panel
        (:meth:`session_role` without the role)."""
        found = self.session_role(user, sid)
        return None if found is None else found[0]

    def session_role(self, user: str, sid: str) -> tuple[SessionRow, str] | None:
        """The session ``sid`` and ``user``'s role on it ("owner", "expert" or
        "observer"), if it has one; locked in a write transaction.

        Only the session's row is locked (``OF sessions``), not its owner's,
        which every session of the user shares.  On PostgreSQL the lock is
        ``FOR NO KEY UPDATE``: it queues writers as well as ``FOR UPDATE`` but
        does not wait for inserts of rows that refer to the session.  SQLite
        renders no lock: its writers already queue for the whole database.
        """
        found = self._s.execute(_SESSION_FOR_UPDATE if self._write else _SESSION,
                                {"sid": sid, "user": user}).first()
        return None if found is None else (found[0], found[1])

    def session_log(self, user: str, sid: str) -> tuple[SessionRow, tuple, str] | None:
        """The session ``sid`` if ``user`` has a role on it, with its log's version in the
        same query: (n answers, the last one's row id and time), or (0, None) — what
        :func:`~prefpolicy.service.records.log_version` reads — and the role.  Not
        locked: for reading."""
        found = self._s.execute(_SESSION_LOG, {"sid": sid, "user": user}).first()
        if found is None:
            return None
        row, role, *head = found
        return row, _version(*head), role

    def log_version(self, user: str, sid: str) -> tuple[tuple, str] | None:
        """The log's version of session ``sid`` and ``user``'s role on it, if it has one,
        its row locked first in a write transaction (see :meth:`session_role`): what an
        answer checks before it is written, without loading the session."""
        keys = {"sid": sid, "user": user}
        connection = self._s.connection()
        # The lock first, then the log: at READ COMMITTED, a statement that waited
        # for the lock re-reads only the locked row when it gets it, and would
        # count the answers as they were before the writer it waited for.
        if self._write and connection.execute(_SESSION_LOCKED, keys).first() is None:
            return None
        found = connection.execute(_LOG_VERSION, keys).first()
        if found is None:
            return None
        role, *head = found
        return _version(*head), role

    def sessions(self, user: str, after: tuple | None = None, limit: int | None = None
                 ) -> list[tuple[SessionRow, dict]]:
        """The sessions ``user`` owns or is on the panel of, newest first (then by id),
        each with its latest snapshot's summary: the first ``limit`` (all if None) after
        the one whose (creation time, id) is ``after`` (from the first if None)."""
        latest = (select(SnapshotRow.session_id, func.max(SnapshotRow.seq).label("seq"))
                  .group_by(SnapshotRow.session_id).subquery())
        user_id = select(User.id).where(User.name == user).scalar_subquery()
        panels = select(SessionMember.session_id).where(SessionMember.user_id == user_id)
        query = (select(SessionRow, SnapshotRow.summary)
                 .join(latest, latest.c.session_id == SessionRow.id)
                 .join(SnapshotRow, (SnapshotRow.session_id == SessionRow.id)
                       & (SnapshotRow.seq == latest.c.seq))
                 .where((SessionRow.owner_id == user_id) | SessionRow.id.in_(panels))
                 .order_by(SessionRow.created_at.desc(), SessionRow.id))
        if after is not None:
            created, sid = after
            query = query.where((SessionRow.created_at < created)
                                | ((SessionRow.created_at == created) & (SessionRow.id > sid)))
        if limit is not None:
            query = query.limit(limit)
        return [(row, summary) for row, summary in self._s.execute(query)]

    # ---------------------------------------------------------------- panels
    def owner_name(self, row: SessionRow) -> str:
        """The name of session ``row``'s owner."""
        return self._s.scalar(select(User.name).where(User.id == row.owner_id))

    def members(self, sid: str) -> list[tuple[str, str, datetime]]:
        """(user name, role, added at) of session ``sid``'s members beside its owner, in
        the order they were added."""
        return [tuple(found) for found in self._s.execute(
            select(User.name, SessionMember.role, SessionMember.added_at)
            .join(User, User.id == SessionMember.user_id)
            .where(SessionMember.session_id == sid)
            .order_by(SessionMember.added_at, SessionMember.id))]

    def member(self, sid: str, user_id: int) -> SessionMember | None:
        return self._s.scalar(select(SessionMember).where(SessionMember.session_id == sid,
                                                          SessionMember.user_id == user_id))

    def add_member(self, sid: str, user_id: int, role: str, added_at: datetime
                   ) -> SessionMember:
        return self._added(SessionMember(session_id=sid, user_id=user_id, role=role,
                                         added_at=added_at))

    def delete_member(self, sid: str, user_id: int) -> bool:
        """Take account ``user_id`` off session ``sid``'s panel; False if it was not on it."""
        found = self._s.execute(delete(SessionMember).where(
            SessionMember.session_id == sid, SessionMember.user_id == user_id))
        return found.rowcount == 1

    def delete_session(self, sid: str) -> None:
        # Children first: foreign-key cascades are not on in every database.
        for table in (AnswerRow, SnapshotRow, PolicyRow, SessionMember):
            self._s.execute(delete(table).where(table.session_id == sid))
        self._s.execute(delete(SessionRow).where(SessionRow.id == sid))

    # ---------------------------------------------------------------- answers
    def n_answers(self, sid: str) -> int:
        return self._s.scalar(select(func.count()).select_from(AnswerRow)
                              .where(AnswerRow.session_id == sid))

    def answer(self, sid: str, seq: int) -> AnswerRow | None:
        return self._s.scalar(select(AnswerRow).where(AnswerRow.session_id == sid,
                                                      AnswerRow.seq == seq))

    def stored_answer(self, sid: str, seq: int) -> AnswerRow:
        """Answer ``seq`` of a session that has it; a LookupError names one it lacks."""
        answer = self.answer(sid, seq)
        if answer is None:
            raise LookupError(f"session {sid} has no answer {seq}")
        return answer

    def answer_to(self, sid: str, query_id: int) -> AnswerRow | None:
        """The answer in the log given to query ``query_id`` (ids are never reused)."""
        return self._s.scalar(select(AnswerRow).where(AnswerRow.session_id == sid,
                                                      AnswerRow.query_id == query_id))

    def query_ids(self, sid: str, low: int, high: int) -> list[int]:
        """The query ids the answers at log positions ``low`` … ``high`` − 1 were given to."""
        return list(self._s.scalars(select(AnswerRow.query_id).where(
            AnswerRow.session_id == sid, AnswerRow.seq >= low, AnswerRow.seq < high)
            .order_by(AnswerRow.seq)))

    def answer_stamp(self, sid: str, seq: int) -> tuple | None:
        """(row id, time) of answer ``seq``, or None: what tells two logs of one length
        apart, without loading the answer."""
        row = self._s.connection().execute(_ANSWER_STAMP, {"sid": sid, "seq": seq}).first()
        return None if row is None else tuple(row)

    def answers(self, sid: str, after: int | None = None, limit: int | None = None
                ) -> list[AnswerRow]:
        """The session's answers in log order: the first ``limit`` (all if None) after
        seq ``after`` (from the first if None)."""
        query = select(AnswerRow).where(AnswerRow.session_id == sid).order_by(AnswerRow.seq)
        if after is not None:
            query = query.where(AnswerRow.seq > after)
        if limit is not None:
            query = query.limit(limit)
        return list(self._s.scalars(query))

    def rankings(self, sid: str, below: int) -> list[list]:
        """The rankings of the first ``below`` answers, in log order (what a learner is told)."""
        return self._json_rows(AnswerRow.ranking, AnswerRow.seq, AnswerRow.session_id == sid,
                               AnswerRow.seq < below)

    def answerers(self, sid: str, below: int) -> list[str | None]:
        """Who gave each of the first ``below`` answers, in log order (None: a row from
        before the column, the owner's)."""
        return list(self._s.scalars(select(AnswerRow.answered_by).where(
            AnswerRow.session_id == sid, AnswerRow.seq < below).order_by(AnswerRow.seq)))

    def _json_rows(self, column, order, *where) -> list:
        """A JSON column of many rows, in ``order``, decoded in one go.

        Its text is read through Core and parsed as one JSON array: the same
        values as the ORM's, which decodes row by row at tens of microseconds
        each (a session's log has thousands).
        """
        texts = self._s.connection().execute(
            select(cast(column, Text)).where(*where).order_by(order)).scalars().all()
        return loads("[" + ",".join(texts) + "]")

    def shown_rankings(self, sid: str, below: int, showing: Sequence[int] | None = None
                       ) -> Generator[tuple[int, int, list, list], None, None]:
        """(seq, query id, ranking, shown) of the first ``below`` answers, latest first;
        only those that show one of the policies ``showing``, if given.

        Read as the caller goes, in batches that grow (16, 64, 256, … rows),
        each batch's JSON text parsed in one go: a caller that stops early
        decodes little of the log, and one that reads it all pays one parse
        per batch, not the ORM's per row.  ``showing`` is matched by the
        database on the ranking's text (each id's digits), so that rows which
        cannot show them are not even sent; a row that only looks as if it
        might (id 18 in 118) is checked here.
        """
        wanted = None if showing is None else {int(p) for p in showing}
        statement = _shown_rankings(None if wanted is None else len(wanted))
        keys = {"sid": sid, **{f"like{k}": f"%{p}%" for k, p in enumerate(sorted(wanted or ()))}}
        top, size = below, 16
        while top > 0:
            rows = self._s.connection().execute(
                statement, {**keys, "top": top, "size": size}).all()
            if not rows:
                return
            rankings = loads("[" + ",".join(row[2] for row in rows) + "]")
            shown = loads("[" + ",".join(row[3] for row in rows) + "]")
            for (seq, query_id, _, _), levels, policies in zip(rows, rankings, shown, strict=True):
                if wanted is None or not wanted.isdisjoint(policies):
                    yield seq, query_id, levels, policies
            top, size = rows[-1][0], 4 * size

    def answer_batches(self, sid: str, size: int) -> Iterator[list]:
        """The session's answers in log order, ``size`` rows at a time, each row with
        the attributes of an :class:`AnswerRow` that an export reads (seq, query_id,
        ranking, source, expert, created_at, note, answered_by).  Read as the caller goes: a log of
        any length costs one batch's memory."""
        return self._batches(_ANSWERS, "seq", sid, size, _ANSWER_FIELDS)

    def _batches(self, table, key: str, sid: str, size: int, fields) -> Iterator[list]:
        """Rows of session ``sid`` in ``key`` order, ``size`` at a time: each batch is
        one query starting past the last key of the one before (an index range scan,
        not an offset the database counts again)."""
        columns, order, last = [table.c[f] for f in fields], table.c[key], None
        while True:
            query = select(*columns).where(table.c.session_id == sid)
            if last is not None:
                query = query.where(order > last)
            rows = self._s.connection().execute(query.order_by(order).limit(size)).all()
            if rows:
                yield rows
            if len(rows) < size:
                return
            last = getattr(rows[-1], key)

    def add_answer(self, **fields) -> None:
        # Written now: a lost race surfaces here as an IntegrityError on (session_id, seq).
        self._s.connection().execute(_INSERT_ANSWER, fields)

    def count_undo(self, row: SessionRow, query_id: int) -> None:
        """One more undo of session ``row``: the one that dropped query ``query_id``'s answer."""
        self._s.execute(update(SessionRow).where(SessionRow.id == row.id).values(
            undos=SessionRow.undos + 1, undone_query_id=query_id))
        self._s.refresh(row, ["undos", "undone_query_id"])

    def delete_answer(self, sid: str, seq: int) -> None:
        self._s.execute(delete(AnswerRow).where(AnswerRow.session_id == sid,
                                                AnswerRow.seq == seq))

    # ---------------------------------------------------------------- snapshots
    def snapshot(self, sid: str, seq: int) -> SnapshotRow | None:
        return self._s.get(SnapshotRow, (sid, seq))

    def latest_snapshot(self, sid: str, at_most: int | None = None) -> SnapshotRow | None:
        query = select(SnapshotRow).where(SnapshotRow.session_id == sid)
        if at_most is not None:
            query = query.where(SnapshotRow.seq <= at_most)
        return self._s.scalar(query.order_by(SnapshotRow.seq.desc()).limit(1))

    def summaries(self, sid: str) -> dict[int, dict]:
        """The summary of every snapshot by seq, without loading the states."""
        return dict(self._s.execute(select(SnapshotRow.seq, SnapshotRow.summary)
                                    .where(SnapshotRow.session_id == sid)).all())

    def best_history(self, sid: str) -> list[int]:
        """The best policy after 0, 1, … answers.

        Read from the column's index; from the summaries if a row lacks it
        (one written by code from before the column).
        """
        for best in (SnapshotRow.best, SnapshotRow.summary["best"].as_integer()):
            history = list(self._s.connection().execute(
                select(best).where(SnapshotRow.session_id == sid)
                .order_by(SnapshotRow.seq)).scalars())
            if None not in history:
                break
        return history

    def best_change(self, sid: str, n: int) -> int:
        """The number of answers after which the best policy last changed, up to ``n``
        (0 if it never did): one past the latest snapshot whose best differs from
        the one after ``n`` answers, found by the index alone in one query."""
        lacking, other = self._s.connection().execute(_BEST_CHANGE, {"sid": sid, "n": n}).one()
        if lacking:  # rows from before the column: their summaries say it
            history = self.best_history(sid)[: n + 1]
            return max((k for k in range(1, len(history)) if history[k] != history[k - 1]),
                       default=0)
        return 0 if other is None else other + 1

    def snapshots_between(self, sid: str, low: int, high: int, *, utility: bool = True
                          ) -> dict[int, tuple[dict, list | None]]:
        """(summary, stored J_t weights or None) of the snapshots after ``low`` … ``high`` − 1
        answers, by seq; the weights are not read if not ``utility``."""
        columns = [SnapshotRow.seq, SnapshotRow.summary, *([SnapshotRow.utility] * utility)]
        rows = self._s.execute(select(*columns).where(
            SnapshotRow.session_id == sid, SnapshotRow.seq >= low, SnapshotRow.seq < high))
        return {row[0]: (row[1], row[2] if utility else None) for row in rows}

    def summary(self, sid: str, seq: int) -> dict | None:
        return self._s.scalar(select(SnapshotRow.summary).where(SnapshotRow.session_id == sid,
                                                                SnapshotRow.seq == seq))

    def utility(self, sid: str, seq: int) -> list | None:
        return self._s.scalar(select(SnapshotRow.utility).where(SnapshotRow.session_id == sid,
                                                                SnapshotRow.seq == seq))

    def snapshot_bytes(self, sid: str) -> int:
        """Characters of the session's snapshots as stored (their JSON texts), for benchmarks."""
        size = (func.length(cast(SnapshotRow.state, Text))
                + func.length(cast(SnapshotRow.summary, Text))
                + func.coalesce(func.length(cast(SnapshotRow.utility, Text)), 0))
        return int(self._s.scalar(select(func.coalesce(func.sum(size), 0))
                                  .where(SnapshotRow.session_id == sid)))

    def add_snapshot(self, sid: str, seq: int, *, state: dict, summary: dict,
                     utility: list | None) -> None:
        self._s.connection().execute(_INSERT_SNAPSHOT, {
            "session_id": sid, "seq": seq, "state": state, "summary": summary,
            "utility": utility, "best": summary.get("best")})

    def delete_snapshots_after(self, sid: str, seq: int) -> None:
        self._s.execute(delete(SnapshotRow).where(SnapshotRow.session_id == sid,
                                                  SnapshotRow.seq > seq))

    # ---------------------------------------------------------------- policies
    def n_policies(self, sid: str) -> int:
        return self._s.scalar(select(func.count()).select_from(PolicyRow)
                              .where(PolicyRow.session_id == sid))

    def policy(self, sid: str, pid: int) -> PolicyRow | None:
        return self._s.get(PolicyRow, (sid, pid))

    def scores(self, sid: str) -> dict[int, float]:
        return dict(self._s.execute(select(PolicyRow.pid, PolicyRow.score)
                                    .where(PolicyRow.session_id == sid)).all())

    def policies(self, sid: str, pids: Sequence[int] | None = None) -> dict[int, PolicyRow]:
        query = select(PolicyRow).where(PolicyRow.session_id == sid)
        if pids is not None:
            query = query.where(PolicyRow.pid.in_([int(p) for p in pids]))
        return {row.pid: row for row in self._s.scalars(query.order_by(PolicyRow.pid))}

    def policy_batches(self, sid: str, size: int) -> Iterator[list]:
        """The session's policies by id, ``size`` rows at a time, each row with the
        attributes of a :class:`PolicyRow` (pid, first_seq, params, trajectory, score);
        read as the caller goes (a cohort's stored courses are large)."""
        return self._batches(_POLICIES, "pid", sid, size, _POLICY_FIELDS)

    def shown(self, sid: str, pids: Sequence[int]) -> dict[int, Shown]:
        """What a query shows of policies ``pids``: when each was proposed and its
        treatment, read through Core and parsed in one go (an archive-mode query
        shows them all)."""
        rows = self._s.connection().execute(
            _SHOWN, {"sid": sid, "pids": [int(p) for p in pids]}).all()
        courses = loads("[" + ",".join(row[2] for row in rows) + "]")
        return {pid: Shown(first_seq, course)
                for (pid, first_seq, _), course in zip(rows, courses, strict=True)}

    def params(self, sid: str, below: int) -> list[list]:
        """The parameters of policies 0 … ``below`` − 1, by id (not their trajectories)."""
        return self._json_rows(PolicyRow.params, PolicyRow.pid, PolicyRow.session_id == sid,
                               PolicyRow.pid < below)

    def add_policies(self, sid: str, rows: Sequence[dict]) -> None:
        if rows:
            self._s.connection().execute(_INSERT_POLICIES,
                                         [{"session_id": sid, **row} for row in rows])

    def delete_policies_after(self, sid: str, seq: int) -> None:
        """Drop the policies proposed after ``seq`` answers."""
        self._s.execute(delete(PolicyRow).where(PolicyRow.session_id == sid,
                                                PolicyRow.first_seq > seq))

    # ---------------------------------------------------------------- jobs
    # A job is claimed by one worker at a time: on SQLite every write transaction
    # holds the database (BEGIN IMMEDIATE), elsewhere the claim locks the job's row
    # and skips rows other workers hold (FOR UPDATE SKIP LOCKED).  A worker's later
    # writes name it (``worker``) and change nothing once the job is no longer its own.
    def add_job(self, **fields) -> JobRow:
        return self._added(JobRow(**fields))

    def job(self, owner: str, job_id: str) -> JobRow | None:
        """The job ``job_id`` if ``owner`` (a user name) owns it."""
        return self._s.scalar(select(JobRow).join(User, User.id == JobRow.owner_id)
                              .where(JobRow.id == job_id, User.name == owner))

    def open_job(self, owner: str, kind: str, sid: str) -> JobRow | None:
        """The oldest job of ``kind`` on session ``sid`` by ``owner`` not yet finished."""
        return self._s.scalar(select(JobRow).join(User, User.id == JobRow.owner_id)
                              .where(User.name == owner, JobRow.kind == kind,
                                     JobRow.session_id == sid,
                                     JobRow.state.in_(("queued", "running")))
                              .order_by(JobRow.created_at, JobRow.id).limit(1))

    def open_jobs(self, owner: str) -> int:
        """How many of ``owner``'s jobs are queued or running."""
        return self._s.scalar(select(func.count()).select_from(JobRow)
                              .join(User, User.id == JobRow.owner_id)
                              .where(User.name == owner,
                                     JobRow.state.in_(("queued", "running"))))

    def job_waiting(self, stale_before) -> tuple[bool, bool]:
        """(a job is queued, a running job's heartbeat is older than ``stale_before``):
        what a worker reads before it takes the write lock to claim or reap."""
        queued = self._s.scalar(select(JobRow.id).where(JobRow.state == "queued").limit(1))
        stale = self._s.scalar(select(JobRow.id).where(JobRow.state == "running",
                                                      JobRow.heartbeat_at < stale_before)
                               .limit(1))
        return queued is not None, stale is not None

    def claim_job(self, worker: str, now) -> tuple[JobRow, str] | None:
        """The oldest queued job, now running in ``worker``, with its owner's name; or None."""
        row = self._s.scalar(select(JobRow).where(JobRow.state == "queued")
                             .order_by(JobRow.created_at, JobRow.id).limit(1)
                             .with_for_update(skip_locked=True))
        if row is None:
            return None
        row.state, row.worker, row.attempts = "running", worker, row.attempts + 1
        row.started_at = row.heartbeat_at = now
        self._s.flush()
        return row, self._s.scalar(select(User.name).where(User.id == row.owner_id))

    def _running(self, job_id: str, worker: str):
        return (JobRow.id == job_id) & (JobRow.worker == worker) & (JobRow.state == "running")

    def beat_job(self, job_id: str, worker: str, done: int, now) -> bool:
        """Progress and heartbeat of a running job; False if it is no longer ``worker``'s."""
        found = self._s.execute(update(JobRow).where(self._running(job_id, worker))
                                .values(done=done, heartbeat_at=now))
        return found.rowcount == 1

    def finish_job(self, job_id: str, worker: str, *, state: str, now, result=None,
                   done: int | None = None, session_id: str | None = None) -> bool:
        """End a running job (``done`` or ``failed``) and drop its payload; False (and
        nothing written) if it is no longer ``worker``'s."""
        values = {"state": state, "result": result, "payload": None, "finished_at": now,
                  "heartbeat_at": now}
        if done is not None:
            values["done"] = done
        if session_id is not None:
            values["session_id"] = session_id
        found = self._s.execute(update(JobRow).where(self._running(job_id, worker))
                                .values(**values))
        return found.rowcount == 1

    def release_job(self, job_id: str, worker: str) -> bool:
        """Give a running job back to the queue, its attempt not counted (a worker told
        to stop)."""
        found = self._s.execute(update(JobRow).where(self._running(job_id, worker))
                                .values(state="queued", worker=None,
                                        attempts=JobRow.attempts - 1))
        return found.rowcount == 1

    def reap_jobs(self, now, *, max_attempts: int, failed_result: dict,
                  stale_before=None, worker: str | None = None) -> list[JobRow]:
        """Running jobs whose worker has gone (``worker``'s, or those whose heartbeat is
        older than ``stale_before``): queued again, or failed with ``failed_result`` once
        they have been tried ``max_attempts`` times.  Returns them."""
        where = [JobRow.state == "running"]
        if worker is not None:
            where.append(JobRow.worker == worker)
        if stale_before is not None:
            where.append(JobRow.heartbeat_at < stale_before)
        rows = list(self._s.scalars(select(JobRow).where(*where)
                                    .with_for_update(skip_locked=True)))
        for row in rows:
            if row.attempts >= max_attempts:
                row.state, row.result, row.payload, row.finished_at = \
                    "failed", failed_result, None, now
            else:
                row.state, row.worker = "queued", None
        self._s.flush()
        return rows


    # ---------------------------------------------------------------- idempotency keys
    def idempotency_key(self, user_id: int, route: str, key: str) -> IdempotencyKeyRow | None:
        return self._s.scalar(select(IdempotencyKeyRow).where(
            IdempotencyKeyRow.user_id == user_id, IdempotencyKeyRow.route == route,
            IdempotencyKeyRow.key == key))

    def claim_idempotency_key(self, user_id: int, route: str, key: str, digest: str,
                              now) -> int | None:
        """Mark ``key`` as taken by a request under way (status 0): its row's id; None
        when another request holds it already (a writer that did not queue behind this one)."""
        row = IdempotencyKeyRow(user_id=user_id, route=route, key=key, digest=digest,
                                status_code=0, response={}, created_at=now)
        try:
            with self._s.begin_nested():
                self._s.add(row)
        except IntegrityError:
            return None
        return row.id

    def keep_response(self, row_id: int, status_code: int, response: dict) -> None:
        self._s.execute(update(IdempotencyKeyRow).where(IdempotencyKeyRow.id == row_id)
                        .values(status_code=status_code, response=response))

    def delete_idempotency_key(self, row_id: int) -> None:
        self._s.execute(delete(IdempotencyKeyRow).where(IdempotencyKeyRow.id == row_id))

    def prune_idempotency_keys(self, before) -> None:
        self._s.execute(delete(IdempotencyKeyRow).where(IdempotencyKeyRow.created_at < before))
