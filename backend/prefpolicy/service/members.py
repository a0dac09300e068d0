"""A session's panel: the accounts beside its owner, each an ``expert`` (answers) or an
``observer`` (reads).  The owner adds and removes them; every member reads the list.

What each role may do is one rule, :func:`~prefpolicy.service.records.check_role`.

Their routes are `api/routes/members.py`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime

from ..core.learn.learner import Learner
from ..store import Database, Repository
from ..store.models import MEMBER_ROLES, SessionRow, utcnow
from .checks import learner_errors
from .errors import Conflict, Invalid, NotFound
from .learner_cache import LearnerCache
from .records import learner_after, session_access, session_log_access, session_role

# Why a session has no estimate of its members' reliability.
NO_EVIDENCE = ("this session recommends the winner of the comparisons, not from the "
               "evidence of every answer (recommend=evidence, ppl-ei's), so no answer is "
               "weighed by who gave it")


def member_view(name: str, role: str, added_at: datetime) -> dict:
    return {"username": name, "role": role, "added_at": added_at}


class Members:
    """The panels of the sessions of one database; the
    :class:`~prefpolicy.service.sessions.Service` holds one as ``service.members``."""

    def __init__(self, db: Database, learners: LearnerCache | None = None):
        self.db = db
        self.learners = LearnerCache() if learners is None else learners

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


    def panel(self, user: str, sid: str) -> dict:
        """How the panel agrees: per member (the owner first, then the members, then
        anyone who answered and was removed since) the answers, the estimated rate of
        mistakes with its 90% interval, the agreement with the rest of the panel, the
        comparisons the others contradict and whether they are flagged; Krippendorff's α
        over the pairs two members compared, the pairs that split them, and the
        recommendation with its probability (readable by every member)."""
        with self.db.read() as repo:
            row, version, _role = session_log_access(repo, user, sid, "read")
            n = version[0]
            learner = self.learners.take(sid, version)
            if learner is None:
                with learner_errors():
                    learner = learner_after(repo, row, n)
            listed = _listed(repo, row)
            owner = listed[0]["username"]
            answered = [owner if name is None else name for name in repo.answerers(sid, n)]
        self.learners.put(sid, version, learner)
        return panel_view(sid, n, learner, listed, answered, owner)


def panel_view(sid: str, n: int, learner: Learner, listed: list[Mapping],
               answered: list[str], owner: str) -> dict:
    """The body of ``GET …/panel`` (see :meth:`Members.panel`)."""
    found = learner.agreement()

    def named(expert: str | None) -> str:
        return owner if expert is None else expert

    roles = {m["username"]: m["role"] for m in listed}
    names = [*roles, *dict.fromkeys(a for a in answered if a not in roles)]
    by = {} if found is None else {named(m.expert): m for m in found.members}
    members = []
    for name in names:
        m = by.get(name)
        members.append({
            "username": name, "role": roles.get(name), "answers": answered.count(name),
            "comparisons": None if m is None else m.comparisons,
            "mistake_rate": None if m is None else m.lapse,
            "mistake_interval": None if m is None else [m.lapse_low, m.lapse_high],
            "agreement": None if m is None else m.agreement,
            "contradicted": None if m is None else m.contradicted,
            "flagged": False if m is None else m.flagged})
    recommendation = learner.recommendation()

    return {
        "session_id": sid, "n_answers": n,
        "reliability": None if found is None else learner.config.reliability,
        "reason": NO_EVIDENCE if found is None else None,
        "members": members,
        "alpha": None if found is None else found.alpha,
        "shared_pairs": 0 if found is None else found.units,
        "splits": [] if found is None else [
            {"policies": [s.first, s.second],
             "for_first": [named(e) for e in s.for_first],
             "for_second": [named(e) for e in s.for_second]} for s in found.splits],
        "recommended": recommendation.policy, "probability": recommendation.probability}


def _listed(repo: Repository, row: SessionRow) -> list[Mapping]:
    owner = member_view(repo.owner_name(row), "owner", row.created_at)
    return [owner, *(member_view(*found) for found in repo.members(row.id))]
