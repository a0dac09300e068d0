"""Batches of emulated runs: seeded, parallel, summarised."""

from dataclasses import replace

import numpy as np
import pytest

from prefpolicy.core.experiment import mean_band, run_batch, run_once, run_seeds, summary_rows
from prefpolicy.core.learner import LearnerConfig

SMALL = LearnerConfig(query_mode="archive", rounds=3, offspring=4)


def test_parallel_batch_equals_serial_batch():
    serial = run_batch(["ppl", "es"], 3, 6, config=SMALL, jobs=1)
    parallel = run_batch(["ppl", "es"], 3, 6, config=SMALL, jobs=2)
    assert [(r.method, r.run) for r in parallel] == [("ppl", 0), ("ppl", 1), ("ppl", 2),
                                                      ("es", 0), ("es", 1), ("es", 2)]
    for a, b in zip(serial, parallel):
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
