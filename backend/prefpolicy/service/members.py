"""A session's panel: the accounts beside its owner, each an ``expert`` (answers) or an
``observer`` (reads).  The owner adds and removes them; every member reads the list.

What each role may do is one rule, :func:`~prefpolicy.service.records.check_role`.

Their routes are `api/routes/members.py`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime

from ..store import Database, Repository
from ..store.models import MEMBER_ROLES, SessionRow, utcnow
from .errors import Conflict, Invalid, NotFound
from .records import session_access, session_role


def member_view(name: str, role: str, added_at: datetime) -> dict:
    return {"username": name, "role": role, "added_at": added_at}


class Members:
    """The panels of the sessions of one database; the
    :class:`~prefpolicy.service.sessions.Service` holds one as ``service.members``."""

    def __init__(self, db: Database):
        self.db = db

    def members(self, user: str, sid: str) -> dict:
        """The session's owner (role "owner") and then its members in the order they were
        added, and the role of ``user``, who may be any of them."""
        with self.db.read() as repo:
            row, role = session_role(repo, user, sid)
            return {"session_id": sid, "role": role, "members": _listed(repo, row)}

    def add(self, user: str, sid: str, username: str, role: str) -> tuple[bool, dict]:
        """Put account ``username`` on the panel as ``role`` (the owner only): (whether it
        is new, the member).  Already a member: the same role changes nothing, another
        replaces it."""
        if role not in MEMBER_ROLES:
            raise Invalid(f"role: {role!r} is not a role of a member; one of "
                          f"{', '.join(MEMBER_ROLES)}")
        with self.db.write() as repo:
            row = session_access(repo, user, sid, "own")
            account = repo.user(username)
            if account is None:
                raise Invalid(f"username: there is no account {username!r} here; an "
                              f"administrator adds one (prefpolicy users add NAME)",
                              problem="unknown-user", username=username)
            if account.id == row.owner_id:
                raise Conflict(f"{username} owns session {sid}: the owner is on its panel "
                               f"with every right already", problem="member-is-owner")
            member = repo.member(sid, account.id)
            if member is None:
                member = repo.add_member(sid, account.id, role, utcnow())
                return True, member_view(username, member.role, member.added_at)
            member.role = role
            return False, member_view(username, member.role, member.added_at)

    def remove(self, user: str, sid: str, username: str) -> None:
        """Take account ``username`` off the panel (the owner only); it loses all access.
        Its answers stay in the log, with its name."""
        with self.db.write() as repo:
            row = session_access(repo, user, sid, "own")
            account = repo.user(username)
            if account is not None and account.id == row.owner_id:
                raise Conflict(f"{username} owns session {sid}: an owner is not removed "
                               f"from its panel", problem="member-is-owner")
            if account is None or not repo.delete_member(sid, account.id):
                raise NotFound(f"{username!r} is not a member of session {sid}",
                               username=username)


def _listed(repo: Repository, row: SessionRow) -> list[Mapping]:
    owner = member_view(repo.owner_name(row), "owner", row.created_at)
    return [owner, *(member_view(*found) for found in repo.members(row.id))]
