"""Emulated panels over many runs: the recommendation's true score per click when a
panel of experts who err at rates of their own answers in turn, and how well the
learner estimates each member's rate (``prefpolicy reproduce --panel``, whose files are
reports/panels.py's).

A batch runs variants side by side on common random numbers: run r of every variant
has the same learner seed and every member the same generator, so ``expert-2 alone``
meets the same draws as expert-2 on the panel.  A variant is a label, a config and the
members who answer (all of them, or one: a member alone).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from ..answers.panel import Panel, mistake_panel
from ..learn.learner import Learner, LearnerConfig
from .experiment import run_seeds

__all__ = ["PANEL_CHECKPOINTS", "PanelRun", "Variant", "panel_summary", "run_panel",
           "run_panels"]

PANEL_CHECKPOINTS = (10, 20, 30, 40, 60)


# Seeds the draws of which queries a second member answers too, with the run's expert seed.
OVERLAP_STREAM = 0x0E71


@dataclass(frozen=True)
class Variant:
    """What a batch runs: a config, which panel members answer (None: all, in turn), and
    the share of queries the next member in turn answers too (a second opinion)."""

    config: LearnerConfig
    members: tuple[int, ...] | None = None
    overlap: float = 0.0


@dataclass(frozen=True)
class PanelRun:
    """One run: ``click_scores[c]``, the recommended policy's true score once ``c``
    clicks were made; per member who answered, their true rate of mistakes, the rate
    the learner estimated at the end, and their answers (second opinions included), and
    how many second opinions were given."""

    label: str
    run: int
    click_scores: np.ndarray
    truth: dict[str, float]
    estimated: dict[str, float]
    answers: dict[str, int]
    seconds: int = 0


def run_panel(variant: Variant, run: int, clicks: int, epsilons: Sequence[float],
              seed: int = 0, label: str = "panel") -> PanelRun:
    """Let the panel (or the variant's members of it) answer for ``clicks`` clicks."""
    if clicks < 1:
        raise ValueError(f"clicks must be at least 1, got {clicks}")
    learner_seed, expert_seed = run_seeds(seed, run)
    full = mistake_panel(epsilons, expert_seed)
    chosen = range(len(epsilons)) if variant.members is None else variant.members
    panel = Panel([full.members[k] for k in chosen])
    learner = Learner(variant.config, seed=learner_seed)
    shared = np.random.default_rng([OVERLAP_STREAM, expert_seed])
    by_click = [float(learner.trajectory(learner.recommended).score())]

    def scored() -> None:
        score = float(learner.trajectory(learner.recommended).score())
        gap = learner.n_comparisons - len(by_click)
        by_click.extend([by_click[-1]] * gap + [score])

    while learner.n_comparisons < clicks:
        query = learner.ask()
        name, ranking = panel.answer(query)
        learner.tell(ranking, expert=name)
        scored()
        if (len(panel.members) > 1 and learner.n_comparisons < clicks
                and shared.random() < variant.overlap):
            name, ranking = panel.second(query)
            learner.second(ranking, of=query.index, expert=name)
            scored()
    truth = {full.names[k]: float(epsilons[k]) for k in chosen}
    found = {str(r.expert): r for r in learner.reliability()}
    return PanelRun(label, run, np.asarray(by_click[: clicks + 1]), truth,
                    {name: found[name].lapse for name in truth if name in found},
                    {name: found[name].answers if name in found else 0 for name in truth},
                    len(learner.seconds))


def run_panels(variants: Mapping[str, Variant], runs: int, clicks: int,
               epsilons: Sequence[float], *, seed: int = 0, jobs: int = 1,
               progress: Callable[[Iterable[PanelRun]], Iterable[PanelRun]] | None = None
               ) -> list[PanelRun]:
    """Every variant's ``runs`` runs, in parallel over ``jobs`` workers, sorted by variant
    (in the order given) and run."""
    tasks = [(label, r) for label in variants for r in range(runs)]
    stream = Parallel(n_jobs=jobs, return_as="generator_unordered")(
        delayed(run_panel)(variants[label], r, clicks, epsilons, seed, label)
        for label, r in tasks)
    if progress is not None:
        stream = progress(stream)
    order = {label: i for i, label in enumerate(variants)}
    return sorted(stream, key=lambda res: (order[res.label], res.run))


def panel_summary(results: Sequence[PanelRun], label: str,
                  checkpoints: Sequence[int] = PANEL_CHECKPOINTS) -> dict[str, Any]:
    """A variant's figures: the mean true score at each checkpoint reached and at the
    last click (``{"10": mean, …}``), per member the true and the mean estimated rate of mistakes,
    and the share of runs whose lowest estimate is the most reliable member's."""
    own = [r for r in results if r.label == label]
    if not own:
        raise ValueError(f"no runs of {label!r}")
    scores = np.vstack([r.click_scores for r in own])
    reached = scores.shape[1] - 1
    points = sorted({c for c in checkpoints if c <= reached} | {reached})
    clicks = {str(c): float(scores[:, c].mean()) for c in points}
    truth = own[0].truth
    reliability = {}
    for name, eps in truth.items():
        estimates = np.array([r.estimated[name] for r in own if name in r.estimated])
        reliability[name] = {
            "true": eps,
            "estimated_mean": float(estimates.mean()) if len(estimates) else None,
            "estimated_sd": float(estimates.std()) if len(estimates) else None}
    best = min(truth, key=truth.__getitem__)
    # Ranked first alone: a tie for the lowest estimate ranks no one first.
    ranked = [sorted(r.estimated.values())[0] < sorted(r.estimated.values())[1]
              and min(r.estimated, key=r.estimated.__getitem__) == best
              for r in own if len(r.estimated) == len(truth) > 1]
    return {"runs": len(own), "clicks": clicks, "reliability": reliability,
            "ranked_correctly": float(np.mean(ranked)) if ranked else None}
