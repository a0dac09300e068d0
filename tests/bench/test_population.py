"""The cohort diagnostics: the unchanged variant is ppl-ei itself, the others change only
their one part."""

import numpy as np
import pytest

from prefpolicy.bench.population import Diagnostic, diagnose, diagnostic
from prefpolicy.core.answers.experts import make_expert
from prefpolicy.core.learn.learner import Learner, LearnerConfig

CONFIG = LearnerConfig(method="ppl-ei", query_mode="archive", cohort={"size": 4}, rounds=3)


def _taught(learner, calls=4):
    judge = make_expert("oracle", None)
    while learner.n_calls < calls:
        learner.tell(judge.answer(learner.ask()))
    return learner


def test_the_unchanged_diagnostic_is_ppl_ei_bit_for_bit():
    ours, theirs = _taught(diagnostic(CONFIG, 5)), _taught(Learner(CONFIG, 5))
    assert all(np.array_equal(ours.params(p), theirs.params(p)) for p in range(ours.n_calls))


class Watched(Diagnostic):
    """A diagnostic that keeps the offspring it weighed last, and their values."""

    def values(self, run, env, kids, reference):
        values = super().values(run, env, kids, reference)
        self.weighed = (kids, values)
        return values


def test_a_perfect_utility_proposes_the_offspring_best_on_the_true_score():
    learner = _taught(diagnostic(CONFIG, 5, Watched, utility="true"), calls=3)
    kids, values = learner.proposer.weighed
    assert np.array_equal(values, -learner.env.rollout(kids).score())
    assert np.array_equal(learner.params(learner.ask().candidate), kids[np.argmax(values)])
    learned = _taught(diagnostic(CONFIG, 5, Watched), calls=3)
    assert np.all(learned.proposer.weighed[1] >= 0)  # J_t's expected improvement instead


def test_fresh_patients_are_new_for_every_proposal_and_a_fixed_population_is_kept():
    fresh = diagnostic(CONFIG, 5, patients="fresh")
    first = fresh.proposer.population(fresh).config()
    fresh.state.n_archive += 1
    assert fresh.proposer.population(fresh).config() != first and len(first) == 4
    fixed = diagnostic(CONFIG, 5, patients="fixed", size=9)
    again = fixed.proposer.population(fixed).config()
    fixed.state.n_archive += 1
    assert fixed.proposer.population(fixed).config() == again and len(again) == 9
    assert all(0 <= p["tumor0"] <= 2 and 0 <= p["toxicity0"] <= 2 for p in again)


def test_a_cma_search_of_the_same_budget_proposes_a_policy():
    learner = _taught(diagnostic(CONFIG, 5, search="cma"), calls=3)
    assert learner.n_calls == 3 and np.all(np.isfinite(learner.params(2)))


def test_diagnose_refuses_an_unknown_variant():
    with pytest.raises(ValueError, match="search must be one of sample, cma"):
        diagnose(runs=1, calls=2, search="grid")


def test_the_representation_diagnostic_fits_and_climbs_a_utility():
    from prefpolicy.bench.population import peak_histogram, representation
    from prefpolicy.core.sim.cohort import Cohort, draw_patients

    cohort = Cohort(draw_patients(5, {"tumor0": (0, 2)}, np.random.default_rng(0)))
    traj = cohort.rollout(np.random.default_rng(1).standard_normal((3, 41)))
    hist = peak_histogram(traj)
    assert np.allclose(hist.sum(axis=1), 1.0)
    # The mean peak, read back from the bins' lower edges, is within one bin's width.
    assert np.all(np.abs(hist @ (0.25 * np.arange(40)) - traj.score()) <= 0.25)
    report = representation("peaks", policies=40, cohorts=1, evaluations=300, held_out=20)
    assert report["features"] == "peaks" and np.isfinite(report["optimum_held_out"])
    with pytest.raises(ValueError, match="representation must be one of"):
        representation("pixels")


def test_the_strata_split_the_cohorts_visitation_by_initial_state():
    from prefpolicy.bench.population import strata_visitation
    from prefpolicy.core.sim.cohort import Cohort
    from prefpolicy.core.sim.features import visitation

    # Patients 0 and 1 start below 1 in M and W, 2 above 1 in M only, 3 above in both.
    patients = [{"tumor0": 0.5, "toxicity0": 0.5}, {"tumor0": 0.2, "toxicity0": 0.1},
                {"tumor0": 1.5, "toxicity0": 0.5}, {"tumor0": 1.5, "toxicity0": 1.5}]
    policies = np.random.default_rng(1).standard_normal((3, 41))
    traj = Cohort(patients).rollout(policies)
    blocks = strata_visitation(traj).reshape(3, 4, -1)
    assert np.allclose(blocks.sum(axis=2), [0.5, 0.0, 0.25, 0.25])
    assert np.allclose(blocks.sum(axis=1), visitation(traj))
    # A stratum's block is its own patients' visitation, weighted by their share.
    assert np.allclose(2 * blocks[:, 0], visitation(Cohort(patients[:2]).rollout(policies)))


def test_the_cma_search_takes_its_own_population_and_first_step():
    small = _taught(diagnostic(CONFIG, 5, Watched, search="cma", cma_popsize=6), calls=2)
    assert small.proposer.weighed[0].shape == (6, 41)  # generations of 6 candidates
    near = _taught(diagnostic(CONFIG, 5, search="cma", cma_sigma=0.01), calls=2)
    far = _taught(diagnostic(CONFIG, 5, search="cma", cma_sigma=3.0), calls=2)
    start = near.params(0)
    assert np.linalg.norm(near.params(1) - start) < np.linalg.norm(far.params(1) - start)


def test_diagnose_scores_the_recommended_policies_on_held_out_patients():
    report = diagnose(runs=2, calls=3, cohort=3, held_out=20, jobs=1, rounds=2,
                      utility="true", patients="fresh")
    assert report["rounds"] == 2 and report["runs"] == 2 and report["held_out"] == 20
    assert set(report) >= {"mean@3", "worst@3"} and "mean@20" not in report  # 3 calls only
    assert report["mean@3"] <= report["worst@3"]
