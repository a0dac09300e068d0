"""ppl-ei's ``search="cma"``: its self-training spends the budget on a CMA-ES that follows
the expected improvement, instead of drawing every offspring at once."""

import numpy as np
import pytest

from factories import oracle_session
from prefpolicy.core.learn.cmaes import CMAES
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.core.learn.defaults import CMA_POPSIZE

# A cohort session as new ones run (peaks, patients simulated apart), with a small budget.
COHORT = dict(method="ppl-ei", query_mode="archive", cohort={"size": 8}, features="peaks",
              simulate=16, rollout="fast", rounds=40, offspring=11)


@pytest.mark.parametrize("settings, message", [
    ({"search": "annealing"}, "search must be one of sample, cma"),
    ({"search": "cma", "method": "ppl"}, "search=cma needs ppl-ei"),
    ({"search": "cma", "method": "es"}, "search=cma needs ppl-ei"),
])
def test_the_setting_is_checked(settings, message):
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**{"method": "ppl-ei", **settings})


def test_a_stored_config_without_the_setting_samples():
    stored = LearnerConfig().to_dict()
    del stored["search"]
    assert LearnerConfig.from_dict(stored).search == "sample"


def test_a_cma_session_is_a_function_of_its_seed_and_restores_as_stored():
    config = LearnerConfig(**COHORT, search="cma", tolerance=0.02)
    a, b = oracle_session(config, 6, 2), oracle_session(config, 6, 2)
    np.testing.assert_array_equal(a.demos.params, b.demos.params)
    again = LearnerConfig.from_dict(config.to_dict())
    assert again == config and oracle_session(again, 6, 2).demos.params.tobytes() == \
        a.demos.params.tobytes()
    # Not the sampling search's proposals.
    sampled = oracle_session(LearnerConfig(**COHORT, tolerance=0.02), 6, 2)
    assert not np.array_equal(sampled.demos.params[1:6], a.demos.params[1:6])


def test_the_search_climbs_the_expected_improvement_from_its_first_generation():
    # 440 offspring, 10 generations of 44: the proposal's expected improvement is well
    # above the best of the first generation, where a search that did not follow it
    # (or went the wrong way) would keep that one. How far it climbs depends on the
    # session (1.1 to 4.5 times over these six), and a session's path on the last bits
    # of numpy's tanh, which differ between processors: the median of six sessions.
    ratios = []
    for seed in range(6):
        learner = oracle_session(LearnerConfig(**COHORT, search="cma"), 8, seed)
        centre = learner.demos.params[learner.best]
        state = learner.rng.bit_generator.state
        followed = learner.proposer.score(learner, learner.proposer.followed(learner, centre)[None])[0]
        learner.rng.bit_generator.state = state
        first = CMAES(centre, learner.sigma, learner.rng, popsize=CMA_POPSIZE).ask()
        assert learner.config.budget // CMA_POPSIZE == 10
        best_first = learner.proposer.score(learner, first).max()
        assert followed >= best_first > 0
        ratios.append(followed / best_first)
    assert np.median(ratios) > 1.3
