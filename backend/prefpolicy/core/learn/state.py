"""What the learner's loop owns, besides its generator, its demonstrations and the
method's parts: the steps, the best, the answers and the open placement.  A saved
state (:mod:`~prefpolicy.core.learn.saving`) is this, those, and the proposer's own."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..answers.preferences import Ranking
from ..answers.queries import Placement

__all__ = ["LearnerState", "Second", "adapt"]


@dataclass(frozen=True)
class Second:
    """A second opinion: another expert's answer to the query answer ``of`` answered
    (its index among the answers), given once ``at`` answers had been given."""

    of: int
    at: int
    ranking: Ranking
    expert: str | None


@dataclass
class LearnerState:
    """The loop's state of one run.

    Attributes
    ----------
    sigma, alpha : float
        The self-training's step σ_t and the exploration's weight α_t.
    best : int
        The best policy: the centre of self-training, the one a candidate meets first.
    answers : list of Ranking
        Every answer, in order.
    experts : list of str or None
        Who gave each answer (None: no one named, the one expert of most runs).
    seconds : list of Second
        Second opinions: answers of other experts to queries answered already.  They
        weigh in the recommendation from evidence and in each expert's reliability; the
        search goes on from the first answers.
    n_comparisons : int
        The pairwise comparisons the answers stand for (shown − 1 each).
    n_archive : int
        Policies placed (1 = the initial one).
    improved : bool
        Whether the candidate of the open (or last) placement beat the best.
    placement : Placement or None
        Where the open placement stands.
    """

    sigma: float
    alpha: float
    best: int = 0
    answers: list[Ranking] = field(default_factory=list)
    experts: list[str | None] = field(default_factory=list)
    seconds: list[Second] = field(default_factory=list)
    n_comparisons: int = 0
    n_archive: int = 1
    improved: bool = False
    placement: Placement | None = None


def adapt(value: float, improved: bool, increase: float, failures: float) -> float:
    """The one-fifth-style step rule: × ``increase`` on success, ÷ increase^(1/failures)
    on failure."""
    return value * increase if improved else value / increase ** (1.0 / failures)
