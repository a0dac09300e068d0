"""The recommendation from everything the expert answered, and how sure it is.

The search of ``ppl-ei`` moves on from the last comparison won: a candidate
that beats the best becomes the centre of the next proposals, and the first
treatment the next one is compared with.  That is what makes it fast, and
what makes one wrong click costly: the treatment it crowned is recommended
until a later answer dethrones it, and an expert who errs now and then
crowns worse treatments ever more often as the better ones get rare.

The recommendation of ``recommend="evidence"`` weighs every answer instead.
The utilities u of the policies shown have the prior of
:mod:`~prefpolicy.core.model.bayes`, u_i = ⟨w, μ_i⟩ with w ~ N(0, s²·I), plus a
term of each policy's own, e_i ~ N(0, (ITEM_SCALE·s)²): the answers about a
policy then weigh more than how alike its visits are to others' (with the
features alone, an exact expert's winner was often not recommended).  Each
comparison an answer stated counts, as often as it was stated (not the
transitive closure of the answers, which turns one wrong click into many
constraints, nor with contradictions left out: a contradiction is two
answers, both evidence), with the likelihood of an expert who errs one
time in ten whatever the difference (:data:`LAPSE`):

    P(i stated above j) = LAPSE + (1 − 2·LAPSE)·σ(u_i − u_j),

so that one wrong answer about two very different treatments is read as a
slip, not as evidence that outweighs the others.  The recommendation is the
policy of the highest utility at the posterior's mode, and its
probability of being the best of those shown is estimated by drawing the
utilities from the Laplace posterior, with a generator of its own seeded by
the run's seed and the number of answers: the same answers give the same
figure, and the learner's own draws are never touched.

When to stop (:func:`stop_chance`): the candidate on show is the one of
thousands simulated that the posterior expects to improve most on the best.
p, the posterior probability that it is better, is the search's own estimate
of its chance; the chance that one of the next :data:`FEW` proposals is
better is read as 1 − (1 − p)^FEW, as if each were as promising as this one
(the search proposes the most promising first, so this errs on the side of
going on).  Below :data:`STOP_BELOW`, and with a recommendation at least
:data:`STOP_SURE` likely the best of those shown, the clinician is told they can stop.
Every candidate differs visibly from every treatment shown (the session's
tolerance), so a better one is a difference the clinician can see.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from ..answers.preferences import Ranking, strict_pairs
from ..numerics.arithmetic import PORTABLE, Numerics
from .bayes import backtrack, laplacian

# The utility of policy i is ⟨w, μ_i⟩ + e_i, e_i ~ N(0, (ITEM_SCALE·s)²): a term of its
# own beside the features', so that the answers about a policy weigh more than how
# alike its visits are to others' (a linear utility alone recommended, with an exact
# expert, other than the winner of every comparison: docs/clicks.md).
ITEM_SCALE = 0.2
# The share of answers the model of the recommendation expects to be mistaken, whatever
# the difference (docs/clicks.md: with 0.1, an expert erring one time in ten got a better
# recommendation the more they answered, with the exact one within 0.003 of the logistic).
LAPSE = 0.1
# Seeds the draws of the probability of being best, with the run's seed and the answers.
EVIDENCE_STREAM = 0xE71D
# The probability of being best is drawn for the policies of the highest posterior mean
# (the others' share is below what DRAWS can tell), this many times.
SHORTLIST = 8
DRAWS = 4000
# "You can stop" once the chance that the next FEW proposals find a better treatment
# is below STOP_BELOW (docs/clicks.md: how often that stops too early, measured).
FEW = 5
STOP_BELOW = 0.05
# ... and only once the recommendation is at least this likely the best of those shown
# (docs/clicks.md: with an expert who errs, the chance alone once stopped on a treatment
# that the erring answers had crowned, 1.4 worse than the best found).
STOP_SURE = 0.5
# How an expert's lapse is found (reliability="estimated"): the mode of its prior is LAPSE,
# worth one comparison (20 runs of a panel erring 0.05, 0.2, 0.35: with four, the
# estimates 0.06, 0.11, 0.19; with one, 0.04, 0.12, 0.25 and the same scores);
# EM stops once no lapse moves by EM_TOL, or after
# EM_ROUNDS; a lapse never reaches one half (answers no better than a coin's).
LAPSE_PRIOR_ANSWERS = 1.0
LAPSE_PRIOR = (1.0 + LAPSE * LAPSE_PRIOR_ANSWERS, 1.0 + (1.0 - LAPSE) * LAPSE_PRIOR_ANSWERS)
EM_TOL = 1e-4
EM_ROUNDS = 50
MAX_LAPSE = 0.45
RELIABILITIES = ("fixed", "estimated")


@dataclass(frozen=True)
class Reliability:
    """How often one expert's stated comparisons are read as mistakes.

    Attributes
    ----------
    expert : str or None
        Who answered (None: an answer of no named expert).
    answers, comparisons : int
        Their answers, and the comparisons those stated among the policies weighed.
    mistaken : float
        The expected number of those comparisons that were lapses, each judged by what the
        other answers say of it (:func:`support`).
    lapse : float
        The share of their comparisons the model takes to be mistaken: estimated (the mode
        of its Beta posterior), or :data:`LAPSE` for all with ``reliability="fixed"``.
    """

    expert: str | None
    answers: int
    comparisons: int
    mistaken: float
    lapse: float

    def interval(self, level: float = 0.9) -> tuple[float, float]:
        """The central ``level`` interval of the lapse's Beta posterior."""
        from scipy.stats import beta

        a = LAPSE_PRIOR[0] + self.mistaken
        b = LAPSE_PRIOR[1] + self.comparisons - self.mistaken
        low, high = beta.ppf([(1.0 - level) / 2.0, (1.0 + level) / 2.0], a, b)
        return float(low), float(high)


@dataclass(frozen=True)
class Assessment:
    """What every answer says: the recommendation, the probability that it is the best of
    the policies weighed, and each expert's reliability, in order of first answer."""

    policy: int
    probability: float
    experts: tuple[Reliability, ...]
    #: Every comparison stated (better, worse), the index of its expert in ``experts``,
    #: and the probability that the other answers give it (see :func:`support`).
    pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), dtype=np.int64),
                              compare=False)
    owner: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64),
                              compare=False)
    support: np.ndarray = field(default_factory=lambda: np.empty(0), compare=False)


def stated_pairs(answers: Sequence[Ranking], n: int) -> np.ndarray:
    """Every (better, worse) pair of policies below ``n`` that each answer stated, with
    repetitions, in the answers' order."""
    return stated_by(answers, None, n)[0]


def stated_by(answers: Sequence[Ranking], experts: Sequence[str | None] | None, n: int
              ) -> tuple[np.ndarray, np.ndarray, list[str | None], np.ndarray]:
    """:func:`stated_pairs` with who stated each: the pairs, the index of each pair's
    expert among the experts (in order of first answer), those experts, and how many
    answers each gave.  ``experts`` names each answer's expert (None: no one named)."""
    given: list[str | None] = [None] * len(answers) if experts is None else list(experts)
    if len(given) != len(answers):
        raise ValueError(f"{len(given)} experts named for {len(answers)} answers")
    index: dict[str | None, int] = {}
    for name in given:
        index.setdefault(name, len(index))
    who = np.array([index[name] for name in given], dtype=np.int64)
    rows = [strict_pairs(answer) for answer in answers]
    pairs = np.concatenate(rows) if rows else np.empty((0, 2), dtype=np.int64)
    owner = np.repeat(who, [len(row) for row in rows])
    inside = (pairs < n).all(axis=1)
    return (pairs[inside].reshape(-1, 2), owner[inside], list(index),
            np.bincount(who, minlength=len(index)))


def recommend(features: np.ndarray, answers: Sequence[Ranking], prior_scale: float,
              seed: int, lapse: float | None = None,
              numerics: Numerics = PORTABLE) -> tuple[int, float]:
    """The policy (a row of ``features``) the answers make most likely the best, and
    the probability that it is the best of the rows, in ``numerics``' arithmetic."""
    found = assess(features, answers, prior_scale, seed, lapse=lapse, numerics=numerics)
    return found.policy, found.probability


def assess(features: np.ndarray, answers: Sequence[Ranking], prior_scale: float,
           seed: int, *, experts: Sequence[str | None] | None = None,
           reliability: str = "fixed", lapse: float | None = None,
           numerics: Numerics = PORTABLE) -> Assessment:
    """:func:`recommend` with who gave each answer (``experts``, None: no one named) and
    each expert's reliability: ``fixed``, a lapse of ``lapse`` (:data:`LAPSE`) for all,
    or ``estimated`` per expert (see the module docstring)."""
    if reliability not in RELIABILITIES:
        raise ValueError(f"reliability must be one of {', '.join(RELIABILITIES)}, "
                         f"got {reliability!r}")
    lapse = LAPSE if lapse is None else float(lapse)
    n = len(features)
    pairs, owner, names, answered = stated_by(answers, experts, n)
    stated = np.bincount(owner, minlength=len(names))
    if n == 1 or len(pairs) == 0:
        return Assessment(0, 1.0 / n, tuple(
            Reliability(name, int(answered[k]), int(stated[k]), 0.0, lapse)
            for k, name in enumerate(names)))
    s2 = float(prior_scale) ** 2
    prior = s2 * (numerics.matmul(features, features.T) + ITEM_SCALE ** 2 * np.eye(n))
    if reliability == "fixed":
        lapses = np.full(len(names), lapse)
        mean, cov = _lapse_posterior(prior, pairs, lapse, numerics)
    else:
        lapses, mean, cov = _panel_posterior(prior, pairs, owner, len(names), lapse, numerics)
    held = support(mean, cov, pairs, lapses[owner], numerics)
    mistaken = _mistaken(held, owner, lapses, len(names))
    top = np.argsort(-mean, kind="stable")[:SHORTLIST]
    cov = cov[np.ix_(top, top)]
    rng = np.random.default_rng([EVIDENCE_STREAM, int(seed), len(answers)])
    draws = _draws(rng, mean[top], cov, numerics)
    share = np.bincount(np.argmax(draws, axis=1), minlength=len(top)) / DRAWS
    return Assessment(int(top[0]), float(share[0]), tuple(
        Reliability(name, int(answered[k]), int(stated[k]), float(mistaken[k]),
                    float(lapses[k])) for k, name in enumerate(names)), pairs, owner, held)


def support(u: np.ndarray, cov: np.ndarray, pairs: np.ndarray, lapse: np.ndarray,
            numerics: Numerics = PORTABLE) -> np.ndarray:
    """For each stated comparison (i ≻ j), the probability that the other answers give it.

    The posterior of its margin u_i − u_j with its own answer taken out (the Laplace
    cavity: the margin's precision less the answer's Fisher weight, its mean less the
    pull of the answer's gradient), and p = P(i ≻ j) under it (the probit
    approximation); ``lapse``: each comparison's.  ½ where the others say nothing of it.
    (Judged at the posterior with the answer in it, every answer would look right: its
    own weight pulled the margin its way.)
    """
    i, j = pairs[:, 0], pairs[:, 1]
    keep = 1.0 - 2.0 * lapse
    sig = numerics.expit(u[i] - u[j])
    slope = keep * sig * (1.0 - sig)
    stated = lapse + keep * sig
    pull, weight = slope / stated, slope * slope / (stated * (1.0 - stated))
    var = np.maximum(cov[i, i] + cov[j, j] - 2.0 * cov[i, j], 1e-12)
    precision = np.maximum(1.0 / var - weight, 1e-12)
    cavity_var = 1.0 / precision
    cavity_mean = (u[i] - u[j]) - cavity_var * pull
    return cast(np.ndarray,
                numerics.expit(cavity_mean / np.sqrt(1.0 + (np.pi / 8.0) * cavity_var)))


def _mistaken(held: np.ndarray, owner: np.ndarray, lapses: np.ndarray, k: int) -> np.ndarray:
    """Per expert, the expected number of their stated comparisons that were lapses: each
    judged by what the other answers say of it (``held``, :func:`support`),
    ε·(1 − p) / (ε·(1 − p) + (1 − ε)·p).  A comparison the others say nothing of (p = ½)
    counts as ε, leaving the estimate where it is; only agreement and disagreement with
    the others move it."""
    eps = lapses[owner]
    wrong = eps * (1.0 - held)
    return np.bincount(owner, wrong / (wrong + (1.0 - eps) * held), minlength=k)


def _panel_posterior(prior: np.ndarray, pairs: np.ndarray, owner: np.ndarray, k: int,
                     lapse: float, numerics: Numerics
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The experts' lapses and the utilities' mode and Laplace covariance, by EM (the
    module docstring), each expert starting from ``lapse``."""
    a, b = LAPSE_PRIOR
    stated = np.bincount(owner, minlength=k).astype(float)
    lapses = np.full(k, lapse)
    u = None
    for _ in range(EM_ROUNDS):
        u, cov = _lapse_posterior(prior, pairs, lapses[owner], numerics, start=u)
        mistaken = _mistaken(support(u, cov, pairs, lapses[owner], numerics), owner, lapses, k)
        new = np.minimum((a - 1.0 + mistaken) / (a + b - 2.0 + stated), MAX_LAPSE)
        moved = float(np.max(np.abs(new - lapses)))
        lapses = new
        if moved < EM_TOL:
            break
    u, cov = _lapse_posterior(prior, pairs, lapses[owner], numerics, start=u)
    return lapses, u, cov


def _lapse_posterior(prior: np.ndarray, pairs: np.ndarray, lapse: float | np.ndarray,
                     numerics: Numerics = PORTABLE, max_iter: int = 100,
                     tol: float = 1e-10, start: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Mode and Laplace covariance of the utilities u ~ N(0, prior) given that each
    pair (i, j) was stated with probability lapse + (1 − 2·lapse)·σ(u_i − u_j)
    (``lapse``: one for all pairs, or one each), from ``start`` (zeros).

    Fisher scoring (the expected Hessian, positive definite where the exact one of a
    lapse likelihood need not be) with backtracking; lapse = 0 is the logistic model.
    """
    n = len(prior)
    i, j = pairs[:, 0], pairs[:, 1]
    mm = numerics.matmul
    precision = numerics.inv(prior)
    keep = 1.0 - 2.0 * lapse

    def stated(u: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, lapse + keep * numerics.expit(u[i] - u[j]))

    def objective(u: np.ndarray) -> float:
        return cast(float, mm(mm(0.5 * u, precision), u) - numerics.log(stated(u)).sum())

    def weights(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sig = numerics.expit(u[i] - u[j])
        slope = keep * sig * (1.0 - sig)
        p = lapse + keep * sig
        return slope / p, slope * slope / (p * (1.0 - p))

    u = np.zeros(n) if start is None else start
    value = objective(u)
    for _ in range(max_iter):
        g, w = weights(u)
        grad = mm(precision, u) - (np.bincount(i, g, n) - np.bincount(j, g, n))
        hess = precision + laplacian(pairs, w, n)
        step = numerics.solve(hess, grad)
        decrement = float(mm(grad, step))
        if decrement < tol:
            break
        u, value = backtrack(objective, u, value, step, decrement)
    _, w = weights(u)
    cov = numerics.inv(precision + laplacian(pairs, w, n))
    return u, 0.5 * (cov + cov.T)


def _draws(rng: np.random.Generator, mean: np.ndarray, cov: np.ndarray,
           numerics: Numerics) -> np.ndarray:
    """DRAWS utilities ~ N(mean, cov): numpy's ``multivariate_normal`` natively (its
    Cholesky factor, else its eigendecomposition's), else the same draws of N(0, I)
    times the factor of ``numerics``' Cholesky (else of its eigendecomposition)."""
    if not numerics.portable:
        return rng.multivariate_normal(mean, cov, size=DRAWS,
                                       method="cholesky" if _positive_definite(cov) else "eigh")
    z = rng.standard_normal((DRAWS, len(mean)))
    try:
        factor = numerics.cholesky(cov)
    except np.linalg.LinAlgError:
        w, vectors = numerics.eigh(cov)
        factor = vectors * np.sqrt(np.maximum(w, 0.0))
    return cast(np.ndarray, mean + numerics.matmul(z, factor.T))


def _positive_definite(cov: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return False
    return True


def stop_chance(p_better: float, few: int = FEW) -> float:
    """The chance that one of the next ``few`` proposals is better than the best, from
    ``p_better``, the posterior probability that the one on show is."""
    return float(1.0 - (1.0 - p_better) ** few)


def can_stop(chance: float, confidence: float | None, below: float = STOP_BELOW,
             sure: float = STOP_SURE) -> bool:
    """Whether the clinician may be told they can stop: the :func:`stop_chance` below
    ``below`` and the recommendation's probability of being the best (None: a session
    that has no such figure) at least ``sure``."""
    return chance < below and (confidence is None or confidence >= sure)
