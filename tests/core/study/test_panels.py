"""Emulated panels over many runs: the figures of prefpolicy reproduce --panel."""

import numpy as np

from prefpolicy.core.learn.learner import LearnerConfig
from prefpolicy.core.study.panels import Variant, panel_summary, run_panel, run_panels

CONFIG = LearnerConfig(method="ppl-ei", query_mode="pair", recommend="evidence",
                       reliability="estimated", rounds=3, offspring=5)
EPS = (0.0, 0.2, 0.4)


def test_a_batch_gives_each_variant_its_curve_and_each_member_its_estimate():
    variants = {"panel": Variant(CONFIG), "expert-2 alone": Variant(CONFIG, (1,))}
    results = run_panels(variants, runs=2, clicks=12, epsilons=EPS, seed=3)
    assert [(r.label, r.run) for r in results] == [
        ("panel", 0), ("panel", 1), ("expert-2 alone", 0), ("expert-2 alone", 1)]
    panel = panel_summary(results, "panel", checkpoints=(5, 10, 30))
    assert set(panel["clicks"]) == {"5", "10", "12"}  # 30 lies beyond the budget: the last
    assert panel["runs"] == 2
    assert {name: r["true"] for name, r in panel["reliability"].items()} == {
        "expert-1": 0.0, "expert-2": 0.2, "expert-3": 0.4}
    assert all(0 <= r["estimated_mean"] < 0.5 for r in panel["reliability"].values())
    assert panel["ranked_correctly"] in (0.0, 0.5, 1.0)
    alone = panel_summary(results, "expert-2 alone")
    assert list(alone["reliability"]) == ["expert-2"] and alone["ranked_correctly"] is None
    for r in results:
        assert len(r.click_scores) == 13 and np.all(np.isfinite(r.click_scores))
        assert sum(r.answers.values()) >= 1


def test_a_member_alone_meets_the_draws_it_meets_on_the_panel():
    # Run 0 with expert-1 (exact) alone is the oracle's run: the same as a panel of one.
    alone = run_panel(Variant(CONFIG, (0,)), 0, 8, EPS, seed=1)
    one = run_panel(Variant(CONFIG), 0, 8, EPS[:1], seed=1)
    assert alone.click_scores.tolist() == one.click_scores.tolist()
    assert alone.answers == one.answers == {"expert-1": alone.answers["expert-1"]}


def test_with_overlap_the_next_member_gives_second_opinions_within_the_clicks():
    shared = run_panel(Variant(CONFIG, overlap=1.0), 0, 12, EPS, seed=2)
    alone = run_panel(Variant(CONFIG, overlap=0.0), 0, 12, EPS, seed=2)
    assert len(shared.click_scores) == len(alone.click_scores) == 13
    # Every query answered twice: half the clicks go to second opinions.
    assert shared.seconds == 6 and alone.seconds == 0
    assert sum(shared.answers.values()) == sum(alone.answers.values()) == 12
