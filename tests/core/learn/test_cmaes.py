"""The CMA-ES the anchors and searches use: it minimises, is seeded, keeps its bounds."""

import numpy as np
import pytest

from prefpolicy.core.learn.cmaes import CMAES


def _minimise(f, x0, sigma, generations, seed=0, **kw):
    search = CMAES(x0, sigma, np.random.default_rng(seed), **kw)
    for _ in range(generations):
        xs = search.ask()
        search.tell(xs, f(search.feasible(xs)))
    return search


def rosenbrock(x):
    return (100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2).sum(axis=1)


def test_it_finds_the_minimum_of_an_ill_conditioned_valley():
    search = _minimise(rosenbrock, np.zeros(6), 0.5, 1500)
    assert search.best_value < 1e-8
    assert search.best == pytest.approx(np.ones(6), abs=1e-4)
    scaled = _minimise(lambda x: (10.0 ** np.arange(8) * x ** 2).sum(axis=1), np.ones(8), 1.0, 600)
    assert scaled.best_value < 1e-10  # axes 10⁷ apart in scale: the covariance adapts


def test_the_same_generator_gives_the_same_search():
    a, b = (_minimise(rosenbrock, np.zeros(4), 0.3, 50, seed=3) for _ in range(2))
    assert np.array_equal(a.best, b.best) and a.best_value == b.best_value
    assert _minimise(rosenbrock, np.zeros(4), 0.3, 50, seed=4).best_value != a.best_value


def test_candidates_are_evaluated_within_the_bounds():
    seen = []

    def f(x):
        seen.append(x)
        return ((x - 2.0) ** 2).sum(axis=1)  # the minimum lies outside [0, 1]

    search = _minimise(f, np.full(3, 0.5), 0.5, 100, bounds=(0.0, 1.0))
    every = np.concatenate(seen)
    assert every.min() >= 0.0 and every.max() <= 1.0
    assert search.best == pytest.approx(np.ones(3))
    assert search.evaluations == 100 * search.popsize


def test_tell_takes_the_values_of_the_last_ask_only():
    search = CMAES(np.zeros(3), 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="last ask"):
        search.tell(np.zeros((search.popsize, 3)), np.zeros(search.popsize))
    xs = search.ask()
    with pytest.raises(ValueError, match="last ask"):
        search.tell(xs, np.zeros(search.popsize - 1))
    with pytest.raises(ValueError, match="sigma"):
        CMAES(np.zeros(3), 0.0, np.random.default_rng(0))
