"""The stop advice's diagnostic: where each run stops and what stopping there lost."""

import pytest

from prefpolicy.bench import stopping
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.core.study.experiment import run_once
from prefpolicy.service.session_settings import NEW_SESSION_SETTINGS

CONFIG = LearnerConfig.from_dict({**NEW_SESSION_SETTINGS["ppl-ei"], "method": "ppl-ei",
                                  "query_mode": "pair", "rounds": 8})


def test_a_stop_at_the_first_candidate_loses_what_the_next_calls_gain():
    # A threshold above every chance stops at once; the regret is then the run's own
    # improvement over the next 3 expert calls, as the experiment records it.
    (found,) = stopping.one_run(CONFIG, 0, "oracle", clicks=10, more=3,
                                thresholds=(1.01,), sure=0.0).values()
    scores = run_once(CONFIG, 0, 4, "oracle").best_scores
    assert found["clicks"] == 0
    assert found["regret"] == pytest.approx(scores[0] - scores[3])


def test_the_table_has_a_row_per_threshold():
    rows = stopping.measure(rounds=8, runs=2, clicks=12, more=2, jobs=1)
    assert [r["threshold"] for r in rows] == list(stopping.THRESHOLDS)
    for row in rows:
        assert 0 <= row["stopped"] <= row["runs"] == 2 and row["rounds"] == 8
        if row["stopped"]:
            assert row["clicks_median"] < 12 and row["regret_max"] >= row["regret_mean"]


def test_a_stop_that_must_be_sure_waits_for_a_sure_recommendation():
    # No recommendation is more than certain: with sure above 1, no run stops.
    (found,) = stopping.one_run(CONFIG, 0, "oracle", clicks=10, more=3,
                                thresholds=(1.01,), sure=1.01).values()
    assert found is None
