import numpy as np
from scipy.optimize import minimize_scalar

from prefpolicy.core.model.ranking import pairs as ranking_pairs
from prefpolicy.core.model.ranking import start as ranking_start
from prefpolicy.core.model.ranking.estimators import _coordinates, pairs_from_levels
from prefpolicy.core.model.ranking.rows import distinct_pairs
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.core.sim.features import BinLayout, visitation
from prefpolicy.core.sim.policy import random_params


def squared_hinge_objective(v, m, b):
    return 0.5 * v @ v + b @ np.maximum(1.0 - m, 0.0) ** 2


def test_the_line_search_finds_the_minimum_along_the_direction():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, r = 300, 8
        D = rng.normal(size=(n, r))
        b = rng.uniform(1.0, 100.0, n)
        v, p = rng.normal(size=r) * 0.1, rng.normal(size=r)
        m, q = D @ v, D @ p
        if v @ p - 2.0 * (b * np.maximum(1.0 - m, 0.0)) @ q >= 0.0:
            p, q = -p, -q  # a descent direction, as Newton's is
        step = ranking_start._line_search(v, p, m, q, b)
        best = minimize_scalar(lambda t: squared_hinge_objective(v + t * p, m + t * q, b),
                               bounds=(0.0, ranking_start.LONGEST), method="bounded",
                               options={"xatol": 1e-12})
        assert squared_hinge_objective(v + step * p, m + step * q, b) <= best.fun * (1 + 1e-12)


def test_revision_4s_line_search_finds_the_same_working_set_in_fewer_systems(monkeypatch):
    traj = CancerTreatment().rollout(random_params(np.random.default_rng(4), 250))
    X = visitation(traj, BinLayout())
    distinct, local, weight = distinct_pairs(X, pairs_from_levels(-traj.score()))
    Z, _ = _coordinates(distinct, 4)
    systems = []
    gram = ranking_pairs.PairDifferences.gram

    def counted(self, *args):
        systems.append(1)
        return gram(self, *args)

    monkeypatch.setattr(ranking_pairs.PairDifferences, "gram", counted)
    found = {}
    for revision in (3, 4):
        systems.clear()
        pairs = ranking_pairs.PairDifferences(Z, local, 1000.0 * weight, revision)
        found[revision] = ranking_start.squared_hinge(pairs, 0.5, max_iter=12), len(systems)
    assert np.array_equal(found[3][0], found[4][0])
    assert found[4][1] < found[3][1]
    # By default revision 4 stops after START_SYSTEMS, with the pairs below 1.5 then.
    systems.clear()
    early = ranking_start.squared_hinge(ranking_pairs.PairDifferences(Z, local, 1000.0 * weight, 4),
                                        0.5)
    assert len(systems) == ranking_start.START_SYSTEMS < found[4][1]
    assert early.sum() > found[4][0].sum()
