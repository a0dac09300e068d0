"""How a panel's members agree: with the rest of the panel, with each other, and where
they split; from what the recommendation from evidence found
(:class:`~prefpolicy.core.model.evidence.Assessment`).

* **Agreement with the panel**: for each comparison a member stated, the probability
  that the other answers give it (:func:`~prefpolicy.core.model.evidence.support`),
  averaged over the member's comparisons: 1 when the rest of the panel backs every one
  of their answers, ½ when it says nothing of them, 0 when it contradicts them all.
* **Krippendorff's α** (nominal) over the pairs of policies that two members or more
  compared (a unit each, its values which of the two was preferred): 1 when they always
  agree, 0 when they agree as often as chance would, below 0 when less.  None where
  no pair was compared by two members.
* **Splits**: the pairs that members ordered both ways, with who said which.
* **Flagged**: a member with :data:`FLAG_MIN` comparisons or more whose answers the
  rest of the panel backs less than half of the time on average (agreement below ½):
  their answers run against the panel's; the evidence is the agreement, the number of
  their comparisons the others contradict, and their estimated rate of mistakes.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from .evidence import Assessment

__all__ = ["FLAG_MIN", "Member", "PanelAgreement", "Split", "krippendorff_alpha",
           "panel_agreement"]

# A member is flagged only on this many comparisons or more.
FLAG_MIN = 5


@dataclass(frozen=True)
class Member:
    """One member's answers, estimated rate of mistakes (with its 90% interval) and
    agreement with the rest of the panel."""

    expert: str | None
    answers: int
    comparisons: int
    lapse: float
    lapse_low: float
    lapse_high: float
    agreement: float | None
    contradicted: int
    flagged: bool


@dataclass(frozen=True)
class Split:
    """A pair of policies members ordered both ways: who put ``first`` above ``second``,
    and who the other way round."""

    first: int
    second: int
    for_first: tuple[str | None, ...]
    for_second: tuple[str | None, ...]


@dataclass(frozen=True)
class PanelAgreement:
    members: tuple[Member, ...]
    alpha: float | None
    units: int
    splits: tuple[Split, ...]


def krippendorff_alpha(units: list[list[int]]) -> float | None:
    """Krippendorff's α for nominal values: ``units``, each the values (small integers)
    the coders gave one unit; units of one value are not pairable and count for nothing.
    None where fewer than two values are pairable or all of them are the same value."""
    pairable = [u for u in units if len(u) >= 2]
    if not pairable:
        return None
    k = 1 + max(v for u in pairable for v in u)
    coincidence = np.zeros((k, k))
    for unit in pairable:
        counts = np.bincount(unit, minlength=k).astype(float)
        pairs = np.outer(counts, counts) - np.diag(counts)
        coincidence += pairs / (len(unit) - 1)
    totals = coincidence.sum(axis=1)
    n = totals.sum()
    observed = coincidence.sum() - np.trace(coincidence)
    expected = (totals.sum() ** 2 - (totals ** 2).sum()) / (n - 1)
    if expected <= 0:
        return None
    return float(1.0 - observed / expected)


def panel_agreement(found: Assessment, level: float = 0.9) -> PanelAgreement:
    """The panel's agreement from the recommendation's assessment (see the module
    docstring); the rates of mistakes' intervals at ``level``."""
    names = [r.expert for r in found.experts]
    members = []
    for k, r in enumerate(found.experts):
        held = found.support[found.owner == k]
        agreement = float(held.mean()) if len(held) else None
        low, high = r.interval(level)
        members.append(Member(
            r.expert, r.answers, r.comparisons, r.lapse, low, high, agreement,
            int((held < 0.5).sum()),
            agreement is not None and len(held) >= FLAG_MIN and agreement < 0.5))
    # Which of the two (by id order) each member put first, per pair.
    said: dict[tuple[int, int], dict[int, list[int]]] = defaultdict(lambda: defaultdict(list))
    for (better, worse), k in zip(found.pairs.tolist(), found.owner.tolist(), strict=True):
        key = (min(better, worse), max(better, worse))
        said[key][k].append(int(better == key[1]))
    shared = {key: by for key, by in said.items() if len(by) >= 2}
    alpha = krippendorff_alpha([[v for values in by.values() for v in values]
                                for by in shared.values()])
    splits = []
    for (a, b), by in sorted(shared.items()):
        ups = tuple(names[k] for k, values in by.items() if 0 in values)
        downs = tuple(names[k] for k, values in by.items() if 1 in values)
        if len(by) >= 2 and ups and downs:  # two members or more, both ways
            splits.append(Split(a, b, ups, downs))
    return PanelAgreement(tuple(members), alpha, len(shared), tuple(splits))
