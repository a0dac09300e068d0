"""The learner is one loop composed of parts: each method is its J_t and its proposer
(core/learn/methods.py), chosen once; the saved state is the loop's explicit state."""

import ast
from pathlib import Path

import numpy as np
import pytest

import prefpolicy.core.learn as learn
from factories import oracle_session
from prefpolicy.core.learn import (
    METHOD_PARTS,
    METHODS,
    Learner,
    LearnerConfig,
    Proposer,
    Recommendation,
)

SMALL = {"rounds": 2, "offspring": 4}


def test_every_method_is_made_of_the_parts_its_row_names():
    assert sorted(METHOD_PARTS) == sorted(METHODS)
    for method, parts in METHOD_PARTS.items():
        learner = Learner(LearnerConfig(method=method, **SMALL), seed=1)
        assert type(learner.utility_model) is parts.utility
        assert type(learner.proposer) is parts.proposer
        assert learner.featurizer.kind == ("parameters" if parts.on_parameters
                                           else "visitation")
        assert learner.demos.features.shape[1] == learner.featurizer.n


class Constant(Proposer):
    """Proposes the same policy, shifted a little each time: a proposer of one's own."""

    def propose(self, run):
        run.demos.append(np.full((1, 41), 0.01 * len(run.demos)))


def test_a_proposer_of_ones_own_drives_the_same_loop():
    config = LearnerConfig(method="ppl", query_mode="pair", **SMALL)
    learner = Learner(config, seed=2, proposer=Constant(config, 2))
    for _ in range(5):
        query = learner.ask()
        learner.tell([[query.candidate], [p for p in query.policies if p != query.candidate]])
    assert learner.n_calls == 6 and learner.best == 5
    assert np.array_equal(learner.params(3), np.full(41, 0.03))
    # J_t is still fitted by the loop: the candidates won, so J_t ranks them so.
    assert np.all(np.diff(learner.utility(range(6))) >= 0)
    assert learner.utility(5)[0] > learner.utility(0)[0]


@pytest.mark.parametrize("method", METHODS)
def test_the_saved_state_is_the_loops_state_and_the_proposers(method):
    learner = oracle_session(LearnerConfig(method=method, query_mode="pair", **SMALL), 4,
                             seed=3)
    for saved in (learner.state_dict(),
                  learner.compact_state()):
        kept = {} if saved["version"] == 1 else {
            "params": learner.demos.params.tolist(), "answers": learner.answers}
        again = Learner.from_state(saved, **kept)
        assert again.state == learner.state
        assert again.proposer.snapshot() == learner.proposer.snapshot()
        assert again.rng.bit_generator.state == learner.rng.bit_generator.state
    # and it goes on as the original does
    query = learner.ask()
    answer = [[query.candidate], [p for p in query.policies if p != query.candidate]]
    again = Learner.from_state(learner.state_dict())
    learner.tell(answer)
    again.tell(answer)
    assert again.state == learner.state
    assert again.demos.params.tobytes() == learner.demos.params.tobytes()


def test_the_recommendation_is_a_value_with_names():
    learner = oracle_session(LearnerConfig(method="ppl-ei", query_mode="pair",
                                           recommend="evidence", **SMALL), 4, seed=4)
    rec = learner.recommendation()
    assert isinstance(rec, Recommendation)
    pid, probability = rec
    assert (pid, probability) == (rec.policy, rec.probability) and 0 < probability <= 1
    assert learner.recommended == pid


def test_the_learner_reads_no_method_name_outside_the_table():
    """The loop, the parts and the saving never branch on ``config.method``: only
    methods.py maps a name to what a run does, and table.py says which methods read a
    setting."""
    folder = Path(learn.__file__).parent
    reading = []
    for path in folder.glob("*.py"):
        if path.name in ("methods.py", "table.py", "config.py", "defaults.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr == "method":
                reading.append(f"{path.name}:{node.lineno}")
    assert not reading, reading
