"""The simulator as a Gymnasium environment: the checker's rules, and the same numbers
as CancerTreatment.rollout, bit for bit."""

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra is not installed")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from prefpolicy.core.sim.cancer import CancerTreatment  # noqa: E402
from prefpolicy.core.sim.policy import dose_function, random_params  # noqa: E402
from prefpolicy.gym import COHORT, ENV_ID, CancerTreatmentEnv  # noqa: E402


def test_the_environment_passes_gymnasiums_checker_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for kwargs in ({}, {"sample_death": True}):
            env = gymnasium.make(ENV_ID, **kwargs)
            check_env(env.unwrapped)
            env.close()


def test_it_is_registered():
    env = gymnasium.make(ENV_ID)
    obs, info = env.reset(seed=1)
    assert obs.shape == (2,) and info["survival"] == 1.0
    env.close()


def episode(env, theta, **reset):
    choose = dose_function(theta)
    obs, info = env.reset(**reset)
    tumor, toxicity, dose, survival, rewards = [obs[0]], [obs[1]], [], [info["survival"]], []
    terminated = False
    while not terminated:
        d = choose(obs[0], obs[1])
        obs, reward, terminated, truncated, info = env.step(np.array([d]))
        assert not truncated
        tumor.append(obs[0])
        toxicity.append(obs[1])
        dose.append(float(d))
        survival.append(info["survival"])
        rewards.append(reward)
    return (np.array(tumor), np.array(toxicity), np.array(dose), np.array(survival),
            np.array(rewards))


@pytest.mark.parametrize("patient", [{"tumor0": 1.3, "toxicity0": 0.0},
                                     {"tumor0": 0.4, "toxicity0": 1.7, "a2": 0.3, "mu0": -3.0}])
def test_a_rollout_through_the_environment_equals_the_simulators(patient):
    thetas = random_params(np.random.default_rng(5), 20)
    sim = CancerTreatment(**patient)
    reference = sim.rollout(thetas)
    env = CancerTreatmentEnv()
    for k, theta in enumerate(thetas):
        tumor, toxicity, dose, survival, rewards = episode(env, theta, options={"patient": patient})
        assert tumor.tobytes() == reference.tumor[k].tobytes()
        assert toxicity.tobytes() == reference.toxicity[k].tobytes()
        assert dose.tobytes() == reference.dose[k].tobytes()
        assert survival.tobytes() == reference.survival[k].tobytes()
        # The return is minus the paper's score, up to the initial state.
        start = max(patient["tumor0"], patient["toxicity0"])
        assert -rewards.sum() == pytest.approx(reference.score()[k] - start, abs=1e-12)


def test_reset_draws_patients_of_the_cohort_from_its_seed():
    env = CancerTreatmentEnv()
    first = [env.reset(seed=7)[0] for _ in range(2)]
    assert first[0].tobytes() == first[1].tobytes()
    drawn = np.array([env.reset(seed=s)[0] for s in range(200)])
    assert (drawn > COHORT[0]).all() and (drawn < COHORT[1]).all()
    assert drawn.std(axis=0).min() > 0.4  # spread over (0, 2), not one patient
    fixed = CancerTreatmentEnv(patient={"tumor0": 1.0, "toxicity0": 0.5})
    assert fixed.reset(seed=3)[0].tolist() == [1.0, 0.5]


def test_death_ends_an_episode_when_it_is_sampled():
    env = CancerTreatmentEnv(sample_death=True, patient={"tumor0": 1.3, "toxicity0": 0.0,
                                                         "mu0": 1.0})
    env.reset(seed=0)
    *_, terminated, _, info = env.step([0.0])
    assert terminated and info["died"] and info["month"] == 1


@pytest.mark.parametrize("options, message", [
    ({"patient": {"tumor0": -1.0}}, "tumor0 must be finite and ≥ 0"),
    ({"patient": {"zz": 1.0}}, "unknown model parameter(s) zz"),
    ({"patient": 5}, "options.patient must be a mapping"),
    ({"patient": {"horizon": 3}}, "the horizon is the environment's"),
    ({"seed": 1}, "unknown reset option(s) seed"),
])
def test_bad_reset_options_name_the_problem(options, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        CancerTreatmentEnv().reset(options=options)


def test_a_step_out_of_an_episode_is_refused():
    env = CancerTreatmentEnv(horizon=1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.5])
    env.reset(seed=0)
    env.step([0.5])
    with pytest.raises(RuntimeError, match="has ended"):
        env.step([0.5])


def test_reset_draws_from_a_sessions_cohort_distribution_as_the_session_does():
    from prefpolicy.core.sim.cohort import draw_patients

    spec = {"tumor0": [0.5, 1.0], "toxicity0": [0.0, 0.1], "a2": [0.1, 0.2]}
    env = CancerTreatmentEnv(distribution=spec)
    drawn = np.array([env.reset(seed=s)[0] for s in range(100)])
    assert (drawn[:, 0] >= 0.5).all() and (drawn[:, 0] <= 1.0).all()
    assert (drawn[:, 1] <= 0.1).all()
    # The patient of a reset is draw_patients' first, from the episode's generator.
    env.reset(seed=11)
    expected = draw_patients(1, spec, np.random.default_rng(11))[0]
    assert env.sim.model.a2 == expected["a2"] and env.sim.tumor0 == expected["tumor0"]
    with pytest.raises(ValueError, match="cohort.distribution.mass: not a patient setting"):
        CancerTreatmentEnv(distribution={"mass": [0, 1]})
