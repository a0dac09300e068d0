"""What a clinician pays, in clicks: the pair placement that stops at the best, and the
recommendation's true score counted per click as well as per expert call."""

import numpy as np
import pytest

from prefpolicy.core.config import LearnerConfig
from prefpolicy.core.experiment import run_batch, run_once, run_seeds, summary_rows
from prefpolicy.core.experts import OracleExpert, make_expert
from prefpolicy.core.learner import Learner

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
    with pytest.raises(ValueError, match="placement must be one of binary, best"):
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
