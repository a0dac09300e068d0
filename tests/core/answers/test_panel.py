"""The emulated panel: members answering in turn, each with a generator of their own."""

import numpy as np
import pytest

from prefpolicy.core.answers.experts import OracleExpert
from prefpolicy.core.answers.panel import Panel, mistake_panel
from prefpolicy.core.learn.learner import Learner, LearnerConfig

FAST = {"rounds": 3, "offspring": 5}


def test_members_answer_in_turn_and_say_who_they_are():
    panel = mistake_panel([0.0, 0.0, 0.0], seed=1)
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **FAST), seed=0)
    names = []
    for _ in range(7):
        name, ranking = panel.answer(learner.ask())
        learner.tell(ranking, expert=name)
        names.append(name)
    assert names == ["expert-1", "expert-2", "expert-3"] * 2 + ["expert-1"]
    assert learner.experts == names


def test_a_members_draws_do_not_depend_on_the_others():
    # Member 2 of a panel and member 2 alone draw the same numbers: the mistakes of a
    # member alone are those it makes on the panel, on the same queries.
    full = mistake_panel([0.5, 0.5], seed=[3, 4])
    again = mistake_panel([0.1, 0.5], seed=[3, 4])
    a, b = full.members[1][1], again.members[1][1]
    assert a.rng.random(5).tolist() == b.rng.random(5).tolist()


def test_a_panel_refuses_no_members_and_a_name_twice():
    with pytest.raises(ValueError, match="at least one member"):
        Panel([])
    with pytest.raises(ValueError, match="names of their own"):
        Panel([("a", OracleExpert()), ("a", OracleExpert())])


def test_an_oracle_panel_answers_as_the_oracle():
    learner = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **FAST), seed=0)
    panel = mistake_panel([0.0, 0.0], seed=0)
    oracle = OracleExpert()
    for _ in range(5):
        query = learner.ask()
        _, ranking = panel.answer(query)
        assert ranking == oracle.answer(query)
        learner.tell(ranking, expert="x")
    assert np.isfinite(learner.trajectory(learner.recommended).score())


def test_the_learner_says_how_its_panel_agrees():
    config = LearnerConfig(method="ppl-ei", query_mode="pair", recommend="evidence",
                           reliability="estimated", **FAST)
    learner = Learner(config, seed=2)
    panel = mistake_panel([0.0, 0.0], seed=0)
    for _ in range(8):
        name, ranking = panel.answer(learner.ask())
        learner.tell(ranking, expert=name)
    found = learner.agreement()
    assert [m.expert for m in found.members] == ["expert-1", "expert-2"]
    assert sum(m.answers for m in found.members) == 8
    assert not any(m.flagged for m in found.members)
    plain = Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **FAST), seed=2)
    assert plain.agreement() is None and plain.reliability() == ()
