"""The compiled rollout against the numpy simulator: the same bits, whatever the batch."""

import os
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest

from prefpolicy.core.answers.sameness import figures, peak_figures, peaks_close, practically_same
from prefpolicy.core.learn.learner import Learner, LearnerConfig
from prefpolicy.core.model.bayes import BradleyTerryRanker, expected_improvement
from prefpolicy.core.sim import compiled
from prefpolicy.core.sim.cancer import CancerTreatment, ModelParams
from prefpolicy.core.sim.cohort import DEFAULT_DISTRIBUTION, Cohort, draw_patients
from prefpolicy.core.sim.features import BinLayout, visitation, visited_cells

EVERY_SETTING = {name: (0.0, 2.0) for name in ("tumor0", "toxicity0")}
EVERY_SETTING.update({"a1": (0.0, 0.3), "a2": (0.0, 0.4), "b1": (0.5, 2.0), "b2": (0.5, 2.0),
                      "d1": (0.2, 0.8), "d2": (0.2, 0.8), "mu0": (-5.0, -3.0),
                      "mu1": (0.5, 1.5), "mu2": (0.5, 1.5)})


def _same(a, b) -> bool:
    return np.array_equal(a, b, equal_nan=True)


def _policies(rng, count, scale=1.5):
    """Policies of several scales: gentle ones, and ones that saturate every unit."""
    theta = rng.standard_normal((count, 41)) * scale
    theta[::3] *= 6.0
    return theta


def _simulators(rng):
    yield CancerTreatment()
    yield CancerTreatment(tumor0=0.4, toxicity0=1.7, horizon=7, a2=0.3, b2=0.9)
    yield Cohort(draw_patients(1, DEFAULT_DISTRIBUTION, rng))
    yield Cohort(draw_patients(16, DEFAULT_DISTRIBUTION, rng))
    yield Cohort(draw_patients(5, EVERY_SETTING, rng), horizon=20)
    yield Cohort(draw_patients(64, DEFAULT_DISTRIBUTION, rng), horizon=3)


LAYOUTS = (BinLayout(), BinLayout(tumor_width=0.3, tumor_bins=9, toxicity_width=0.7,
                                  toxicity_bins=4, dose_bins=7))


@pytest.mark.parametrize("count", [1, 11, 700, 5000])
def test_the_trajectories_are_the_numpy_simulators_bit_for_bit(count):
    rng = np.random.default_rng(count)
    for env in _simulators(rng):
        theta = _policies(rng, count)
        ref, got = env.rollout_numpy(theta), env.rollout(theta)
        assert got.cohort == ref.cohort and got.tumor.shape == ref.tumor.shape
        for name in ("tumor", "toxicity", "dose", "survival"):
            assert _same(getattr(got, name), getattr(ref, name)), (env, name)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_cells_and_peaks_without_the_trajectories(layout):
    rng = np.random.default_rng(7)
    for env in _simulators(rng):
        theta = _policies(rng, 900)
        ref = env.rollout_numpy(theta)
        run = compiled.rollout(env, theta, path=False, cells=layout, peaks=True)
        assert run.tumor is None
        assert _same(run.cells.reshape(-1), visited_cells(ref, layout).reshape(-1))
        assert _same(run.peaks[:, 0], ref.tumor.max(axis=-1).reshape(-1))
        assert _same(run.peaks[:, 1], ref.toxicity.max(axis=-1).reshape(-1))
        tumor, toxicity = peak_figures(run.peaks, env.cohort_size or 1, ref.cohort)
        assert _same(tumor, figures(ref)[0]) and _same(toxicity, figures(ref)[1])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_diverging_patient_diverges_the_same_way():
    # inf and NaN states (the service refuses such a patient; the core simulates it).
    env = Cohort([{"tumor0": 1.0, "a2": 1e300, "b1": 1e300}, {"a1": -1e308, "b2": 1e308}],
                 horizon=12)
    theta = _policies(np.random.default_rng(3), 200)
    ref, got = env.rollout_numpy(theta), env.rollout(theta)
    assert not np.isfinite(ref.tumor).all()
    for name in ("tumor", "toxicity", "dose", "survival"):
        assert _same(getattr(got, name), getattr(ref, name))
    run = compiled.rollout(env, theta, path=False, cells=BinLayout())
    assert _same(run.cells.reshape(-1), visited_cells(ref).reshape(-1))


def test_one_policy_no_policy_and_a_cohorts_visitation():
    env = Cohort(draw_patients(6, DEFAULT_DISTRIBUTION, np.random.default_rng(1)))
    theta = _policies(np.random.default_rng(2), 40)
    one, ref = env.rollout(theta[3]), env.rollout_numpy(theta[3])
    assert one.tumor.shape == ref.tumor.shape == (6, 13)
    assert _same(one.dose, ref.dose) and _same(one.survival, ref.survival)
    assert env.rollout(theta[:0]).tumor.shape == (0, 6, 13)
    patient = CancerTreatment()
    assert _same(patient.rollout(theta[5]).tumor, patient.rollout_numpy(theta[5]).tumor)
    assert _same(visitation(env.rollout(theta)), visitation(env.rollout_numpy(theta)))


@pytest.mark.parametrize("patients, policies, fast", [(16, 2000, False), (1, 4400, True)])
def test_threads_do_not_change_a_bit(patients, policies, fast):
    # A cohort's rollout, and one patient's 4,400 offspring (shared since they are many).
    env = Cohort(draw_patients(patients, DEFAULT_DISTRIBUTION, np.random.default_rng(4)))
    theta = _policies(np.random.default_rng(5), policies)
    before = compiled.THREADS
    try:
        compiled.set_threads(1)
        alone = compiled.rollout(env, theta, cells=BinLayout(), peaks=True, fast=fast)
        compiled.set_threads(2)
        shared = compiled.rollout(env, theta, cells=BinLayout(), peaks=True, fast=fast)
    finally:
        compiled.set_threads(before)
    for name in ("tumor", "toxicity", "dose", "cells", "peaks"):
        assert _same(getattr(alone, name), getattr(shared, name))


@pytest.mark.parametrize("patients", [1, 16])
def test_the_expected_improvements_sums_are_the_numpy_loops(patients):
    rng = np.random.default_rng(patients)
    env = CancerTreatment() if patients == 1 else Cohort(
        draw_patients(patients, DEFAULT_DISTRIBUTION, rng))
    shown = visitation(env.rollout_numpy(_policies(rng, 25)))
    pairs = np.array([(i, i + 1) for i in range(24)] + [(0, 7), (3, 20)])
    model = BradleyTerryRanker().fit(shown, pairs=pairs)
    theta = _policies(rng, 3000)
    cells = visited_cells(env.rollout_numpy(theta))
    reference = shown[4]
    expected = model.visit_difference_moments(cells, reference)
    run = compiled.rollout(env, theta, path=False, cells=BinLayout())
    sums = compiled.visit_sums(run.cells, patients, model.coef_, model.basis_, reference)
    got = model.visit_moments(sums, cells.shape[1], reference)
    assert _same(got[0], expected[0]) and _same(got[1], expected[1])
    # The compiled moments (portable numerics) are the numpy form's bits, on one thread
    # and on two.
    numpy_form = model._visit_moments_numpy(sums, cells.shape[1], reference)
    before = compiled.THREADS
    try:
        for threads in (1, 2):
            compiled.set_threads(threads)
            got = model.visit_moments(sums, cells.shape[1], reference)
            assert _same(got[0], numpy_form[0]) and _same(got[1], numpy_form[1])
    finally:
        compiled.set_threads(before)


@pytest.mark.parametrize("cohort", [{}, {"size": 16}])
def test_the_proposal_step_values_every_offspring_as_from_the_numpy_trajectories(cohort):
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="archive", cohort=cohort,
                                    tolerance=0.05), seed=3)
    for _ in range(6):
        ids = learner.ask().policies
        learner.tell([[pid] for pid in sorted(ids, key=lambda i: learner.trajectory(i).score())])
    kids = learner.params(learner.best) + 0.05 * np.random.default_rng(0).standard_normal(
        (800, 41))
    kids[::4] = learner.params(learner.best)  # practically the same as the best
    traj = learner.env.rollout_numpy(kids)
    posterior = learner.utility_model.posterior_
    mean, std = posterior.visit_difference_moments(visited_cells(traj, learner.layout),
                                                   learner.demos.features[learner.best])
    same = practically_same(traj, learner.treatments(range(learner.n_calls)), 0.05).any(axis=1)
    assert same.any() and not same.all()
    value = learner.proposer.score(learner, kids)
    assert np.isneginf(value[same]).all()
    assert _same(value[~same], expected_improvement(mean, std)[~same])


def test_close_to_any_is_the_matrixs_any():
    rng = np.random.default_rng(8)
    peaks = rng.uniform(0, 2, (2, 5000)).round(2)  # ties at the tolerance's edge
    known = rng.uniform(0, 2, (2, 12)).round(2)
    peaks[0, ::97], known[1, 3] = np.nan, np.inf
    for tol in (0.0, 0.05, 0.3):
        want = peaks_close(tuple(peaks), tuple(known), tol).any(axis=1)
        assert np.array_equal(compiled.close_to_any(tuple(peaks), tuple(known), tol), want)
        assert want.any() or tol == 0.0


def test_every_coefficient_reaches_the_kernel():
    env = CancerTreatment(**{name: value * 1.1 for name, value in asdict(ModelParams()).items()})
    coef = env.coefficients()
    assert coef.shape == (8, 1) and coef[2, 0] == pytest.approx(0.11)


def test_compiled_once_then_read_from_the_cache(tmp_path):
    # What make run, make test and the image do after the install: the second process
    # loads every pass from the cache on disk and writes nothing.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    command = [sys.executable, "-c", "from prefpolicy.core.sim.compiled import main; main()"]
    first = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    assert first.stdout.startswith("the compiled rollout is ready")
    written = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*.nbc")}
    assert len(written) >= 6
    subprocess.run(command, env=env, capture_output=True, check=True)
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*.nbc")} == written
