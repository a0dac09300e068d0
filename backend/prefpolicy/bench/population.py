"""Where a cohort's gap is: ppl-ei's self-training with one part changed at a time.

Diagnostics, not methods (docs/population.md): each replaces one part of ppl-ei's
proposal step and measures the recommended policy on held-out patients.

=============  ==============================================================
``utility``    ``learned`` (J_t's expected improvement, as ppl-ei),
               ``true`` (the true cohort score: a perfect J_t) or ``lcb``
               (J_t's posterior mean − ``kappa`` sd: pessimism)
``patients``   ``shown`` (the cohort the expert ranks, as ppl-ei), ``fresh``
               (as many drawn afresh for every proposal) or ``fixed`` (a
               larger population drawn once, ``size`` patients)
``search``     ``sample`` (ppl-ei's offspring around the best) or ``cma`` (a
               CMA-ES of the same budget, started at the best)
``features``   ``visitation`` (the cohort's mean μ, as ppl-ei), ``strata``
               (μ counted apart for four strata of initial state, M0 and W0
               below 1 or not: :func:`strata_visitation`), ``soft-peaks``
               (:func:`soft_peaks`), ``extremes`` (:func:`extremes`) or
               ``visitation+extremes``
=============  ==============================================================

``bins`` and ``prior_scale`` are the session's settings of those names (the
product's ``features="peaks"`` and ``simulate`` are settings of ppl-ei itself).

The simulated patients come from the session's distribution with a stream of their
own; the expert (the oracle) still ranks the shown cohort. :func:`representation`
asks whether J_t's form is the limit: a utility fitted on many exactly ranked policies,
then optimised. Usage::

    python -m prefpolicy.bench.population --utility true --search cma --runs 11
    python -m prefpolicy.bench.population --representation levels --population 128
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from joblib import Parallel, delayed

from ..core.answers.experts import make_expert
from ..core.learn.cmaes import CMAES
from ..core.learn.config import constant_dose_params
from ..core.learn.improvement import ExpectedImprovement
from ..core.learn.learner import Learner, LearnerConfig
from ..core.model.bayes import BradleyTerryRanker, expected_improvement
from ..core.sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients
from ..core.sim.features import BinLayout, peak_features, visitation, visited_cells
from ..core.sim.policy import N_PARAMS
from ..core.study.experiment import held_out_patients, run_seeds

SIMULATED_STREAM = 0x9091
CHOICES = {"utility": ("learned", "true", "lcb"), "patients": ("shown", "fresh", "fixed"),
           "search": ("sample", "cma"),
           "features": ("visitation", "strata", "soft-peaks", "extremes", "visitation+extremes")}
DENSE = ("soft-peaks", "extremes", "visitation+extremes")


class DiagnosticFeatures:
    """The features of a diagnostic's ``features`` variant, of policies and treatments."""

    def __init__(self, kind: str, layout: BinLayout, env):
        self.kind, self.layout = kind, layout
        if kind in DENSE:
            self.n = _features(env.rollout(np.zeros((1, N_PARAMS))), kind).shape[1]
        else:
            self.n = (4 if kind == "strata" else 1) * layout.n_features

    def __call__(self, theta, traj):
        if self.kind == "strata":
            return strata_visitation(traj, self.layout)
        if self.kind in DENSE:
            return _features(traj, self.kind)
        return visitation(traj, self.layout)


class Diagnostic(ExpectedImprovement):
    """ppl-ei's proposer with one part of its proposal step replaced (see the module
    docstring)."""

    def __init__(self, config: LearnerConfig, seed: int, utility: str = "learned",
                 patients: str = "shown", size: int = 64, search: str = "sample",
                 cma_sigma: float | None = None, cma_popsize: int | None = None,
                 features: str = "visitation", kappa: float = 1.0):
        super().__init__(config, seed)
        self.variant = dict(utility=utility, patients=patients, size=size, search=search,
                            cma_sigma=cma_sigma, cma_popsize=cma_popsize, features=features,
                            kappa=kappa)

    def population(self, run: Learner):
        v = self.variant
        if v["patients"] == "shown":
            return run.env
        key = [SIMULATED_STREAM, self.seed] + ([run.state.n_archive]
                                               if v["patients"] == "fresh" else [])
        size = run.env.size if v["patients"] == "fresh" else v["size"]
        return Cohort(draw_patients(size, DEFAULT_DISTRIBUTION, np.random.default_rng(key)),
                      run.env.horizon)

    def values(self, run: Learner, env, kids, reference):
        traj = env.rollout(kids)
        posterior = run.utility_model.posterior_
        if self.variant["utility"] == "true":
            return -traj.score()
        if self.variant["features"] in DENSE:
            mean, std = posterior.difference_moments(
                _features(traj, self.variant["features"]), reference)
            return expected_improvement(mean, std)
        cells = (strata_cells(traj, run.layout) if self.variant["features"] == "strata"
                 else visited_cells(traj, run.layout))
        mean, std = posterior.visit_difference_moments(cells, reference)
        if self.variant["utility"] == "lcb":
            return mean - self.variant["kappa"] * std
        return expected_improvement(mean, std)

    def propose(self, run: Learner) -> None:
        cfg, state, demos = self.config, run.state, run.demos
        centre = demos.params[state.best]
        env = self.population(run)
        # The best's μ on the patients simulated: the stored one on the shown cohort.
        reference = (demos.features[state.best] if env is run.env else
                     demos.featurize(centre[None], env.rollout(centre[None]))[0])
        n = cfg.budget
        if self.variant["search"] == "cma":
            v = self.variant
            search = CMAES(centre, float(v["cma_sigma"] or cfg.sigma0), run.rng,
                           popsize=v["cma_popsize"] or cfg.offspring)
            while search.evaluations < n:
                kids = search.ask()
                search.tell(kids, -self.values(run, env, kids, reference))
            demos.append(search.best[None])
            return
        wide = int(round(cfg.restart_share * n))
        steps = np.repeat([state.sigma, float(cfg.sigma0)], [n - wide, wide])[:, None]
        kids = centre + steps * run.rng.standard_normal((n, N_PARAMS))
        k = int(np.argmax(self.values(run, env, kids, reference)))
        demos.append(kids[k: k + 1])


def diagnostic(config: LearnerConfig, seed: int, proposer: type[Diagnostic] = Diagnostic,
               **variant) -> Learner:
    """A ppl-ei learner whose proposals are ``proposer``'s with the ``variant``."""
    chosen = proposer(config, seed, **variant)
    env = config.simulator(seed)
    features = DiagnosticFeatures(chosen.variant["features"], BinLayout(**config.bins), env)
    return Learner(config, seed, proposer=chosen, featurizer=features)


def one_run(config: LearnerConfig, run: int, calls: int, checkpoints, variant: dict,
            seed: int = 0) -> dict[int, np.ndarray]:
    """The recommended policy's parameters at each checkpoint (expert calls)."""
    learner_seed, expert_seed = run_seeds(seed, run)
    learner = diagnostic(config, learner_seed, **variant)
    judge = make_expert("oracle", np.random.default_rng(expert_seed))
    out = {}
    while learner.n_calls < calls:
        before = learner.n_calls
        learner.tell(judge.answer(learner.ask()))
        if learner.n_calls > before and learner.n_calls in checkpoints:
            out[learner.n_calls] = learner.params(learner.recommended)
    return out


def diagnose(runs: int = 11, calls: int = 60, cohort: int = 16, held_out: int = 1000,
             seed: int = 0, jobs: int = 2, query_mode: str = "archive",
             start_dose: float | None = None, rounds: int | None = None,
             bins: dict | None = None, prior_scale: float = 3.0, **variant) -> dict:
    """Mean held-out score (and worst patient's) of the recommended policies at 20
    calls and at the last, over ``runs`` runs of the diagnostic ``variant``; the first
    policy random, or the constant ``start_dose``; ``rounds`` of 11 offspring per proposal
    (ppl-ei's 400 by default)."""
    for name, value in variant.items():
        if name in CHOICES and value not in CHOICES[name]:
            raise ValueError(f"{name} must be one of {', '.join(CHOICES[name])}, got {value!r}")
    start = None if start_dose is None else constant_dose_params(start_dose).tolist()
    config = LearnerConfig(method="ppl-ei", query_mode=query_mode, cohort={"size": cohort},
                           initial_params=start, rounds=rounds, bins=bins or {},
                           prior_scale=prior_scale)
    checkpoints = sorted({c for c in (20, calls) if c <= calls})
    began = time.perf_counter()
    found = Parallel(n_jobs=jobs)(delayed(one_run)(config, r, calls, checkpoints, variant, seed)
                                  for r in range(runs))
    held = Cohort(held_out_patients(held_out, seed), config.patient.get("horizon", 12))
    report = {**variant, "bins": bins or {}, "prior_scale": prior_scale,
              "start_dose": start_dose, "rounds": config.n_rounds, "runs": runs,
              "cohort": cohort, "held_out": held_out,
              "seconds": round(time.perf_counter() - began, 1)}
    for c in checkpoints:
        traj = held.rollout(np.stack([r[c] for r in found]))
        report[f"mean@{c}"] = round(float(traj.score().mean()), 3)
        report[f"worst@{c}"] = round(float(traj.worst_score().mean()), 3)
    return report


FEATURES = ("visitation", "fine", "visitation+peaks", "peaks", "pessimistic", "strata",
            "soft-peaks", "extremes", "visitation+extremes", "levels")
FINE = BinLayout(tumor_width=0.5, tumor_bins=14, toxicity_width=0.5, toxicity_bins=14)


def peak_histogram(traj, width: float = 0.25, bins: int = 40) -> np.ndarray:
    """The share of the cohort's patients whose peak of max(M, W) falls in each bin."""
    peaks = traj.patient_scores()
    cells = np.clip((peaks / width).astype(np.int64), 0, bins - 1)
    out = np.zeros(peaks.shape[:-1] + (bins,))
    for k in range(peaks.shape[-1]):
        np.add.at(out, (np.arange(len(peaks)), cells[:, k]), 1.0 / peaks.shape[-1])
    return out


def tent(values: np.ndarray, width: float, knots: int) -> tuple[np.ndarray, np.ndarray]:
    """Each value's two nearest knots k·width (k = 0 … knots − 1, the last open-ended)
    and their weights, linear in the value between them: (index, weight), each of shape
    values.shape + (2,)."""
    x = np.clip(values / width, 0.0, knots - 1.0)
    low = np.minimum(np.floor(x).astype(np.int64), knots - 2)
    frac = x - low
    return np.stack([low, low + 1], axis=-1), np.stack([1.0 - frac, frac], axis=-1)


def soft_peaks(traj) -> np.ndarray:
    """Each patient's peak of max(M, W) on a tent basis of knots 0, 0.25, … 10 (a
    piecewise-linear function of the peak is linear in it), averaged over the cohort:
    (policies, 41), the differences of ppl-ei's peak levels (the share above each knot)."""
    levels = peak_features(traj)
    share_above = np.hstack([np.ones((len(levels), 1)), levels, np.zeros((len(levels), 1))])
    return share_above[:, :-1] - share_above[:, 1:]


def extremes(traj, width: float = 0.5, knots: int = 21) -> np.ndarray:
    """Each patient's worst tumor and worst toxicity, max over months of M and of W, on a
    bilinear tent grid (knots × knots), averaged over the cohort: (policies, knots²)."""
    im, wm = tent(traj.tumor.max(axis=-1), width, knots)
    iw, ww = tent(traj.toxicity.max(axis=-1), width, knots)
    index = (im[..., :, None] * knots + iw[..., None, :]).reshape(*im.shape[:2], 4)
    weight = (wm[..., :, None] * ww[..., None, :]).reshape(*im.shape[:2], 4)
    p, n = index.shape[:2]
    rows = np.repeat(np.arange(p), n * 4)
    out = np.zeros((p, knots * knots))
    np.add.at(out, (rows, index.ravel()), weight.ravel() / n)
    return out


def strata(traj, cut: float = 1.0) -> np.ndarray:
    """Each patient's stratum of initial state (policies, n): 2·[M0 ≥ cut] + [W0 ≥ cut]."""
    return 2 * (traj.tumor[..., 0] >= cut) + (traj.toxicity[..., 0] >= cut)


def strata_cells(traj, layout: BinLayout, cut: float = 1.0) -> np.ndarray:
    """Each patient-month's cell (policies, n·H) in the features of its stratum's block."""
    cells = visited_cells(traj, layout)  # patient by patient
    return cells + np.repeat(strata(traj, cut) * layout.n_features, traj.horizon, axis=-1)


def strata_visitation(traj, layout: BinLayout | None = None, cut: float = 1.0) -> np.ndarray:
    """μ per stratum of initial state: the cohort's patient-months in each cell, counted
    apart for the four strata M0 < cut or not × W0 < cut or not (each block sums to its
    stratum's share of the patients, the four to one, so their sum is the cohort's μ)."""
    layout = layout or BinLayout()
    n, h, d = traj.n_patients, traj.horizon, layout.n_features
    index = strata_cells(traj, layout, cut)
    offsets = np.arange(len(index))[:, None] * 4 * d
    counts = np.bincount((index + offsets).ravel(), minlength=len(index) * 4 * d)
    return counts.reshape(len(index), 4 * d) / (n * h)


def _features(traj, kind: str) -> np.ndarray:
    if kind == "strata":
        return strata_visitation(traj)
    if kind == "soft-peaks":
        return soft_peaks(traj)
    if kind == "levels":  # ppl-ei's features="peaks": the share above each level
        return peak_features(traj)
    if kind == "extremes":
        return extremes(traj)
    mu = visitation(traj, FINE if kind == "fine" else BinLayout())
    if kind == "visitation+extremes":
        return np.concatenate([mu / 2, extremes(traj) / 2], axis=1)
    if kind == "peaks":
        return peak_histogram(traj)
    if kind == "visitation+peaks":
        h = traj.horizon
        return np.concatenate([mu * h / (h + 1), peak_histogram(traj) / (h + 1)], axis=1)
    return mu


def representation(kind: str = "visitation", policies: int = 600, cohorts: int = 4,
                   evaluations: int = 20_000, held_out: int = 1000, seed: int = 0,
                   prior_scale: float = 3.0, population: int | None = None) -> dict:
    """Fit the Bayesian ranker on ``policies`` policies exactly ranked on a cohort of 16
    (half random, half from a CMA-ES path of the true score), optimise the fitted utility
    by a CMA-ES, and score the optimum: mean over ``cohorts`` cohorts of its score on the
    16, on ``held_out`` patients, and the true path's end held out."""
    if kind not in FEATURES:
        raise ValueError(f"representation must be one of {', '.join(FEATURES)}, got {kind!r}")
    held = Cohort(held_out_patients(held_out, seed), 12)
    rows = []
    for r in range(cohorts):
        env = LearnerConfig(cohort={"size": 16}).simulator(run_seeds(seed, r)[0])
        rng = np.random.default_rng([SIMULATED_STREAM, seed, r])
        path, search = [], CMAES(rng.standard_normal(N_PARAMS), 1.0, rng)
        while search.evaluations < evaluations:
            xs = search.ask()
            search.tell(xs, env.rollout(xs).score())
            path.append(xs)
        path = np.concatenate(path)
        half = policies // 2
        thetas = np.concatenate([rng.standard_normal((half, N_PARAMS)),
                                 path[rng.choice(len(path), policies - half, replace=False)]])
        traj = env.rollout(thetas)
        score, x = traj.score(), _features(traj, kind)
        order = np.argsort(score)
        extra = rng.choice(len(thetas), (4 * len(thetas), 2))
        extra = extra[score[extra[:, 0]] < score[extra[:, 1]]]
        pairs = np.concatenate([np.stack([order[:-1], order[1:]], axis=1), extra])
        w = BradleyTerryRanker(prior_scale=prior_scale).fit(x, pairs=pairs).coef_.copy()
        if kind == "pessimistic":  # cells no policy visited: the lowest weight seen
            seen = x.sum(axis=0) > 0
            w[~seen] = w[seen].min()
        # J_t's optimum on the 16, or on a larger population of the same distribution.
        sim = env if population is None else Cohort(
            draw_patients(population, DEFAULT_DISTRIBUTION,
                          np.random.default_rng([SIMULATED_STREAM, seed, r, 1])), 12)
        found = CMAES(rng.standard_normal(N_PARAMS), 1.0, rng)
        while found.evaluations < evaluations:
            xs = found.ask()
            found.tell(xs, -(_features(sim.rollout(xs), kind) @ w))
        rows.append((float(env.rollout(found.best).score()),
                     float(held.rollout(found.best).score()),
                     float(held.rollout(path[-1]).score())))
    train, out, best = np.mean(rows, axis=0)
    return {"features": kind, "prior_scale": prior_scale, "population": population,
            "policies": policies,
            "cohorts": cohorts,
            "optimum_on_the_16": round(train, 3), "optimum_held_out": round(out, 3),
            "true_optimum_held_out": round(best, 3)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    for name, choices in CHOICES.items():
        parser.add_argument(f"--{name}", choices=choices, default=choices[0])
    parser.add_argument("--size", type=int, default=64, help="patients of a fixed population")
    parser.add_argument("--start-dose", type=float, help="start from this constant dose")
    parser.add_argument("--rounds", type=int, help="self-training rounds of 11 (default 400)")
    parser.add_argument("--cma-sigma", type=float, help="the CMA-ES's first step (sigma0)")
    parser.add_argument("--cma-popsize", type=int, help="its candidates per generation")
    parser.add_argument("--bins", type=json.loads, default={},
                        help='J_t\'s cells, as a session\'s bins: \'{"dose_bins": 5}\'')
    parser.add_argument("--prior-scale", type=float, default=3.0, help="J_t's prior sd s")
    parser.add_argument("--kappa", type=float, default=1.0,
                        help="the lcb utility's posterior mean − kappa × sd")
    parser.add_argument("--population", type=int,
                        help="--representation: optimise J_t on this many patients")
    parser.add_argument("--representation", choices=FEATURES,
                        help="instead: fit J_t on many ranked policies, then optimise it")
    for name, default in (("runs", 11), ("calls", 60), ("cohort", 16), ("jobs", 2)):
        parser.add_argument(f"--{name}", type=int, default=default)
    args = parser.parse_args(argv)
    if args.representation:
        print(json.dumps(representation(args.representation, prior_scale=args.prior_scale,
                                        population=args.population)))
        return
    print(json.dumps(diagnose(args.runs, args.calls, args.cohort, jobs=args.jobs,
                              start_dose=args.start_dose, rounds=args.rounds, bins=args.bins,
                              prior_scale=args.prior_scale,
                              utility=args.utility, patients=args.patients, size=args.size,
                              search=args.search, cma_sigma=args.cma_sigma,
                              features=args.features, kappa=args.kappa,
                              cma_popsize=args.cma_popsize)))


if __name__ == "__main__":
    main()
