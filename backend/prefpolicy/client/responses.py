"""The bodies the client returns: the server's own response models
(:mod:`prefpolicy.api.responses`, pydantic, imported without the app), and
:class:`Query`, the open query with what a script's loop reads off it.

They are `api/responses.py`'s, the same models on the client's side."""

from __future__ import annotations

from ..api.responses import (
    BestOut,
    HealthOut,
    HistoryEntryOut,
    HistoryOut,
    ImportedOut,
    JobOut,
    MemberOut,
    MembersOut,
    PanelOut,
    PolicyOut,
    QueryOut,
    ReplayOut,
    SessionOut,
    SessionPageOut,
    ShownPolicyOut,
    UtilityOut,
)


class Query(QueryOut):
    """The open query of a session (:class:`~prefpolicy.api.responses.QueryOut`: its
    ``id``, the ``policies`` to rank, the new one first, ``recommended``, …), and whether
    a script's loop may end: :attr:`done`, :attr:`can_stop`."""

    @property
    def done(self) -> bool:
        """The session's planned answers are given (``progress.done``)."""
        return self.progress.done

    @property
    def can_stop(self) -> bool:
        """ppl-ei, at a new candidate: the chance that the next few proposals hold a
        better treatment is below 5% (``stop.can_stop``); False otherwise."""
        return self.stop is not None and self.stop.can_stop


__all__ = ["BestOut", "HealthOut", "HistoryEntryOut", "HistoryOut", "ImportedOut", "JobOut",
           "MemberOut", "MembersOut", "PanelOut", "PolicyOut", "Query", "QueryOut", "ReplayOut",
           "SessionOut", "SessionPageOut", "ShownPolicyOut", "UtilityOut"]
