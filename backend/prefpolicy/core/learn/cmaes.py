"""A small CMA-ES (Hansen 2016, "The CMA Evolution Strategy: A Tutorial"), seeded.

(μ/μ_w, λ)-CMA-ES with cumulative step-size adaptation and rank-one plus rank-μ
covariance updates, minimising. Every draw comes from the ``numpy.random.Generator``
it is given, so a search is a pure function of its start and its generator. Bounds,
when given, are kept by evaluating the candidates clipped into them (the
distribution itself is not clipped).

Usage::

    search = CMAES(x0, sigma=0.3, rng=np.random.default_rng(0), bounds=(0.0, 1.0))
    for _ in range(generations):
        xs = search.ask()
        search.tell(xs, objective(search.feasible(xs)))
    best, value = search.best, search.best_value
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..numerics.arithmetic import PORTABLE, Numerics


class CMAES:
    """Minimise a function of ``len(x0)`` variables from ``x0`` with step ``sigma``.

    Parameters
    ----------
    x0 : array of shape (n,)
    sigma : float
        The initial step size, > 0.
    rng : numpy.random.Generator
    popsize : int, optional
        λ, the candidates per generation; default 4 + ⌊3 ln n⌋.
    bounds : (low, high), optional
        Box the candidates are evaluated in (see :meth:`feasible`).
    numerics : Numerics, default PORTABLE
        The arithmetic of the search (:mod:`~prefpolicy.core.numerics.arithmetic`).
    """

    def __init__(self, x0: np.ndarray | Sequence[float], sigma: float, rng: np.random.Generator,
                 popsize: int | None = None, bounds: tuple[float, float] | None = None,
                 numerics: Numerics = PORTABLE) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng must be a numpy.random.Generator")
        if not sigma > 0:
            raise ValueError(f"sigma must be > 0, got {sigma!r}")
        self.mean = np.array(x0, dtype=float)
        n = self.n = self.mean.size
        self.sigma = float(sigma)
        self.rng = rng
        self.bounds = bounds
        self.numerics = num = numerics
        self.popsize = lam = int(popsize or 4 + math.floor(3 * math.log(n)))
        mu = lam // 2
        w = num.scalar_log(mu + 0.5) - num.log(np.arange(1, mu + 1, dtype=float))
        self.weights = w / w.sum()
        self.mueff = 1.0 / np.sum(self.weights ** 2)
        mueff = self.mueff
        self.cc = (4 + mueff / n) / (n + 4 + 2 * mueff / n)
        self.cs = (mueff + 2) / (n + mueff + 5)
        self.c1 = 2 / (num.scalar_power(n + 1.3, 2) + mueff)
        self.cmu = min(1 - self.c1,
                       2 * (mueff - 2 + 1 / mueff) / (num.scalar_power(n + 2.0, 2) + mueff))
        self.damps = 1 + 2 * max(0.0, math.sqrt((mueff - 1) / (n + 1)) - 1) + self.cs
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.pc = np.zeros(n)
        self.ps = np.zeros(n)
        self.C = np.eye(n)
        self._B = np.eye(n)
        self._D = np.ones(n)
        self._z: np.ndarray | None = None
        self.generation = 0
        self.evaluations = 0
        self.best: np.ndarray = self.feasible(self.mean)
        self.best_value = math.inf

    def feasible(self, xs: np.ndarray) -> np.ndarray:
        """The candidates as evaluated: clipped into the bounds, if any."""
        return xs if self.bounds is None else np.clip(xs, *self.bounds)

    def ask(self) -> np.ndarray:
        """λ candidates, shape (λ, n)."""
        self._z = self.rng.standard_normal((self.popsize, self.n))
        # (σ·(z·D)) @ Bᵀ, as Python reads σ * (z * D) @ Bᵀ.
        step = self.numerics.matmul(self.sigma * (self._z * self._D), self._B.T)
        return np.asarray(self.mean + step)

    def tell(self, xs: np.ndarray, values: np.ndarray | Sequence[float]) -> None:
        """The values (lower is better) of the candidates :meth:`ask` gave last."""
        values = np.asarray(values, dtype=float)
        if self._z is None or len(values) != self.popsize:
            raise ValueError("tell takes the values of the last ask's candidates")
        n, mu, num = self.n, len(self.weights), self.numerics
        order = np.argsort(values, kind="stable")
        self.evaluations += self.popsize
        if values[order[0]] < self.best_value:
            self.best_value = float(values[order[0]])
            self.best = self.feasible(xs[order[0]]).copy()
        old = self.mean
        steps = (xs[order[:mu]] - old) / self.sigma
        self.mean = old + num.matmul(self.sigma * self.weights, steps)
        y = num.matmul(self.weights, steps)
        inv_sqrt = num.matmul(num.matmul(self._B, np.diag(1 / self._D)), self._B.T)
        self.ps = (1 - self.cs) * self.ps + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * (
            num.matmul(inv_sqrt, y))
        self.generation += 1
        norm = num.norm(self.ps) / math.sqrt(
            1 - num.scalar_power(1 - self.cs, 2 * self.generation))
        hsig = norm / self.chi_n < 1.4 + 2 / (n + 1)
        self.pc = (1 - self.cc) * self.pc + hsig * math.sqrt(
            self.cc * (2 - self.cc) * self.mueff) * y
        rank_mu = num.matmul(steps.T * self.weights, steps)
        self.C = ((1 - self.c1 - self.cmu) * self.C
                  + self.c1 * (np.outer(self.pc, self.pc)
                               + (1 - hsig) * self.cc * (2 - self.cc) * self.C)
                  + self.cmu * rank_mu)
        self.sigma *= num.scalar_exp((self.cs / self.damps) * (norm / self.chi_n - 1))
        self.C = (self.C + self.C.T) / 2
        eig, self._B = num.eigh(self.C)
        self._D = np.sqrt(np.maximum(eig, 1e-20))
        self._z = None
