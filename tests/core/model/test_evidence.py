"""Treatments practically the same, the recommendation from every answer, and the
chance that answering on finds a better treatment."""

import numpy as np
import pytest

from prefpolicy.core.answers.experts import OracleExpert, make_expert
from prefpolicy.core.answers.sameness import TOLERANCE, practically_same
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.core.learn.learner import Learner
from prefpolicy.core.model import evidence
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.core.sim.cohort import Cohort
from prefpolicy.service.session_settings import NEW_SESSION_SETTINGS

FAST = {"rounds": 3, "offspring": 5}
NEW = NEW_SESSION_SETTINGS["ppl-ei"]


def _constant(env, doses):
    return env.rollout_doses(np.tile(np.asarray(doses, dtype=float)[:, None], env.horizon))


def test_treatments_are_practically_the_same_only_within_the_tolerance():
    env = CancerTreatment()
    traj = _constant(env, [0.5, 0.5, 0.5005, 0.6])
    same = practically_same(traj, traj, TOLERANCE)
    assert same[0, 1] and same[0, 2] and same[2, 0]  # the same dose, and a hair's difference
    assert not same[0, 3] and not same[3, 0]  # a visibly different course
    scores = traj.score()
    assert abs(scores[0] - scores[2]) <= TOLERANCE < abs(scores[0] - scores[3])
    assert not practically_same(traj, traj, 0.0)[0, 2]  # no tolerance: only identical ones


def test_survival_counts_where_the_peaks_agree():
    # Two treatments with the same peaks but survival curves apart by more than the tolerance.
    env = CancerTreatment()
    a = _constant(env, [0.5])
    b = _constant(env, [0.5])
    b.survival[..., 6:] = np.clip(b.survival[..., 6:] - 0.05, 0, 1)
    assert practically_same(a, a)[0, 0]
    assert not practically_same(a, b)[0, 0]


def test_a_cohort_is_compared_on_its_mean_figures():
    cohort = Cohort([{"tumor0": 1.0}, {"tumor0": 1.6}], horizon=12)
    traj = _constant(cohort, [0.5, 0.5, 0.8])
    same = practically_same(traj, traj)
    assert same.shape == (3, 3) and same[0, 1] and not same[0, 2]


def test_no_candidate_is_practically_the_same_as_a_treatment_shown_before():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **NEW, rounds=20),
                      seed=0)
    oracle = OracleExpert()
    while learner.n_calls < 30:
        query = learner.ask()
        if query.step == 0:
            earlier = learner.treatments(range(query.candidate))
            same = practically_same(learner.treatments([query.candidate]), earlier, TOLERANCE)
            assert not same.any(), f"candidate {query.candidate} repeats a treatment shown"
        learner.tell(oracle.answer(query))


def test_without_a_tolerance_a_repeated_treatment_may_be_proposed():
    # The same run without the setting proposes near copies of treatments shown (4 of
    # 30 here): the check above is not vacuous.
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", placement="confirm",
                                    rounds=20), seed=0)
    oracle = OracleExpert()
    repeats = 0
    while learner.n_calls < 30:
        query = learner.ask()
        if query.step == 0:
            earlier = learner.treatments(range(query.candidate))
            repeats += practically_same(learner.treatments([query.candidate]), earlier).any()
        learner.tell(oracle.answer(query))
    assert repeats > 0


def test_a_ranking_never_shows_two_treatments_that_are_practically_the_same():
    config = LearnerConfig(method="ppl-ei", query_mode="ranking", **NEW, **FAST)
    learner = Learner(config, seed=2)
    oracle = OracleExpert()
    for _ in range(15):
        query = learner.ask()
        shown = learner.treatments(query.policies)
        same = practically_same(shown, shown, config.tolerance)
        np.fill_diagonal(same, False)
        assert not same.any(), query.policies
        learner.tell(oracle.answer(query))


def test_the_recommendation_weighs_every_answer_not_the_last_one_won():
    features = np.eye(3)
    # 1 beat 0 and 2 and 2 beat 0; then one answer put 0 above 1: the winner's rule
    # crowns 0, all the answers together say 1.
    answers = [((1,), (0,)), ((1,), (2,)), ((2,), (0,)), ((0,), (1,))]
    pid, probability = evidence.recommend(features, answers, prior_scale=3.0, seed=0)
    assert pid == 1
    assert 1 / 3 < probability < 1
    assert evidence.recommend(features, answers, 3.0, seed=0) == (pid, probability)
    assert evidence.recommend(features[:1], [], 3.0, seed=0) == (0, 1.0)


def test_the_evidence_changes_the_recommendation_only_not_the_search():
    # The same answers give the same queries with and without the setting: the
    # learner's draws and its best are untouched.
    def run(recommend):
        config = LearnerConfig(method="ppl-ei", query_mode="pair", placement="confirm",
                               recommend=recommend, **FAST)
        learner = Learner(config, seed=11)
        expert = make_expert({"kind": "mistake", "epsilon": 0.3}, np.random.default_rng(1))
        shown, recommended = [], []
        while learner.n_calls < 15:
            query = learner.ask()
            shown.append(query.policies)
            learner.tell(expert.answer(query))
            recommended.append(learner.recommendation())
        return shown, recommended

    shown_w, rec_w = run("winner")
    shown_e, rec_e = run("evidence")
    assert shown_w == shown_e
    assert all(p is None for _, p in rec_w)
    assert all(0 < p <= 1 for _, p in rec_e)


def test_a_restored_learner_gives_the_same_recommendation_and_chance():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **NEW, **FAST), seed=4)
    oracle = OracleExpert()
    while learner.n_calls < 8:
        learner.tell(oracle.answer(learner.ask()))
    params = [learner.params(p).tolist() for p in range(len(learner.demos.params))]
    restored = Learner.from_state(learner.compact_state(), params=params,
                                  answers=learner.answers)
    assert restored.recommendation() == learner.recommendation()
    assert restored.improvement_chance() == learner.improvement_chance()
    whole = Learner.from_state(learner.state_dict())
    assert whole.improvement_chance() == learner.improvement_chance()


def test_the_chance_of_a_better_treatment_falls_as_the_search_converges():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **NEW), seed=0)
    oracle = OracleExpert()
    chances = []
    while learner.n_comparisons < 40:
        query = learner.ask()
        if query.step == 0:
            chances.append(learner.improvement_chance())
        learner.tell(oracle.answer(query))
    assert all(0 <= c <= 1 for c in chances)
    assert np.mean(chances[-5:]) < np.mean(chances[:5])
    assert evidence.stop_chance(0.0) == 0.0 and evidence.stop_chance(1.0) == 1.0
    assert evidence.stop_chance(0.01) == pytest.approx(1 - 0.99 ** evidence.FEW)


def test_a_stop_needs_a_low_chance_and_a_sure_recommendation():
    assert evidence.can_stop(0.01, 0.9) and evidence.can_stop(0.01, None)
    assert not evidence.can_stop(0.01, evidence.STOP_SURE - 0.01)
    assert not evidence.can_stop(evidence.STOP_BELOW, 0.99)


def test_other_methods_have_no_chance_and_recommend_their_best():
    learner = Learner(LearnerConfig(method="ppl", query_mode="pair", **FAST), seed=0)
    assert learner.improvement_chance() is None
    assert learner.recommendation() == (learner.best, None)


@pytest.mark.parametrize("settings, message", [
    ({"tolerance": -0.01}, "tolerance must be a number in [0, 0.5]"),
    ({"tolerance": 0.6}, "tolerance must be a number in [0, 0.5]"),
    ({"tolerance": 0.02, "method": "ppl"}, "tolerance=0.02 needs ppl-ei"),
    ({"recommend": "evidence", "method": "es"}, "recommend=evidence needs ppl-ei"),
])
def test_bad_settings_are_refused_with_a_message_that_names_them(settings, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        LearnerConfig(**{"method": "ppl-ei", **settings})


def test_a_config_stored_before_the_settings_reads_as_before():
    stored = LearnerConfig(method="ppl-ei").to_dict()
    del stored["tolerance"]
    config = LearnerConfig.from_dict(stored)
    assert config.tolerance is None and config.recommend == "winner"


def test_a_ranking_of_the_top_skips_one_practically_the_same_as_one_chosen():
    from prefpolicy.core.answers import queries

    placement = queries.start(9, [0, 1, 2, 3, 4])
    alike = {(2, 0), (0, 2)}
    shown = queries.shown("ranking", placement, 4, "top", lambda a, b: (a, b) in alike)
    assert shown == (9, 0, 1, 3)
    assert queries.shown("ranking", placement, 4, "top") == (9, 0, 1, 2)


def test_an_expert_whose_answers_run_against_the_others_is_read_as_likelier_to_err():
    # Five policies in a line, 0 best: "a" and "b" state the true order again and again,
    # "c" states every pair the other way round half the time.
    features = np.eye(5)
    truth = [((i,), (j,)) for i in range(5) for j in range(i + 1, 5)]
    answers, experts = [], []
    for k, pair in enumerate(truth * 3):
        for name in ("a", "b"):
            answers.append(pair)
            experts.append(name)
        answers.append(pair if k % 2 else (pair[1], pair[0]))
        experts.append("c")
    found = evidence.assess(features, answers, 3.0, seed=0, experts=experts,
                            reliability="estimated")
    lapse = {r.expert: r.lapse for r in found.experts}
    assert [r.expert for r in found.experts] == ["a", "b", "c"]
    assert lapse["c"] > 0.3 > 0.1 > lapse["a"] and lapse["b"] < 0.1
    assert found.policy == 0
    low, high = found.experts[2].interval()
    assert low < lapse["c"] < high
    assert {r.answers for r in found.experts} == {30}


def test_a_fixed_reliability_weighs_every_expert_alike_and_changes_nothing():
    features = np.eye(3)
    answers = [((1,), (0,)), ((1,), (2,)), ((2,), (0,)), ((0,), (1,))]
    found = evidence.assess(features, answers, 3.0, seed=0, experts=["a", "b", "a", "b"])
    assert (found.policy, found.probability) == evidence.recommend(features, answers, 3.0, 0)
    assert [r.lapse for r in found.experts] == [evidence.LAPSE] * 2
    with pytest.raises(ValueError, match="2 experts named for 4 answers"):
        evidence.assess(features, answers, 3.0, seed=0, experts=["a", "b"])
    with pytest.raises(ValueError, match="reliability must be one of"):
        evidence.assess(features, answers, 3.0, seed=0, reliability="guess")


def test_the_experts_reliability_needs_the_recommendation_from_evidence():
    with pytest.raises(ValueError, match="needs recommend=evidence"):
        LearnerConfig(method="ppl-ei", reliability="estimated")
    LearnerConfig(method="ppl-ei", reliability="estimated", recommend="evidence")
