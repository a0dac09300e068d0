"""The accounts' rows: users, their tokens and failed sign-ins.

A part of :class:`~prefpolicy.store.repository.Repository`, kept apart by
responsibility: the same transaction (``self._s``) as every other query.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import bindparam, delete, exists, func, or_, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from .models import LoginFailure, SessionRow, TokenRow, User, utcnow

__all__ = ["AccountRows"]

# Every request's look-up, built once (see the repository's statements).
_LIVE = or_(TokenRow.expires_at.is_(None), TokenRow.expires_at > bindparam("now"))
_VALID = (TokenRow.digest == bindparam("digest")) & (TokenRow.kind == bindparam("kind")) & _LIVE
_TOKEN = select(TokenRow, User).join(User, User.id == TokenRow.user_id).where(_VALID)
_TOKEN_OWNER = (select(User.__table__.c.name)
                .join(TokenRow.__table__, User.id == TokenRow.user_id).where(_VALID))


class AccountRows:
    """Users, tokens and failed sign-ins, inside the repository's transaction."""

    _s: Session

    # ---------------------------------------------------------------- users
    def ensure_user(self, name: str) -> int:
        """Id of the user called ``name``, created on first use (the ``local`` placeholder)."""
        uid = self._s.scalar(select(User.id).where(User.name == name))
        if uid is not None:
            return uid
        try:
            # In a savepoint: when another process creates the same user
            # first, only this insert is undone, not the caller's transaction.
            with self._s.begin_nested():
                user = User(name=name, created_at=utcnow())
                self._s.add(user)
            return user.id
        except IntegrityError:
            return self._s.scalar(select(User.id).where(User.name == name))

    def user(self, name: str) -> User | None:
        return self._s.scalar(select(User).where(User.name == name))

    def add_user(self, name: str, password_hash: str | None) -> User:
        """A new user; an IntegrityError when the name is taken."""
        user = User(name=name, password_hash=password_hash, created_at=utcnow())
        self._s.add(user)
        self._s.flush()
        return user

    def set_password(self, user: User, password_hash: str | None) -> None:
        user.password_hash = password_hash
        self._s.flush()

    def users(self) -> list[tuple[User, int, int]]:
        """Every user by name, with their numbers of sessions and of API tokens."""
        n_sessions = (select(func.count()).select_from(SessionRow)
                      .where(SessionRow.owner_id == User.id).scalar_subquery())
        n_tokens = (select(func.count()).select_from(TokenRow)
                    .where(TokenRow.user_id == User.id, TokenRow.kind == "api")
                    .scalar_subquery())
        return [tuple(row) for row in self._s.execute(
            select(User, n_sessions, n_tokens).order_by(User.name))]

    def anyone_can_sign_in(self) -> bool:
        """Whether some user has a password or an API token."""
        return bool(self._s.scalar(select(
            exists().where(User.password_hash.is_not(None))
            | exists().where(TokenRow.kind == "api"))))

    def signed_in_browsers(self, now: datetime) -> list[str]:
        """The users with a browser sign-in still live, by name."""
        return list(self._s.scalars(
            select(User.name).join(TokenRow, User.id == TokenRow.user_id)
            .where(TokenRow.kind == "browser", _LIVE).distinct().order_by(User.name),
            {"now": now}))

    # ---------------------------------------------------------------- tokens
    def add_token(self, user_id: int, kind: str, label: str, digest: str,
                  expires_at: datetime | None) -> TokenRow:
        row = TokenRow(user_id=user_id, kind=kind, label=label, digest=digest,
                       created_at=utcnow(), expires_at=expires_at)
        self._s.add(row)
        self._s.flush()
        return row

    def token(self, digest: str, kind: str, now: datetime) -> tuple[TokenRow, User] | None:
        """The unexpired token of ``kind`` with this digest, and its user."""
        row = self._s.execute(_TOKEN, {"digest": digest, "kind": kind, "now": now}).first()
        return None if row is None else (row[0], row[1])

    def token_owner(self, digest: str, kind: str, now: datetime) -> str | None:
        """The name of the user whose unexpired token of ``kind`` has this digest."""
        return self._s.connection().execute(
            _TOKEN_OWNER, {"digest": digest, "kind": kind, "now": now}).scalar()

    def tokens(self, user_id: int, kind: str, after: int | None = None,
               limit: int | None = None) -> list[TokenRow]:
        """The user's tokens of ``kind`` by id: the first ``limit`` (all if None) after
        id ``after`` (from the first if None)."""
        query = (select(TokenRow).where(TokenRow.user_id == user_id, TokenRow.kind == kind)
                 .order_by(TokenRow.id))
        if after is not None:
            query = query.where(TokenRow.id > after)
        if limit is not None:
            query = query.limit(limit)
        return list(self._s.scalars(query))

    def delete_token(self, token_id: int, user_id: int, kind: str) -> bool:
        """Delete the user's token of ``kind``; whether there was one."""
        result = self._s.execute(delete(TokenRow).where(
            TokenRow.id == token_id, TokenRow.user_id == user_id, TokenRow.kind == kind))
        return result.rowcount > 0

    def delete_tokens(self, user_id: int, kinds: Sequence[str]) -> int:
        result = self._s.execute(delete(TokenRow).where(TokenRow.user_id == user_id,
                                                        TokenRow.kind.in_(kinds)))
        return result.rowcount

    def delete_token_by_digest(self, digest: str, kind: str) -> bool:
        result = self._s.execute(delete(TokenRow).where(TokenRow.digest == digest,
                                                        TokenRow.kind == kind))
        return result.rowcount > 0

    def delete_expired_tokens(self, now: datetime) -> None:
        self._s.execute(delete(TokenRow).where(TokenRow.expires_at <= now))

    # ---------------------------------------------------------------- failed sign-ins
    def login_failures(self, column: str, value: str, since: datetime) -> list[datetime]:
        """When sign-ins failed since ``since`` for a user name or a client (``column``)."""
        field = {"name": LoginFailure.name, "client": LoginFailure.client}[column]
        return list(self._s.scalars(select(LoginFailure.at)
                                    .where(field == value, LoginFailure.at > since)
                                    .order_by(LoginFailure.at)))

    def add_login_failure(self, name: str, client: str, at: datetime) -> int:
        row = LoginFailure(name=name, client=client, at=at)
        self._s.add(row)
        self._s.flush()
        return row.id

    def delete_login_failure(self, failure_id: int) -> None:
        self._s.execute(delete(LoginFailure).where(LoginFailure.id == failure_id))

    def clear_login_failures(self, name: str) -> None:
        self._s.execute(delete(LoginFailure).where(LoginFailure.name == name))

    def prune_login_failures(self, before: datetime) -> None:
        self._s.execute(delete(LoginFailure).where(LoginFailure.at <= before))
