"""An emulated panel: several experts, each with a name, answering the queries in turn.

A panel of clinicians errs at rates of its own members; the emulated one is made of
:mod:`~prefpolicy.core.answers.experts`' experts, each with a generator of its own (so
that one member's draws never shift another's), and the member who answers query k is
member k mod m.  The answer comes with the member's name, which the learner is told
(:meth:`~prefpolicy.core.learn.learner.Learner.tell`'s ``expert``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .experts import Expert, make_expert
from .preferences import Ranking
from .queries import Query

__all__ = ["Panel", "mistake_panel"]


class Panel:
    """Named experts answering in turn: query ``k`` goes to member ``k mod m``.

    Parameters
    ----------
    members : sequence of (name, Expert)
    """

    def __init__(self, members: Sequence[tuple[str, Expert]]):
        if not members:
            raise ValueError("a panel has at least one member")
        names = [name for name, _ in members]
        if len(set(names)) != len(names):
            raise ValueError(f"a panel's members have names of their own, got {names}")
        self.members = list(members)

    @property
    def names(self) -> list[str]:
        return [name for name, _ in self.members]

    def member(self, index: int) -> tuple[str, Expert]:
        """Who answers the query of this index (the number of answers before it)."""
        return self.members[index % len(self.members)]

    def answer(self, query: Query) -> tuple[str, Ranking]:
        """The member whose turn it is, and their answer."""
        name, expert = self.member(query.index)
        return name, expert.answer(query)

    def second(self, query: Query) -> tuple[str, Ranking]:
        """The next member in turn, and their answer to the same query: a second
        opinion (the member whose turn it was, on a panel of one)."""
        name, expert = self.member(query.index + 1)
        return name, expert.answer(query)


def mistake_panel(epsilons: Sequence[float], seed: int | Sequence[int],
                  spec: Mapping[str, Any] | None = None) -> Panel:
    """Members ``expert-1`` … ``expert-m`` that err with these rates (``mistake`` experts,
    with ``spec``'s other settings, e.g. a criterion), member k drawing from
    ``default_rng([*seed, k])``."""
    base = [int(seed)] if isinstance(seed, (int, np.integer)) else [int(s) for s in seed]
    return Panel([(f"expert-{k + 1}", make_expert(
        {**(spec or {}), "kind": "mistake", "epsilon": float(eps)},
        np.random.default_rng([*base, k]))) for k, eps in enumerate(epsilons)])
