"""What an expert is shown: the three query modes of SPEC §5.

``pair``
    The new policy against one archive policy.  Placement is a binary
    insertion into the archive's order that starts with the current best, so
    a winner costs one click and a full placement of a policy into an archive
    of n costs at most 1 + ⌈log2 n⌉ clicks.
``ranking``
    The new policy with up to k − 1 archive policies (always the current
    best; the others spread evenly along the archive's order, or the next best
    ones: ``ranking_members``), ordered at once.
``archive``
    The new policy with the whole archive (the paper's emulated setting).

Their routes are `api/routes/queries.py`'s.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..sim.cancer import Trajectory
from .preferences import Ranking

QUERY_MODES = ("pair", "ranking", "archive")


@dataclass(frozen=True)
class Query:
    """An open question to the expert.

    Attributes
    ----------
    index : int
        Number of answers given before it in the run (its position in the log).
    kind : str
        One of ``QUERY_MODES``.
    candidate : int
        Id of the policy being placed (ids number policies in order of demonstration).
    policies : tuple of int
        Ids shown, the candidate first.
    trajectories : tuple of Trajectory
        The treatment each shown policy gives, aligned with ``policies``.
    step : int
        Clicks already spent placing this candidate (pair mode), else 0.
    """

    index: int
    kind: str
    candidate: int
    policies: tuple[int, ...]
    trajectories: tuple[Trajectory, ...] = field(repr=False, compare=False)
    step: int = 0


@dataclass(frozen=True)
class Placement:
    """Where the placement of a candidate stands (plain data, saved with the learner).

    ``order`` is the archive, best first, frozen when the candidate was proposed;
    in pair mode the insertion point is searched in ``order[lo:hi]``.
    """

    candidate: int
    order: tuple[int, ...]
    lo: int = 0
    hi: int = 0
    step: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"candidate": self.candidate, "order": list(self.order),
                "lo": self.lo, "hi": self.hi, "step": self.step}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Placement:
        return cls(int(data["candidate"]), tuple(int(x) for x in data["order"]),
                   int(data["lo"]), int(data["hi"]), int(data["step"]))


def start(candidate: int, order: list[int]) -> Placement:
    return Placement(candidate, tuple(order), 0, len(order), 0)


def shown(mode: str, placement: Placement, ranking_size: int,
          members: str = "spread",
          same: Callable[[int, int], bool] | None = None) -> tuple[int, ...]:
    """The ids a query shows, candidate first.

    ``members`` is the config's ``ranking_members``: a ranking's others beside the best,
    ``"spread"`` evenly along the archive's order (its worst included), ``"top"`` the
    next best ones, leaving out any that ``same`` (if given) says is practically the
    same as one chosen already."""
    order = placement.order
    if mode == "archive":
        return (placement.candidate, *order)
    if mode == "ranking":
        if members == "top":
            others = _distinct_top(placement, ranking_size, same)
        else:
            others = _spread(order[1:], ranking_size - 2)
        return (placement.candidate, order[0], *others)
    if mode == "pair":
        return (placement.candidate, order[_probe(placement)])
    raise ValueError(f"unknown query mode {mode!r}; expected one of {', '.join(QUERY_MODES)}")


def _distinct_top(placement: Placement, ranking_size: int,
                  same: Callable[[int, int], bool] | None) -> tuple[int, ...]:
    """The next best after the best, each unlike the ones chosen before it."""
    if same is None:
        return tuple(placement.order[1:ranking_size - 1])
    chosen = [placement.candidate, placement.order[0]]
    for pid in placement.order[1:]:
        if len(chosen) >= ranking_size:
            break
        if not any(same(pid, other) for other in chosen):
            chosen.append(pid)
    return tuple(chosen[2:])


def _probe(p: Placement) -> int:
    # The first click is always against the best; then a plain binary search.
    return 0 if p.step == 0 else (p.lo + p.hi) // 2


def _spread(items: tuple[int, ...], count: int) -> tuple[int, ...]:
    if count <= 0 or not items:
        return ()
    if count >= len(items):
        return tuple(items)
    picks = np.unique(np.round(np.linspace(0, len(items) - 1, count)).astype(int))
    return tuple(items[k] for k in picks)


def advance(mode: str, placement: Placement, ranking: Ranking,
            rule: str = "binary") -> Placement | None:
    """Next placement state after an answer, or None when the candidate is placed.

    ``rule`` is the config's ``placement``: ``"best"`` places a pair-mode candidate
    with its first answer, against the best, whatever it is; ``"confirm"`` places a
    loser with that answer too, and asks a winner once more, against the runner-up."""
    if mode != "pair" or rule == "best":
        return None
    if rule == "confirm":
        return _confirmation(placement, ranking)
    cand = placement.candidate
    probe = _probe(placement)
    level, other_level = _level(ranking, cand), _level(ranking, placement.order[probe])
    if level == other_level:
        return None  # tied with the probe: placed beside it
    lo, hi = placement.lo, placement.hi
    if level < other_level:
        hi = probe
    else:
        lo = probe + 1
    if placement.step == 0 and level < other_level:
        return None  # beats the best: a one-click placement
    if lo >= hi:
        return None
    return Placement(cand, placement.order, lo, hi, placement.step + 1)


def _confirmation(placement: Placement, ranking: Ranking) -> Placement | None:
    """The ``confirm`` rule: after a win against the best, one comparison with the
    runner-up (``order[1]``, probed as the middle of [1, 2)); else placed."""
    if placement.step > 0 or len(placement.order) < 2:
        return None
    if _level(ranking, placement.candidate) >= _level(ranking, placement.order[0]):
        return None
    return Placement(placement.candidate, placement.order, 1, 2, 1)


def _level(ranking: Ranking, pid: int) -> int:
    """The level of ``ranking`` (0 the best) that holds ``pid``."""
    return next(i for i, members in enumerate(ranking) if pid in members)
