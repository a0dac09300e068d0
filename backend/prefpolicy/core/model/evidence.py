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


def stated_pairs(answers: Sequence[Ranking], n: int) -> np.ndarray:
    """Every (better, worse) pair of policies below ``n`` that each answer stated, with
    repetitions, in the answers' order."""
    rows = [strict_pairs(answer) for answer in answers]
    pairs = np.concatenate(rows) if rows else np.empty((0, 2), dtype=np.int64)
    return pairs[(pairs < n).all(axis=1)].reshape(-1, 2)


def recommend(features: np.ndarray, answers: Sequence[Ranking], prior_scale: float,
              seed: int, lapse: float | None = None,
              numerics: Numerics = PORTABLE) -> tuple[int, float]:
    """The policy (a row of ``features``) the answers make most likely the best, and
    the probability that it is the best of the rows, in ``numerics``' arithmetic."""
    lapse = LAPSE if lapse is None else float(lapse)
    n = len(features)
    pairs = stated_pairs(answers, n)
    if n == 1 or len(pairs) == 0:
        return 0, 1.0 / n
    s2 = float(prior_scale) ** 2
    prior = s2 * (numerics.matmul(features, features.T) + ITEM_SCALE ** 2 * np.eye(n))
    mean, cov = _lapse_posterior(prior, pairs, lapse, numerics)
    top = np.argsort(-mean, kind="stable")[:SHORTLIST]
    cov = cov[np.ix_(top, top)]
    rng = np.random.default_rng([EVIDENCE_STREAM, int(seed), len(answers)])
    draws = _draws(rng, mean[top], cov, numerics)
    share = np.bincount(np.argmax(draws, axis=1), minlength=len(top)) / DRAWS
    return int(top[0]), float(share[0])


def _lapse_posterior(prior: np.ndarray, pairs: np.ndarray, lapse: float,
                     numerics: Numerics = PORTABLE, max_iter: int = 100,
                     tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Mode and Laplace covariance of the utilities u ~ N(0, prior) given that each
    pair (i, j) was stated with probability lapse + (1 − 2·lapse)·σ(u_i − u_j).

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

    u = np.zeros(n)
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
