"""How often the stop advice comes too early (docs/clicks.md, "When to stop").

Emulated runs of a new ``ppl-ei`` session in pair mode: each stops at the first new
candidate, within ``clicks`` clicks, whose stop chance (:func:`~prefpolicy.core.model.evidence.
stop_chance`) is below the threshold; its regret is the recommendation's true score there
minus its score after ``more`` further expert calls (positive: what stopping lost).
Usage::

    python -m prefpolicy.bench.stopping --rounds 3200 --expert oracle --runs 41
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from joblib import Parallel, delayed

from ..core.answers.experts import make_expert
from ..core.learn.config import LearnerConfig
from ..core.learn.learner import Learner
from ..core.model.evidence import STOP_SURE, can_stop, stop_chance
from ..core.study.experiment import run_seeds
from ..service.session_settings import NEW_SESSION_ROUNDS, NEW_SESSION_SETTINGS

THRESHOLDS = (0.02, 0.05, 0.10, 0.20)


def one_run(config: LearnerConfig, run: int, expert, clicks: int, more: int,
            thresholds=THRESHOLDS, seed: int = 0, sure: float = STOP_SURE) -> dict:
    """Per threshold: the clicks at the stop (None: no stop within ``clicks``) and the
    regret against ``more`` further expert calls; a stop also needs the recommendation's
    probability of being the best at least ``sure`` (0: the chance alone)."""
    learner_seed, expert_seed = run_seeds(seed, run)
    learner = Learner(config, seed=learner_seed)
    judge = make_expert(expert, np.random.default_rng(expert_seed))
    stops: dict[float, tuple[int, float, int]] = {}  # threshold: (clicks, score, calls)
    score = float(learner.trajectory(learner.recommended).score())
    scores = [score]  # the recommendation's score after each expert call

    def pending() -> bool:
        if learner.n_comparisons < clicks and len(stops) < len(thresholds):
            return True
        # Then on to ``more`` calls past the last stop (none: the run is over).
        return bool(stops) and learner.n_calls < max(c for _, _, c in stops.values()) + more

    while pending():
        query = learner.ask()
        if query.step == 0 and learner.n_comparisons < clicks:
            chance = stop_chance(learner.improvement_chance())
            confidence = learner.recommendation()[1]
            for t in thresholds:
                if t not in stops and can_stop(chance, confidence, below=t, sure=sure):
                    stops[t] = (learner.n_comparisons, score, learner.n_calls)
        before = learner.n_calls
        learner.tell(judge.answer(query))
        score = float(learner.trajectory(learner.recommended).score())
        if learner.n_calls > before:
            scores.append(score)
    out = {}
    for t in thresholds:
        if t in stops:
            at, then, calls = stops[t]
            out[t] = {"clicks": at, "regret": then - scores[min(calls - 1 + more, len(scores) - 1)]}
        else:
            out[t] = None
    return out


def measure(rounds: int | None = None, expert="oracle", runs: int = 41,
            clicks: int = 100, more: int = 60, jobs: int = 2, seed: int = 0,
            sure: float = STOP_SURE) -> list[dict]:
    """The stop table's rows, one per threshold, for new ``ppl-ei`` sessions of one
    patient in pair mode (``rounds`` overriding theirs)."""
    config = LearnerConfig.from_dict({**NEW_SESSION_SETTINGS["ppl-ei"], "method": "ppl-ei",
                                      "query_mode": "pair",
                                      "rounds": rounds or NEW_SESSION_ROUNDS["ppl-ei"]})
    found = Parallel(n_jobs=jobs)(delayed(one_run)(config, r, expert, clicks, more, seed=seed,
                                                   sure=sure) for r in range(runs))
    rows = []
    for t in THRESHOLDS:
        stopped = [f[t] for f in found if f[t] is not None]
        at = np.array([s["clicks"] for s in stopped])
        regret = np.array([s["regret"] for s in stopped])
        row = {"expert": str(expert), "rounds": config.n_rounds, "threshold": t, "sure": sure,
               "stopped": len(stopped), "runs": runs}
        if stopped:
            row.update(clicks_median=float(np.median(at)),
                       clicks_iqr=[float(np.percentile(at, 25)), float(np.percentile(at, 75))],
                       regret_mean=round(float(regret.mean()), 4),
                       regret_median=round(float(np.median(regret)), 4),
                       regret_max=round(float(regret.max()), 3),
                       share_above_tolerance=round(float((regret > 0.02).mean()), 2))
        rows.append(row)
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, help="self-training rounds (default: new sessions')")
    parser.add_argument("--expert", default="oracle")
    parser.add_argument("--sure", type=float, default=STOP_SURE,
                        help="a stop also needs the recommendation this likely the best "
                             "(0: the chance alone)")
    for name, default in (("runs", 41), ("clicks", 100), ("more", 60), ("jobs", 2)):
        parser.add_argument(f"--{name}", type=int, default=default)
    args = parser.parse_args(argv)
    kind, *pairs = args.expert.split(":")  # as reproduce's --expert: mistake:epsilon=0.1
    expert = {"kind": kind, **{k: float(v) for k, v in (p.split("=", 1) for p in pairs)}}
    for row in measure(args.rounds, expert, args.runs, args.clicks, args.more, args.jobs,
                       sure=args.sure):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
