"""The ask/tell learners: PPL, PPL-Parametric and the (1+11)-ES."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from floats import assert_replayed
from prefpolicy.core.answers.experts import OracleExpert
from prefpolicy.core.answers.panel import mistake_panel
from prefpolicy.core.answers.preferences import AnswerError
from prefpolicy.core.answers.queries import QUERY_MODES
from prefpolicy.core.learn.learner import METHODS, Learner, LearnerConfig, exploration

FAST = dict(rounds=4, offspring=5)  # a smaller self-training budget keeps tests quick


def drive(learner, expert, calls):
    while learner.n_calls < calls:
        learner.tell(expert.answer(learner.ask()))
    return learner


def true_score(learner, pid):
    return float(learner.trajectory(pid).score())


@pytest.mark.parametrize("method", METHODS)
def test_each_method_improves_on_its_first_policy_with_the_oracle(method):
    gains = []
    for seed in range(4):
        learner = Learner(LearnerConfig(method=method, query_mode="archive"), seed=seed)
        first = true_score(learner, 0)
        drive(learner, OracleExpert(), 25)
        best = true_score(learner, learner.best)
        assert best <= first
        assert best == min(true_score(learner, p) for p in range(learner.n_calls))
        gains.append(first - best)
    assert np.mean(gains) > 0.5


def test_first_query_compares_the_random_policy_with_the_self_trained_one():
    learner = Learner(LearnerConfig(method="ppl", query_mode="pair"), seed=3)
    q = learner.ask()
    assert (q.kind, q.candidate, q.policies, q.index) == ("pair", 1, (1, 0), 0)
    assert learner.n_calls == 1
    assert np.all(learner.utility_weights() == 0)  # J_1 ≡ 0


def test_pair_insertion_places_a_policy_where_the_oracle_would():
    learner = Learner(LearnerConfig(method="es", query_mode="pair"), seed=1)
    oracle = OracleExpert()
    while learner.n_calls < 30:
        n = learner.n_calls
        clicks = 0
        while learner.n_calls == n:
            learner.tell(oracle.answer(learner.ask()))
            clicks += 1
        # a winner costs one click, a full placement at most 1 + ⌈log2 n⌉
        assert clicks <= 1 + math.ceil(math.log2(n)) if n > 1 else clicks == 1
        order = learner.archive()
        scores = [true_score(learner, p) for p in order]
        assert scores == sorted(scores), "the archive order is the oracle's"


def test_a_winner_costs_one_click():
    learner = Learner(LearnerConfig(method="es", query_mode="pair"), seed=2)
    for _ in range(12):
        n, q = learner.n_calls, learner.ask()
        assert q.policies[1] == learner.best  # the first click is against the best
        learner.tell([[q.candidate], [learner.best]])
        assert learner.n_calls == n + 1 and learner.best == q.candidate


@pytest.mark.parametrize("mode", QUERY_MODES)
def test_query_modes_show_the_right_policies(mode):
    learner = Learner(LearnerConfig(method="ppl", query_mode=mode, ranking_size=4, **FAST), seed=0)
    drive(learner, OracleExpert(), 8)
    q = learner.ask()
    assert q.policies[0] == q.candidate == 8
    assert learner.best in q.policies
    assert len(set(q.policies)) == len(q.policies)
    expected = {"pair": 2, "ranking": 4, "archive": 9}[mode]
    assert len(q.policies) == expected
    assert len(q.trajectories) == expected


def test_cycles_are_detected_reported_and_left_out():
    learner = Learner(LearnerConfig(method="es", query_mode="archive"), seed=0)
    learner.tell([[1], [0]])          # 1 ≻ 0
    learner.tell([[2], [1], [0]])     # 2 ≻ 1 ≻ 0
    assert learner.conflicts == []
    learner.tell([[0], [2], [1], [3]])  # 0 ≻ 2 and 0 ≻ 1 contradict the earlier answers
    assert learner.conflicts == [[0, 1, 2]]
    pairs = {tuple(p) for p in learner.constraints().tolist()}
    assert not pairs & {(1, 0), (0, 1), (2, 1), (1, 2), (2, 0), (0, 2)}
    assert {(0, 3), (1, 3), (2, 3)} <= pairs  # 3 is below the cycle, consistently
    assert learner.best == 0  # the latest answer's top


def test_ties_add_no_constraint():
    learner = Learner(LearnerConfig(method="es", query_mode="archive"), seed=0)
    learner.tell([[0, 1]])
    assert len(learner.constraints()) == 0
    assert learner.best == 0  # a tie with the best is no improvement


def test_sigma_and_alpha_adapt_after_each_answer():
    learner = Learner(LearnerConfig(method="ppl", query_mode="pair", **FAST), seed=0)
    q = learner.ask()
    learner.tell([[q.candidate], [0]])  # improvement
    assert (learner.sigma, learner.alpha) == pytest.approx((1.5, 1.5))
    q = learner.ask()
    learner.tell([[learner.best], [q.candidate]])  # beaten by the best …
    assert learner.sigma == pytest.approx(1.5)  # … not placed yet
    q = learner.ask()
    assert q.policies == (2, 0)
    learner.tell([[0], [2]])  # … and by the other: placed last
    assert learner.sigma == pytest.approx(1.5 / 1.5 ** 0.25)
    assert learner.alpha == pytest.approx(1.5 / 1.5 ** 0.5)


def test_es_adapts_sigma_once_per_generation():
    learner = Learner(LearnerConfig(method="es", query_mode="archive"), seed=0)
    sigmas = []
    for _ in range(22):
        q = learner.ask()
        learner.tell([[p] for p in reversed(q.policies)])  # the candidate always last
        sigmas.append(learner.sigma)
    assert sigmas[:10] == [1.0] * 10  # no change inside the first generation
    assert sigmas[10] == pytest.approx(1 / 1.5 ** 0.25)  # its end, no improvement
    assert len(set(sigmas[10:21])) == 1


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("mode", ["pair", "archive"])
def test_save_restore_continue_equals_an_uninterrupted_run(method, mode):
    config = LearnerConfig(method=method, query_mode=mode, **FAST)
    oracle = OracleExpert()
    straight = Learner(config, seed=11)
    for _ in range(20):
        straight.tell(oracle.answer(straight.ask()))
    resumed = Learner(config, seed=11)
    for _ in range(9):  # stop mid-placement in pair mode
        resumed.tell(oracle.answer(resumed.ask()))
    resumed = Learner.from_state(json.loads(json.dumps(resumed.state_dict())))
    for _ in range(11):
        resumed.tell(oracle.answer(resumed.ask()))
    assert resumed.state_dict() == straight.state_dict()
    assert resumed.ask() == straight.ask()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("mode", ["pair", "archive"])
def test_a_compact_state_restores_exactly_at_every_answer(method, mode):
    """Without its params and answers, a state restores with them to the same learner
    (J_t, fitted again, included) and continues exactly as the original."""
    config = LearnerConfig(method=method, query_mode=mode, **FAST)
    oracle = OracleExpert()
    straight = Learner(config, seed=11)
    saved = []
    for _ in range(14):
        saved.append((straight.compact_state(), straight.state_dict()))
        straight.tell(oracle.answer(straight.ask()))
    params = straight.state_dict()["params"]
    answers = straight.state_dict()["answers"]
    for k, (compact, full) in enumerate(saved):
        compact = json.loads(json.dumps(compact))
        assert "params" not in compact and "answers" not in compact
        resumed = Learner.from_state(compact, params=params, answers=answers)
        assert resumed.state_dict() == full
        for answer in answers[k:]:
            resumed.tell(answer)
        assert resumed.state_dict() == straight.state_dict()
        assert resumed.ask() == straight.ask()


def test_a_compact_state_keeps_its_size_as_the_run_grows():
    learner = Learner(LearnerConfig(method="ppl-parametric", query_mode="archive", **FAST), 2)
    sizes = []
    for _ in range(3):
        drive(learner, OracleExpert(), learner.n_calls + 10)
        sizes.append(len(json.dumps(learner.compact_state())))
    assert max(sizes) - min(sizes) < 20  # digits of σ and α, not policies or answers


def test_a_compact_state_refuses_answers_it_was_not_saved_with():
    config = LearnerConfig(method="ppl", query_mode="pair", **FAST)
    learner = drive(Learner(config, seed=3), OracleExpert(), 4)
    state = learner.compact_state()
    full = learner.state_dict()
    with pytest.raises(ValueError, match="needs the params and the answers"):
        Learner.from_state(state)
    with pytest.raises(ValueError, match="policies and"):
        Learner.from_state(state, params=full["params"], answers=full["answers"][:-1])
    reversed_answers = [[list(level) for level in reversed(a)] for a in full["answers"]]
    with pytest.raises(ValueError, match="order it was saved with differs"):
        Learner.from_state(state, params=full["params"], answers=reversed_answers)


@pytest.mark.parametrize("method", METHODS)
def test_a_run_is_a_pure_function_of_config_seed_and_answers(method):
    config = LearnerConfig(method=method, query_mode="ranking", **FAST)
    original = drive(Learner(config, seed=5), OracleExpert(), 10)
    replay = Learner(config, seed=5)
    for answer in original.answers:
        replay.tell(answer)
    assert replay.state_dict() == original.state_dict()
    for pid in range(len(original.state_dict()["params"])):
        np.testing.assert_array_equal(replay.trajectory(pid).tumor,
                                      original.trajectory(pid).tumor)
    other = drive(Learner(config, seed=6), OracleExpert(), 10)
    assert other.state_dict()["params"] != original.state_dict()["params"]


@pytest.mark.parametrize(
    "answer, message",
    [
        ([[1], [1]], "more than once"),
        ([[1]], "leaves out shown policy 0"),
        ([[1], [7]], "not part of this query"),
        ([[1], []], "empty"),
        ("1,0", "list of levels"),
        ([[1.5], [0]], "not an integer"),
    ],
)
def test_bad_answers_are_refused_and_change_nothing(answer, message):
    learner = Learner(LearnerConfig(method="ppl", query_mode="pair", **FAST), seed=0)
    before = learner.state_dict()
    with pytest.raises(AnswerError, match=message):
        learner.tell(answer)
    assert learner.state_dict() == before


def test_a_flat_list_is_a_strict_order():
    learner = Learner(LearnerConfig(method="es", query_mode="pair"), seed=0)
    learner.tell([1, 0])
    assert learner.best == 1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "sgd"}, "unknown method"),
        ({"query_mode": "triple"}, "unknown query mode"),
        ({"C": 0}, "C must be"),
        ({"ranking_size": 1}, "ranking_size"),
        ({"centre": "drifting"}, "centre"),
        ({"increase": 1.0}, "increase"),
        ({"patient": {"horizon": 0}}, "horizon"),
    ],
)
def test_bad_configurations_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**kwargs)


def test_a_config_stored_before_solver_revisions_reads_as_revision_1():
    stored = LearnerConfig(method="ppl").to_dict()
    assert stored["solver_revision"] == 4  # new configs: the latest
    del stored["solver_revision"]
    assert LearnerConfig.from_dict(stored).solver_revision == 1
    with pytest.raises(ValueError, match="solver_revision must be one of 1, 2, 3, 4"):
        LearnerConfig(solver_revision=5)


def test_config_round_trips_through_a_dict():
    config = LearnerConfig(method="ppl-parametric", patient={"tumor0": 2.0}, bins={"dose_bins": 5})
    assert LearnerConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    with pytest.raises(ValueError, match="unknown learner setting"):
        LearnerConfig.from_dict({"methd": "ppl"})


def test_patient_and_bins_reach_the_simulator_and_features():
    learner = Learner(LearnerConfig(method="ppl", patient={"tumor0": 2.0, "horizon": 6},
                                    bins={"dose_bins": 5}, **FAST), seed=0)
    assert learner.trajectory(0).tumor[0] == 2.0 and learner.trajectory(0).horizon == 6
    assert learner.utility_weights().shape == (7 * 7 * 5,)


def test_exploration_is_the_papers_delta():
    a = np.array([[0.5, 0.5, 0.0]])
    archive = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5]])
    # Δ(a, u) = ‖a − u‖² / (‖a‖²‖u‖²): 0.5 / 0.5 = 1 and 0.5 / 0.25 = 2
    assert exploration(a, archive) == pytest.approx([1.0])
    assert exploration(a, archive[:0]) == pytest.approx([0.0])


def test_centre_choice_changes_the_proposals():
    config = LearnerConfig(method="ppl", query_mode="archive")
    fixed = drive(Learner(config, seed=2), OracleExpert(), 6)
    moving = drive(Learner(LearnerConfig(method="ppl", query_mode="archive", centre="moving"),
                           seed=2), OracleExpert(), 6)
    np.testing.assert_array_equal(fixed.params(0), moving.params(0))
    assert not np.array_equal(fixed.params(5), moving.params(5))


def test_utility_of_policies_is_the_learned_linear_function():
    learner = Learner(LearnerConfig(method="ppl", query_mode="archive", **FAST), seed=4)
    assert np.all(learner.utility([0, 1]) == 0)  # J_1 ≡ 0
    drive(learner, OracleExpert(), 8)
    weights = learner.utility_weights()
    from prefpolicy.core.sim.features import visitation

    mu = visitation(learner.trajectory(3), learner.layout)
    assert learner.utility(3) == pytest.approx([mu @ weights])
    es = drive(Learner(LearnerConfig(method="es", query_mode="archive"), seed=4), OracleExpert(), 4)
    assert np.all(es.utility([0, 1, 2]) == 0) and es.utility_weights() is None


FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
# Revision 1 (configs stored without solver_revision), 2, 3 and 4, each recorded
# before the next one existed.
EXACT_RUNS = [dict(case, environment=doc.get("environment"))
              for name in ("exact-solver-v1.json", "exact-solver-v2.json", "exact-solver-v3.json",
                           "exact-solver-v4.json")
              for doc in [json.loads((FIXTURES / name).read_text())] for case in doc["cases"]]


@pytest.mark.parametrize("case", EXACT_RUNS, ids=lambda c: "-".join(
    (c["config"]["method"], c["config"]["query_mode"], f"r{c['config'].get('solver_revision', 1)}")))
def test_exact_solver_runs_recorded_before_its_speed_ups_replay_bit_for_bit(case):
    # Sessions created with solver="exact" must keep their policies and J_t to
    # the last bit, whatever the solver's path to its certified partition (J_t
    # on another CPU than the recording's: to rounding, see tests/floats.py).
    learner = Learner(LearnerConfig.from_dict(case["config"]), seed=case["seed"])
    for answer in case["answers"]:
        learner.tell(answer)
    assert [[x.hex() for x in row] for row in learner.demos.params.tolist()] == case["params"]
    assert_replayed(learner.utility(range(len(case["params"]))), case["utility"],
                    case["environment"])
    assert learner.best == case["best"]


def test_a_panels_state_keeps_who_answered_and_its_estimates():
    """Who gave each answer is part of the state: a full state carries it, a compact
    one takes it from the caller with the answers, and the experts' estimated
    reliabilities are the same after either restore."""
    config = LearnerConfig(method="ppl-ei", query_mode="pair", recommend="evidence",
                           reliability="estimated", **FAST)
    panel = mistake_panel([0.0, 0.4], seed=5)
    learner = Learner(config, seed=4)
    for _ in range(6):
        name, ranking = panel.answer(learner.ask())
        learner.tell(ranking, expert=name)
    compact = json.loads(json.dumps(learner.compact_state()))
    full = json.loads(json.dumps(learner.state_dict()))
    assert full["experts"] == ["expert-1", "expert-2"] * 3 and "experts" not in compact
    again = Learner.from_state(compact, params=full["params"], answers=full["answers"],
                               experts=full["experts"])
    assert Learner.from_state(full).reliability() == learner.reliability()
    assert again.reliability() == learner.reliability()
    assert again.state_dict() == full
    with pytest.raises(ValueError, match="experts for 2"):
        Learner.from_state(compact, params=full["params"], answers=full["answers"],
                           experts=full["experts"][:2])
    # An unnamed expert's run saves what it saved before panels.
    assert "experts" not in drive(Learner(config, seed=4), OracleExpert(), 3).state_dict()


def test_a_second_opinion_weighs_in_the_evidence_and_leaves_the_search_as_it_was():
    config = LearnerConfig(method="ppl-ei", query_mode="pair", recommend="evidence",
                           reliability="estimated", **FAST)
    oracle = OracleExpert()
    plain, seconded = Learner(config, seed=6), Learner(config, seed=6)
    for learner in (plain, seconded):
        for _ in range(6):
            learner.tell(oracle.answer(learner.ask()), expert="a")
    first = seconded.answers[2]
    flipped = tuple(reversed(first))
    seconded.second(flipped, of=2, expert="b")
    assert seconded.n_comparisons == plain.n_comparisons + 1
    assert seconded.ask() == plain.ask()  # the search goes on from the first answers
    assert [r.expert for r in seconded.reliability()] == ["a", "b"]
    assert seconded.reliability()[1].comparisons == 1
    # Saved and restored, whole or compact, with the same second opinion.
    full = json.loads(json.dumps(seconded.state_dict()))
    assert full["seconds"] == [{"of": 2, "at": 6, "ranking": [list(level) for level in flipped],
                                "expert": "b"}]
    compact = json.loads(json.dumps(seconded.compact_state()))
    assert compact["n_seconds"] == 1 and "seconds" not in compact
    again = Learner.from_state(compact, params=full["params"], answers=full["answers"],
                               experts=full["experts"], seconds=full["seconds"])
    assert again.state_dict() == full
    assert Learner.from_state(full).reliability() == seconded.reliability()
    with pytest.raises(ValueError, match="1 second opinions; got 0"):
        Learner.from_state(compact, params=full["params"], answers=full["answers"],
                           experts=full["experts"])
    # A run with none saves what it saved before.
    assert "seconds" not in plain.state_dict() and "n_seconds" not in plain.compact_state()


@pytest.mark.parametrize("of, ranking, message", [
    (99, None, "a second opinion is on an answer given, 0 … "),
    (-1, None, "a second opinion is on an answer given"),
    (True, None, "a second opinion is on an answer given"),
    (0, [[999], [0]], "policy 999 is not part of this query"),
])
def test_a_second_opinion_that_does_not_fit_changes_nothing(of, ranking, message):
    learner = drive(Learner(LearnerConfig(method="ppl-ei", query_mode="pair", **FAST), 1),
                    OracleExpert(), 4)
    before = learner.state_dict()
    with pytest.raises(AnswerError, match=message):
        learner.second(ranking if ranking is not None else learner.answers[0], of=of)
    assert learner.state_dict() == before
