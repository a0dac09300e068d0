"""The session database: users, sessions, the answer log, policies and snapshots.

The answer log (``answers``) with the session's config and seed is the truth;
``snapshots`` and ``policies`` are derived from it and can be rebuilt by
re-running the log (``GET /api/sessions/{id}/replay`` checks that they agree).

Numbering shared by the tables of one session:

* an answer's ``seq`` is its position in the log, 0, 1, …; its ``query_id`` is the
  id of the query it answered.  Query ids are never reused within a session: the
  open query's id is ``n_answers + 2 × undos`` (``SessionRow.undos``), which grows
  with every answer and every undo, so a session that was never undone has
  ``query_id == seq`` and a query reopened by undo gets a new id;
* a snapshot's ``seq`` is the number of answers it includes: snapshot 0 is
  the learner as created, snapshot k + 1 the learner after answer k;
* a policy's ``pid`` is the learner's id (order of demonstration) and
  ``first_seq`` the number of answers given when it was proposed.
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    BigInteger,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

ANSWER_SOURCES = ("human", "script", "auto")
# What a member of a session's panel may do beside its owner: ``expert`` answers (and
# undoes its own last answer, runs auto), ``observer`` only reads.
MEMBER_ROLES = ("expert", "observer")
LOCAL_USER = "local"
TOKEN_KINDS = ("api", "browser", "link")


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite keeps no zone)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is not None:
            if value.tzinfo is None:
                raise ValueError("store datetimes with a timezone")
            value = value.astimezone(UTC)
            if dialect.name == "sqlite":
                value = value.replace(tzinfo=None)
        return value

    def process_result_value(self, value, dialect):
        if value is not None:
            # PostgreSQL answers in the connection's TimeZone setting, whatever it is.
            value = value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)
        return value


def utcnow() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    # Named constraints: Alembic's batch mode on SQLite recreates tables and can
    # only drop or alter a constraint it can name.
    metadata = MetaData(naming_convention={
        "ix": "ix_%(column_0_label)s",
        "uq": "uq_%(table_name)s_%(column_0_N_name)s",
        "ck": "ck_%(table_name)s_%(constraint_name)s",
        "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
        "pk": "pk_%(table_name)s",
    })


class User(Base):
    """An account.  ``password_hash`` is an argon2 hash, or None for a user who
    signs in only with tokens (a script) or one-time links (the ``local`` user
    of a first start)."""

    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    password_hash: Mapped[str | None] = mapped_column(String(255), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class TokenRow(Base):
    """A credential given out as a random secret, of which only the SHA-256 is kept.

    ``api``: a Bearer token for scripts, until revoked.  ``browser``: the
    cookie of a signed-in browser, until it expires or signs out.  ``link``: a
    one-time sign-in link, used up when a browser signs in with it.
    """

    __tablename__ = "tokens"
    __table_args__ = (
        CheckConstraint("kind IN (%s)" % ", ".join(f"'{k}'" for k in TOKEN_KINDS), name="kind"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    label: Mapped[str] = mapped_column(String(100))
    digest: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 hex of the secret
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class LoginFailure(Base):
    """A failed password sign-in, kept for the length of the rate limit's window."""

    __tablename__ = "login_failures"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), index=True)
    client: Mapped[str] = mapped_column(String(64), index=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime(), index=True)


class SessionRow(Base):
    """A learning session: who owns it, how the learner is set up, and its seed."""

    __tablename__ = "sessions"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    config: Mapped[dict] = mapped_column(JSON)  # LearnerConfig.to_dict()
    expert: Mapped[dict] = mapped_column(JSON)  # {"kind": "human"} or {"kind": "emulated", …}
    seed: Mapped[int] = mapped_column(BigInteger)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    # What the pages show (survival month, reference treatment, planned answers); None
    # for a session from before they existed: the defaults.  Never read by the learner.
    display: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # Answers undone so far (the open query's id is n_answers + 2 × undos: never reused),
    # and the query whose answer the last undo dropped: an undo sent again for it, with
    # nothing answered since, drops nothing.
    undos: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    undone_query_id: Mapped[int | None] = mapped_column(Integer, nullable=True)


class SessionMember(Base):
    """An account on a session's panel beside its owner, and its role (``MEMBER_ROLES``).

    The owner is no row of its own: it is ``SessionRow.owner_id``.
    """

    __tablename__ = "session_members"
    __table_args__ = (
        UniqueConstraint("session_id", "user_id"),
        CheckConstraint("role IN (%s)" % ", ".join(f"'{r}'" for r in MEMBER_ROLES),
                        name="role"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"))
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    role: Mapped[str] = mapped_column(String(16))
    added_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


MAX_NOTE = 1000


class AnswerRow(Base):
    """One expert answer, in log order; the UNIQUE key lets one writer win a race."""

    __tablename__ = "answers"
    __table_args__ = (
        UniqueConstraint("session_id", "seq"),
        CheckConstraint("source IN (%s)" % ", ".join(f"'{s}'" for s in ANSWER_SOURCES),
                        name="source"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    query_id: Mapped[int] = mapped_column(Integer)
    shown: Mapped[list] = mapped_column(JSON)  # policy ids of the query, as shown
    ranking: Mapped[list] = mapped_column(JSON)  # levels of ids, best first
    source: Mapped[str] = mapped_column(String(16))
    # The emulated expert that gave an "auto" answer, so replay can re-ask it.
    expert: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    # The expert's free-text note with the answer (plain text), or None.
    note: Mapped[str | None] = mapped_column(String(MAX_NOTE), nullable=True)
    # The name of the account that gave the answer (an import's: the file's, whether or
    # not such an account is here); None in a row from before revision 0007, which
    # reads as the session's owner's.
    answered_by: Mapped[str | None] = mapped_column(String(100), nullable=True)


class PolicyRow(Base):
    """A demonstrated policy: its 41 parameters and the treatment it gave."""

    __tablename__ = "policies"

    session_id: Mapped[str] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), primary_key=True)
    pid: Mapped[int] = mapped_column(Integer, primary_key=True)
    first_seq: Mapped[int] = mapped_column(Integer)
    params: Mapped[list] = mapped_column(JSON)
    trajectory: Mapped[dict] = mapped_column(JSON)  # Trajectory.to_dict()
    score: Mapped[float] = mapped_column(Float)


class SnapshotRow(Base):
    """The learner after ``seq`` answers (a cache of the log) and a summary of it.

    One is stored with every answer, so each must not grow with the session
    (else a session's snapshots grow with the square of its length):

    * ``state`` is ``Learner.compact_state()`` (version 2), restored with the
      session's policies' parameters and its answers.  Version 1, the whole
      ``Learner.state_dict()``, is the form of databases from before; it still
      restores as it is.
    * ``utility`` is J_t's weights over the visitation features as shown
      (``ppl``, ``ppl-ei``; else null).  J_t changes only when a candidate is
      placed, which opens the next query at step 0; a snapshot whose query is at
      step s > 0 has the J_t of snapshot ``seq − s`` and, from version 2 on,
      leaves its own ``utility`` null.
    """

    __tablename__ = "snapshots"
    # Progress finds the last change of the best from this index alone, not from
    # rows that carry a learner's state each.
    __table_args__ = (Index("ix_snapshots_progress", "session_id", "seq", "best"),)

    session_id: Mapped[str] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), primary_key=True)
    seq: Mapped[int] = mapped_column(Integer, primary_key=True)
    state: Mapped[dict] = mapped_column(JSON)  # Learner.compact_state()
    # What the read endpoints show (open query, σ, α, best, conflicts), so that
    # they need not rebuild a learner; J_t's weights apart, being large.
    summary: Mapped[dict] = mapped_column(JSON)
    utility: Mapped[list | None] = mapped_column(JSON, nullable=True)
    # The summary's best policy, where progress finds its last change (null only
    # in a row written by code from before revision 0005).
    # Deferred: no one loads it with a row, so rows also read from a database
    # migrated no further than 0004.
    best: Mapped[int | None] = mapped_column(Integer, nullable=True, deferred=True)


JOB_KINDS = ("replay", "import")
JOB_STATES = ("queued", "running", "done", "failed")


class JobRow(Base):
    """Long work (a replay, an import) run outside the request that asked for it.

    ``state`` goes queued → running → done | failed; ``done`` of ``total`` answers
    re-run so far.  ``payload`` is what the job needs (an import's document), dropped
    once it has run; ``result`` what ``GET /api/jobs/{id}`` gives when done (or the
    error when failed).  ``worker`` and ``heartbeat_at`` say who runs it and when it
    last said so: a running job whose worker has gone silent is failed or run again,
    never left running.
    """

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint("kind IN (%s)" % ", ".join(f"'{k}'" for k in JOB_KINDS), name="kind"),
        CheckConstraint("state IN (%s)" % ", ".join(f"'{s}'" for s in JOB_STATES),
                        name="state"),
        Index("ix_jobs_state", "state", "created_at"),
    )

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    # The session replayed, or the one an import created (once done).
    session_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    state: Mapped[str] = mapped_column(String(16), default="queued")
    done: Mapped[int] = mapped_column(Integer, default=0)
    total: Mapped[int] = mapped_column(Integer, default=0)
    payload: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    worker: Mapped[str | None] = mapped_column(String(100), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    heartbeat_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class IdempotencyKeyRow(Base):
    """A request sent with an ``Idempotency-Key``: the first response, kept for a day.

    The same user, route and key with the same body (``digest``, the SHA-256 of its
    canonical JSON) get ``response`` again; another body is refused.
    """

    __tablename__ = "idempotency_keys"
    __table_args__ = (UniqueConstraint("user_id", "route", "key"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    route: Mapped[str] = mapped_column(String(64))
    key: Mapped[str] = mapped_column(String(255))
    digest: Mapped[str] = mapped_column(String(64))
    status_code: Mapped[int] = mapped_column(Integer)
    response: Mapped[dict] = mapped_column(JSON)  # {"body": …, "headers": {…}}
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow, index=True)
