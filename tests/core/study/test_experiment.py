"""Batches of emulated runs: seeded, parallel, summarised."""

from dataclasses import replace

import numpy as np
import pytest

from prefpolicy.core.learn.learner import LearnerConfig
from prefpolicy.core.study.experiment import (
    mean_band,
    method_config,
    outcomes,
    parse_method,
    run_batch,
    run_once,
    run_seeds,
    summary_rows,
)

SMALL = LearnerConfig(query_mode="archive", rounds=3, offspring=4)


def test_parallel_batch_equals_serial_batch():
    serial = run_batch(["ppl", "es"], 3, 6, config=SMALL, jobs=1)
    parallel = run_batch(["ppl", "es"], 3, 6, config=SMALL, jobs=2)
    assert [(r.method, r.run) for r in parallel] == [("ppl", 0), ("ppl", 1), ("ppl", 2),
                                                      ("es", 0), ("es", 1), ("es", 2)]
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a.best_scores, b.best_scores)
        np.testing.assert_array_equal(a.best_params, b.best_params)


def test_runs_share_their_initial_policy_across_methods():
    ppl = run_once(SMALL, 4, 1)
    es = run_once(replace(SMALL, method="es"), 4, 1)
    assert ppl.best_scores[0] == es.best_scores[0]
    assert run_seeds(0, 4) != run_seeds(0, 5)


def test_best_score_never_gets_worse_with_the_oracle():
    res = run_once(SMALL, 0, 12)
    assert len(res.best_scores) == 12
    assert np.all(np.diff(res.best_scores) <= 0)


def test_noisy_expert_runs_are_seeded():
    a = run_once(SMALL, 1, 8, expert={"kind": "mistake", "epsilon": 0.3})
    b = run_once(SMALL, 1, 8, expert={"kind": "mistake", "epsilon": 0.3})
    np.testing.assert_array_equal(a.best_scores, b.best_scores)


def test_summary_has_checkpoints_and_one_sided_tests():
    results = run_batch(["ppl", "es"], 4, 6, config=SMALL)
    rows = summary_rows(results, checkpoints=(5, 10))
    assert [r["calls"] for r in rows] == [5, 6]
    assert set(rows[0]) == {"calls", "ppl", "es", "p(ppl<es)"}
    assert 0 <= rows[0]["p(ppl<es)"] <= 1


def test_mean_band_contains_the_mean():
    values = np.random.default_rng(0).normal(size=(41, 5))
    mean, low, high = mean_band(values)
    assert np.all(low < mean) and np.all(mean < high)
    assert mean == pytest.approx(values.mean(axis=0))


def test_calls_must_be_positive():
    with pytest.raises(ValueError, match="calls"):
        run_once(SMALL, 0, 0)


def test_a_method_spec_carries_settings_of_its_own():
    assert parse_method("ppl-parametric:gamma=5e5") == ("ppl-parametric", {"gamma": 5e5})
    assert parse_method("ppl-ei:prior_scale=1:rounds=100") == \
        ("ppl-ei", {"prior_scale": 1, "rounds": 100})
    config = method_config(SMALL, "ppl-ei:restart_share=0.25")
    assert (config.method, config.restart_share, config.rounds) == ("ppl-ei", 0.25, 3)
    with pytest.raises(ValueError, match="unknown method"):
        parse_method("ppl-magic")
    with pytest.raises(ValueError, match="name=value"):
        parse_method("ppl:C")
    with pytest.raises(ValueError, match="unknown learner setting"):
        method_config(SMALL, "ppl:colour=3")


def test_variants_of_one_method_run_side_by_side_under_their_labels():
    results = run_batch(["ppl-parametric", "ppl-parametric:gamma=5e5"], 2, 5, config=SMALL)
    assert [r.method for r in results] == ["ppl-parametric"] * 2 + ["ppl-parametric:gamma=5e5"] * 2
    rows = summary_rows(results)
    assert "p(ppl-parametric<ppl-parametric:gamma=5e5)" in rows[0]


def test_ppl_ei_is_the_reference_of_the_tests_when_it_ran():
    results = run_batch(["ppl", "ppl-ei", "es"], 3, 5, config=SMALL)
    assert set(summary_rows(results)[0]) == {"calls", "ppl", "ppl-ei", "es", "p(ppl-ei<ppl)",
                                             "p(ppl-ei<es)"}
    done = outcomes(results)
    assert done["ppl-ei"]["runs"] == 3 and 0 <= done["ppl-ei"]["cured"] <= 3
    assert done["ppl"]["clicks"] == 1 + 2 + 3 + 4  # archive mode: n clicks placing policy n + 1
