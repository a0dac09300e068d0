"""Speed of the RankSVM fit on real visitation vectors: exact solver against liblinear."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from ..core.model.ranking.estimators import LinearRankSVM, pairs_from_levels
from ..core.sim.cancer import CancerTreatment
from ..core.sim.features import BinLayout, visitation
from ..core.sim.policy import random_params
from .timing import median_seconds

# liblinear needs seconds from a few hundred policies on: one timing there.
LIBLINEAR_REPEATS_ABOVE = 200


def _objective(w, X, pairs, C):
    u = X @ w
    return float(0.5 * w @ w + C * np.maximum(0.0, 1.0 - (u[pairs[:, 0]] - u[pairs[:, 1]])).sum())


def ranking_fit(sizes: Sequence[int] = (50, 200, 400), repeats: int = 5, C: float = 1000.0,
                partial_fraction: float = 0.1, seed: int = 0) -> list[dict]:
    """Median fit time and objective of (P), exact vs liblinear, full and partial orders.

    The archive holds ``size`` random policies rolled out in the simulator;
    the full order ranks them by their true score, the partial one keeps a
    random ``partial_fraction`` of its pairs.  liblinear is timed once above
    ``LIBLINEAR_REPEATS_ABOVE`` policies.
    """
    rows = []
    for size in sizes:
        traj = CancerTreatment().rollout(random_params(np.random.default_rng(seed), size))
        X = visitation(traj, BinLayout())
        full = pairs_from_levels(-traj.score())
        keep = np.random.default_rng(seed + 1).random(len(full)) < partial_fraction
        for order, pairs in (("full", full), ("partial", full[keep])):
            for solver in ("exact", "liblinear"):
                n = repeats if solver == "exact" or size <= LIBLINEAR_REPEATS_ABOVE else 1
                model = LinearRankSVM(C=C, solver=solver)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    seconds = median_seconds(lambda: model.fit(X, pairs=pairs), n)
                rows.append({"archive": size, "pairs": int(len(pairs)), "order": order,
                             "solver": solver, "seconds": seconds,
                             "objective": _objective(model.coef_, X, pairs, C),
                             "converged": bool(model.converged_)})
    return rows


def markdown(rows: Sequence[dict]) -> str:
    """The fit table: per archive and order, both solvers and liblinear's objective gap."""
    lines = ["Random policies rolled out in the simulator, their visitation vectors under the "
             "full order of their true scores or a random tenth of its pairs, C = 1000, one BLAS "
             "thread; medians (liblinear timed once above 200 policies).", "",
             "| archive | order | pairs | exact (ms) | liblinear (ms) | × | liblinear's objective "
             "vs exact | liblinear converged |", "|---:|---|---:|---:|---:|---:|---:|---|"]
    by_key = {(r["archive"], r["order"], r["solver"]): r for r in rows}
    for (size, order, solver), exact in by_key.items():
        if solver != "exact":
            continue
        lib = by_key[(size, order, "liblinear")]
        gap = (lib["objective"] - exact["objective"]) / abs(exact["objective"])
        lines.append(f"| {size} | {order} | {exact['pairs']:,} | {exact['seconds'] * 1e3:,.1f} | "
                     f"{lib['seconds'] * 1e3:,.1f} | {lib['seconds'] / exact['seconds']:.1f} | "
                     f"{gap:+.2%} | {'yes' if lib['converged'] else 'no'} |")
    return "\n".join(lines)
