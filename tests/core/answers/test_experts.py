"""Emulated experts answer every query mode, seeded."""

import numpy as np
import pytest

from prefpolicy.core import CancerTreatment
from prefpolicy.core.answers.experts import (
    EqualExpert,
    MistakeExpert,
    MyopicExpert,
    OracleExpert,
    SkipExpert,
    StochasticExpert,
    make_expert,
)
from prefpolicy.core.answers.queries import Query


def query_with_scores(scores):
    """A query whose policies' trajectories have exactly these scores."""
    env = CancerTreatment(tumor0=0.0, horizon=1, a1=0.0, b1=0.0)
    trajs = []
    for s in scores:
        traj = CancerTreatment(tumor0=s, horizon=1, a1=0.0, b1=0.0, b2=0.0, d2=0.0, a2=0.0)
        trajs.append(traj.rollout_doses([0.0]))
    assert [float(t.score()) for t in trajs] == pytest.approx(scores)
    del env
    ids = tuple(range(10, 10 + len(scores)))
    return Query(index=0, kind="archive", candidate=ids[0], policies=ids, trajectories=tuple(trajs))


def test_oracle_orders_by_score_and_ties_equal_scores():
    q = query_with_scores([3.0, 1.5, 2.0, 1.5])
    assert OracleExpert().answer(q) == ((11, 13), (12,), (10,))


def test_equal_ties_scores_closer_than_delta():
    q = query_with_scores([1.0, 1.5, 3.0, 3.5])
    assert EqualExpert(0.6).answer(q) == ((10, 11), (12, 13))
    assert EqualExpert(0.5).answer(q) == ((10,), (11,), (12,), (13,))  # 0.5 apart: not < δ


def test_mistake_flips_a_pair_with_probability_epsilon():
    q = query_with_scores([1.0, 2.0])
    rng = np.random.default_rng(0)
    flips = np.mean([MistakeExpert(0.3, rng=rng).answer(q)[0] == (11,) for _ in range(2000)])
    assert flips == pytest.approx(0.3, abs=0.04)
    assert MistakeExpert(0.0, rng=rng).answer(q) == OracleExpert().answer(q)


def test_stochastic_is_bradley_terry_on_pairs():
    q = query_with_scores([1.0, 1.2])
    rng = np.random.default_rng(1)
    wins = np.mean([StochasticExpert(5.0, rng=rng).answer(q)[0] == (10,) for _ in range(4000)])
    assert wins == pytest.approx(1 / (1 + np.exp(-5.0 * 0.2)), abs=0.03)
    sharp = StochasticExpert(1e6, rng=rng).answer(query_with_scores([3.0, 1.0, 2.0]))
    assert sharp == ((11,), (12,), (10,))


def test_noisy_experts_are_seeded():
    q = query_with_scores([1.0, 1.1, 1.2, 1.3, 1.4])
    for kind in ({"kind": "stochastic", "beta": 2.0}, {"kind": "mistake", "epsilon": 0.4}):
        a = [make_expert(kind, np.random.default_rng(7)).answer(q) for _ in range(3)]
        assert a[0] == a[1] == a[2]


def test_every_answer_orders_exactly_the_shown_policies():
    q = query_with_scores([2.0, 1.0, 3.0, 1.5])
    for spec in ("oracle", {"kind": "equal", "delta": 0.6}, {"kind": "stochastic"},
                 {"kind": "mistake", "epsilon": 0.5}, "myopic", {"kind": "skip", "threshold": 0}):
        answer = make_expert(spec, np.random.default_rng(0)).answer(q)
        assert sorted(p for level in answer for p in level) == list(q.policies)


@pytest.mark.parametrize("spec, message", [
    ({"kind": "psychic"}, "unknown expert"),
    ({"kind": "oracle", "beta": 1}, "no parameter"),
    ({"kind": "mistake", "epsilon": 1.5}, "epsilon"),
    ({"kind": "stochastic", "beta": -1}, "beta"),
    ({"kind": "myopic", "gamma": 0}, "gamma"),
    ({"kind": "myopic", "gamma": 1.5}, "gamma"),
    ({"kind": "skip", "threshold": float("inf")}, "threshold"),
])
def test_bad_expert_specs_are_refused(spec, message):
    with pytest.raises(ValueError, match=message):
        make_expert(spec, np.random.default_rng(0))


def test_expert_spec_fills_the_default_parameter():
    from prefpolicy.core.answers.experts import expert_spec

    assert expert_spec({"kind": "mistake"}) == {"kind": "mistake", "epsilon": 0.1}
    assert expert_spec("stochastic") == {"kind": "stochastic", "beta": 10.0}
    assert expert_spec({"kind": "equal", "delta": 0.3}) == {"kind": "equal", "delta": 0.3}
    assert expert_spec(None) == {"kind": "oracle"}


def _schedule_query(*schedules):
    """A query of open-loop treatments (doses per month) on the default patient."""
    env = CancerTreatment(horizon=6)
    trajs = tuple(env.rollout_doses(d) for d in schedules)
    return Query(index=0, kind="pair", candidate=0, policies=tuple(range(len(trajs))),
                 trajectories=trajs), trajs


def test_myopic_weighs_the_last_months_more():
    # Full doses for three months: a toxicity peak of 2.19 early, nothing left at the
    # end.  A steady 0.4: a peak of 2.08 at the end.  The oracle prefers the steady
    # dose; a myopic expert (γ = 0.5) discounts the early peak and prefers the first.
    q, _ = _schedule_query([1, 1, 1, 0, 0, 0], [0.4] * 6)
    assert OracleExpert().answer(q) == ((1,), (0,))
    assert MyopicExpert(0.5).answer(q) == ((0,), (1,))
    assert MyopicExpert(1.0).answer(q) == OracleExpert().answer(q)


def test_skip_declines_only_when_every_policy_is_bad():
    q = query_with_scores([3.5, 4.0, 5.0])
    assert SkipExpert(3.0).answer(q) == ((10, 11, 12),)  # one level: no preference at all
    q = query_with_scores([3.5, 2.5, 5.0])
    assert SkipExpert(3.0).answer(q) == OracleExpert().answer(q)


def _cohort_query(*peaks):
    """A query of cohort treatments whose patients' scores are exactly ``peaks``."""
    from prefpolicy.core.sim.cancer import Trajectory

    trajs = []
    for row in peaks:
        tumor = np.repeat(np.asarray(row, dtype=float)[:, None], 2, axis=1)  # H = 1
        zeros = np.zeros_like(tumor)
        trajs.append(Trajectory(tumor, zeros, zeros[:, :1], np.ones_like(tumor), cohort=True))
    ids = tuple(range(len(trajs)))
    return Query(index=0, kind="archive", candidate=0, policies=ids, trajectories=tuple(trajs))


# Three treatments of six patients each: A helps most but fails one patient badly, B is
# even, C is best on average with two patients doing badly.
A, B, C = [1, 1, 1, 1, 1, 5], [2] * 6, [0.5] * 4 + [3.2] * 2


def test_a_cohort_is_judged_by_the_criterion_chosen():
    q = _cohort_query(A, B, C)
    tail = [float(t.tail_score()) for t in q.trajectories]
    assert tail == pytest.approx([3.0, 2.0, 3.2])  # the worst ⌈0.2·6⌉ = 2 patients' mean
    orders = {c: make_expert({"kind": "oracle", "criterion": c}, None).answer(q)
              for c in ("mean", "worst", "cvar20")}
    assert orders == {"mean": ((2,), (0,), (1,)), "worst": ((1,), (2,), (0,)),
                      "cvar20": ((1,), (0,), (2,))}
    assert make_expert("oracle", None).answer(q) == orders["mean"]  # the default
    for spec in ({"kind": "mistake", "epsilon": 0.0}, {"kind": "equal", "delta": 0.0},
                 {"kind": "stochastic", "beta": 1e6}, {"kind": "skip", "threshold": 100}):
        answer = make_expert({**spec, "criterion": "worst"}, np.random.default_rng(0)).answer(q)
        assert answer == orders["worst"], spec


def test_one_patient_scores_the_same_by_every_criterion():
    traj = CancerTreatment().rollout_doses(np.full(12, 0.4))
    assert {float(traj.criterion_score(c)) for c in ("mean", "worst", "cvar20")} == \
        {float(traj.score())}


@pytest.mark.parametrize("spec, message", [
    ({"kind": "oracle", "criterion": "median"}, "unknown criterion 'median'; choose from mean, "
                                                 "worst, cvar20"),
    ({"kind": "myopic", "criterion": "worst"}, "takes no criterion"),
])
def test_a_bad_criterion_is_refused_by_name(spec, message):
    with pytest.raises(ValueError, match=message):
        make_expert(spec, np.random.default_rng(0))
