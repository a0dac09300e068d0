"""Answers become constraints: closure, cycles and a consistent order."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from prefpolicy.core.answers.preferences import (
    PreferenceGraph,
    linear_extension,
    normalize_ranking,
    strict_pairs,
)


def test_levels_give_every_pair_across_levels_and_none_within():
    pairs = {tuple(p) for p in strict_pairs(((4,), (2, 7), (1,))).tolist()}
    assert pairs == {(4, 2), (4, 7), (4, 1), (2, 1), (7, 1)}


def test_flat_lists_and_numpy_ints_are_accepted():
    assert normalize_ranking([np.int64(3), 1], shown=(1, 3)) == ((3,), (1,))


def test_closure_is_transitive():
    g = PreferenceGraph()
    g.add(((0,), (1,)))
    g.add(((1,), (2,)))
    g.add(((2,), (3,)))
    assert {tuple(p) for p in g.pairs().tolist()} == {(0, 1), (0, 2), (0, 3), (1, 2), (1, 3),
                                                     (2, 3)}


def _reach_by_search(adj):
    """Every node each node reaches along the edges, by a plain depth-first search."""
    n = len(adj)
    out = np.zeros((n, n), dtype=bool)
    for start in range(n):
        stack = list(np.flatnonzero(adj[start]))
        while stack:
            node = stack.pop()
            if not out[start, node]:
                out[start, node] = True
                stack.extend(np.flatnonzero(adj[node]))
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.floats(0.0, 0.6), st.integers(0, 2**32 - 1))
def test_the_closure_is_what_a_search_reaches_in_sparse_dense_and_cyclic_graphs(n, density,
                                                                                  seed):
    # Below and above the density where one squaring starts the closure, with
    # and without cycles, and long chains (density 0 plus a path).
    rng = np.random.default_rng(seed)
    adj = rng.random((n, n)) < density
    if density < 0.05:
        order = rng.permutation(n)
        adj[order[:-1], order[1:]] = True
    assert np.array_equal(PreferenceGraph._reach(adj.copy()), _reach_by_search(adj))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.permutations(range(6)), min_size=1, max_size=4))
def test_consistent_pairs_never_contradict_and_the_order_respects_them(orders):
    g = PreferenceGraph(6)
    for order in orders:
        g.add(tuple((p,) for p in order[: 3]))
    reach = g.closure()
    assert not np.any(reach & reach.T)  # no pair both ways once cycles are left out
    # any policy nobody beats may be put first (the learner puts its best there)
    top = next(p for p in range(6) if not reach[:, p].any())
    order = linear_extension(reach, range(6), top=top)
    position = {p: k for k, p in enumerate(order)}
    assert sorted(order) == list(range(6))
    for a, b in np.argwhere(reach):
        assert position[a] < position[b]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.lists(st.lists(st.integers(0, 11), min_size=1, max_size=4, unique=True),
                         min_size=1, max_size=5), max_size=8))
def test_adding_answers_at_once_builds_the_graph_one_by_one_does(raw):
    # Rankings over distinct ids, small (plain Python) and large (numpy) alike.
    answers = []
    for levels in raw:
        seen, ranking = set(), []
        for level in levels:
            level = tuple(p for p in level if p not in seen)
            seen.update(level)
            if level:
                ranking.append(level)
        answers.append(tuple(ranking))
    one, many = PreferenceGraph(3), PreferenceGraph(3)
    for answer in answers:
        one.add(answer)
    many.add_all(answers)
    assert one.n == many.n and np.array_equal(one._adj, many._adj)
    assert np.array_equal(one.closure(), many.closure()) and one.cycles() == many.cycles()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12), st.floats(0.0, 0.5), st.floats(0.0, 0.5))
def test_archive_answers_that_extend_each_other_build_the_graph_one_by_one_does(
        seed, n_answers, tie_share, noise):
    # Archive mode: answer k ranks policies 0 … 9 + k, mostly as the one before did
    # (the blocks within a later one are skipped), sometimes tied or reordered.
    rng = np.random.default_rng(seed)
    score = rng.permutation(9 + n_answers).astype(float)
    answers = []
    for k in range(n_answers):
        ids = np.arange(9 + k)
        seen = score[ids] + noise * 20 * rng.standard_normal(len(ids))
        order = ids[np.argsort(-seen, kind="stable")]
        levels, current = [], [int(order[0])]
        for pid in order[1:]:
            if rng.random() < tie_share:
                current.append(int(pid))
            else:
                levels.append(tuple(current))
                current = [int(pid)]
        levels.append(tuple(current))
        answers.append(tuple(levels))
    one, many = PreferenceGraph(), PreferenceGraph()
    for answer in answers:
        one.add(answer)
    many.add_all(answers)
    assert np.array_equal(one._adj, many._adj)
    assert np.array_equal(one.closure(), many.closure()) and one.cycles() == many.cycles()


def test_a_large_answer_of_one_level_states_nothing_and_grows_nothing():
    answers = [tuple((i,) for i in range(9)), (tuple(range(10)),)]  # all ten tied
    one, many = PreferenceGraph(), PreferenceGraph()
    for answer in answers:
        one.add(answer)
    many.add_all(answers)
    assert one.n == many.n == 9 and np.array_equal(one._adj, many._adj)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 40), st.floats(0.0, 0.3),
       st.sampled_from([1, 2, 4, 12]))
def test_a_closure_extended_answer_by_answer_is_the_one_computed_afresh(seed, n_answers, noise,
                                                                       size):
    # Pair and ranking answers, a noisy expert's (cycles come and go), told one by
    # one or a few at a time with the closure read in between: the cached closure is
    # extended edge by edge, and must be what a new graph of the same answers computes.
    rng = np.random.default_rng(seed)
    truth = rng.permutation(30)
    answers, graph = [], PreferenceGraph()
    while len(answers) < n_answers:
        shown = rng.choice(30, size=min(size + 1, 30), replace=False)
        score = truth[shown] + noise * 30 * rng.standard_normal(len(shown))
        answers.append(tuple((int(p),) for p in shown[np.argsort(score)]))
        if rng.random() < 0.5:
            graph.add(answers[-1])
        else:
            graph.add_all(answers[-1:])
        if rng.random() < 0.2:  # sometimes several answers before the closure is read
            continue
        fresh = PreferenceGraph()
        fresh.add_all(answers)
        graph.grow(fresh.n)
        assert np.array_equal(graph.closure(), fresh.closure())
        assert np.array_equal(graph.pairs(), fresh.pairs())
        # Cycles as the components of the whole graph say them, whatever is cached.
        assert graph.cycles() == [sorted(group) for group in fresh._components()
                                  if len(group) > 1]
