"""What a clinician pays, in clicks: the pair placement that stops at the best, and the
recommendation's true score counted per click as well as per expert call."""

import numpy as np
import pytest

from prefpolicy.core.answers.experts import OracleExpert, make_expert
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.core.learn.learner import Learner
from prefpolicy.core.study.experiment import run_batch, run_once, run_seeds, summary_rows

FAST = {"rounds": 3, "offspring": 5}


def test_a_candidate_that_loses_to_the_best_is_placed_with_one_click():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", placement="best",
                                    **FAST), seed=3)
    oracle = OracleExpert()
    for _ in range(12):
        calls, clicks = learner.n_calls, learner.n_comparisons
        query = learner.ask()
        assert query.step == 0 and query.policies[1] == learner.best
        learner.tell(oracle.answer(query))
        # Every answer places its candidate and proposes the next: one click a call.
        assert (learner.n_calls, learner.n_comparisons) == (calls + 1, clicks + 1)


def test_binary_placement_goes_on_comparing_a_loser():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **FAST), seed=3)
    oracle = OracleExpert()
    while learner.n_calls < 12:
        learner.tell(oracle.answer(learner.ask()))
    assert learner.config.placement == "binary"
    assert learner.n_comparisons > learner.n_calls - 1  # some losers took more clicks


def test_a_config_stored_before_the_setting_reads_as_binary_placement():
    stored = LearnerConfig(method="ppl-ei").to_dict()
    del stored["placement"]
    assert LearnerConfig.from_dict(stored).placement == "binary"
    with pytest.raises(ValueError, match="placement must be one of binary, best, confirm"):
        LearnerConfig(placement="sometimes")


@pytest.mark.parametrize("mode, placement", [("pair", "binary"), ("ranking", "binary"),
                                             ("pair", "best")])
def test_the_score_per_click_is_the_last_answers_recommendation(mode, placement):
    config = LearnerConfig(method="ppl-ei", query_mode=mode, placement=placement, **FAST)
    run = run_once(config, 0, 60, "oracle", seed=1, clicks=15)
    assert run.n_comparisons >= 15 and len(run.click_scores) == run.n_comparisons + 1
    # Replayed answer by answer: the score after the answer that took click c is the
    # recommendation's at c, and unchanged until the next answer's last click.
    learner_seed, expert_seed = run_seeds(1, 0)
    learner = Learner(config, seed=learner_seed)
    judge = make_expert("oracle", np.random.default_rng(expert_seed))
    expected = [learner.trajectory(learner.best).score()]
    while learner.n_comparisons < 15:
        learner.tell(judge.answer(learner.ask()))
        score = learner.trajectory(learner.best).score()
        expected += [expected[-1]] * (learner.n_comparisons - len(expected)) + [score]
    assert np.array_equal(run.click_scores, np.asarray(expected, dtype=float))
    assert np.array_equal(run.click_scores[[0, -1]], run.best_scores[[0, -1]])


def test_summary_rows_per_click_stop_at_the_clicks_every_run_reached():
    config = LearnerConfig(query_mode="ranking", **FAST)  # 3 clicks per answer
    results = run_batch(["ppl-ei", "ppl"], runs=3, calls=60, config=config, clicks=11)
    rows = summary_rows(results, per="click")
    assert [row["clicks"] for row in rows] == [5, 10, 12]
    by_run = {(r.method, r.run): r for r in results}
    assert rows[1]["ppl"] == pytest.approx(np.mean(
        [by_run["ppl", k].click_scores[10] for k in range(3)]))
    assert "p(ppl-ei<ppl)" in rows[0]


def test_a_winner_is_confirmed_against_the_runner_up_and_a_loser_placed_at_once():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", placement="confirm",
                                    recommend="posterior", **FAST), seed=5)
    oracle = OracleExpert()
    seen = {"won": 0, "lost": 0}
    for _ in range(30):
        query = learner.ask()
        assert query.step == 0 and query.policies[1] == learner.best
        order = learner.archive()
        answer = oracle.answer(query)
        learner.tell(answer)
        won = answer[0] == [query.candidate] or answer[0] == (query.candidate,)
        if won and len(order) > 1:
            seen["won"] += 1
            again = learner.ask()  # the same candidate, against the runner-up
            assert (again.candidate, again.step) == (query.candidate, 1)
            assert again.policies[1] == order[1]
            learner.tell(oracle.answer(again))
        else:
            seen["lost"] += 1
        assert learner.ask().step == 0  # placed: the next candidate is proposed
    assert seen["won"] and seen["lost"]


def test_the_posterior_recommendation_is_the_highest_posterior_mean():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", recommend="posterior",
                                    **FAST), seed=2)
    judge = make_expert({"kind": "mistake", "epsilon": 0.3}, np.random.default_rng(0))
    moved = 0
    while learner.n_calls < 15:
        before = learner.best
        learner.tell(judge.answer(learner.ask()))
        if learner.ask().step == 0:  # a placement ended: J_t was refitted
            archive = range(learner.n_calls)
            values = learner.utility(list(archive))
            assert values[learner.best] == values.max()
            moved += learner.best != before
    assert moved
    with pytest.raises(ValueError, match="recommend=posterior needs ppl-ei"):
        LearnerConfig(method="ppl", recommend="posterior")


def test_a_ranking_of_the_top_shows_the_next_best_not_the_worst():
    spread = Learner(LearnerConfig(method="ppl-ei", query_mode="ranking", **FAST), seed=4)
    top = Learner(LearnerConfig(method="ppl-ei", query_mode="ranking",
                                ranking_members="top", **FAST), seed=4)
    oracle = OracleExpert()
    worst_every_time = True
    for _ in range(10):
        order = top.archive()
        query = top.ask()
        assert query.policies == (query.candidate, *order[:3])
        spread_query = spread.ask()
        worst_every_time &= spread.archive()[-1] in spread_query.policies
        top.tell(oracle.answer(query))
        spread.tell(oracle.answer(spread_query))
    assert worst_every_time  # what "spread" does, and "top" does not
    with pytest.raises(ValueError, match="ranking_members must be one of spread, top"):
        LearnerConfig(ranking_members="worst")
