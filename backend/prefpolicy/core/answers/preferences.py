"""Expert answers as ordering constraints: validation, transitive closure, cycles.

An answer ranks the policies of one query, best first, as a list of levels;
policies in one level are tied.  A tie says "I cannot tell these apart": it
adds no constraint (indifference is not transitive for people, nor for the
thresholded emulated expert), while every policy of a level is preferred to
every policy of the levels below it.

The constraint set C is the transitive closure of all strict preferences.  An
expert who contradicts themselves creates a cycle; the policies of a cycle
(a strongly connected component) are reported and the preferences among them
are left out until the expert resolves it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from itertools import chain

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

Ranking = tuple[tuple[int, ...], ...]
# Answers of more policies than this are expanded into pairs by numpy (see add_all).
SMALL_ANSWER = 8
# A graph with an edge in at least one of this many cells has its closure
# started by one squaring of its adjacency matrix (see PreferenceGraph._reach).
DENSE = 8
# An answer of at most this many pairs extends a known closure of a graph without
# cycles, edge by edge, instead of computing it again (a pair answer has one
# pair, a ranking of 4 six; Warshall's algorithm costs about as much as 250).
EXTEND_AT_MOST = 64


class AnswerError(ValueError):
    """An answer that does not fit its query; the message names the problem."""


def normalize_ranking(ranking: object, shown: Sequence[int]) -> Ranking:
    """Check that ``ranking`` orders exactly the ``shown`` policies; return it as tuples.

    A flat list of ids is read as a strict order, one policy per level.
    """
    if isinstance(ranking, (str, bytes)) or not isinstance(ranking, Iterable):
        raise AnswerError("a ranking is a list of levels, best first, each a list of policy ids")
    levels = []
    for level in ranking:
        if isinstance(level, (int, np.integer)) and not isinstance(level, bool):
            level = [level]
        if isinstance(level, (str, bytes)) or not isinstance(level, Iterable):
            raise AnswerError(f"ranking level {level!r} is not a list of policy ids")
        ids = []
        for pid in level:
            if isinstance(pid, bool) or not isinstance(pid, (int, np.integer)):
                raise AnswerError(f"policy id {pid!r} is not an integer")
            ids.append(int(pid))
        if not ids:
            raise AnswerError("a ranking level is empty")
        levels.append(tuple(ids))
    flat = [pid for level in levels for pid in level]
    seen: set[int] = set()
    for pid in flat:
        if pid in seen:
            raise AnswerError(f"policy {pid} appears more than once in the ranking")
        seen.add(pid)
    expected = {int(p) for p in shown}
    unknown = sorted(seen - expected)
    if unknown:
        raise AnswerError(f"policy {unknown[0]} is not part of this query "
                          f"(shown: {sorted(expected)})")
    missing = sorted(expected - seen)
    if missing:
        raise AnswerError(f"the ranking leaves out shown policy {missing[0]}")
    return tuple(levels)


def strict_pairs(ranking: Ranking) -> np.ndarray:
    """All (better, worse) pairs stated by one answer, shape (m, 2)."""
    ids = np.array([pid for level in ranking for pid in level], dtype=np.int64)
    rank = np.repeat(np.arange(len(ranking)), [len(level) for level in ranking])
    better, worse = np.nonzero(rank[:, None] < rank[None, :])
    return np.stack([ids[better], ids[worse]], axis=1).reshape(-1, 2)


def _within(ids: np.ndarray, rank: np.ndarray, level_of: np.ndarray) -> bool:
    """Whether every pair one answer states (``ids`` at levels ``rank``, best first)
    is also stated by another, whose level of each policy is ``level_of`` (-1: not
    shown): then each level of the first lies wholly above the next one in the other."""
    other = level_of[ids]
    if (other < 0).any():
        return False
    n_levels = int(rank[-1]) + 1  # levels 0, 1, …: none empty
    lowest = np.full(n_levels, np.iinfo(np.int64).max)
    highest = np.full(n_levels, -1)
    np.minimum.at(lowest, rank, other)
    np.maximum.at(highest, rank, other)
    # Levels a < b of the first need every other-level of a below every one of b;
    # for consecutive levels that is highest[a] < lowest[a + 1], and it chains.
    return bool(np.all(highest[:-1] < lowest[1:]))


class PreferenceGraph:
    """Directed "is preferred to" graph over policies 0 … n−1."""

    def __init__(self, n: int = 0):
        self._adj = np.zeros((n, n), dtype=bool)
        self._closure: np.ndarray | None = None  # cached until the graph changes
        self._acyclic = False  # whether the cached closure is of a graph without cycles

    @property
    def n(self) -> int:
        return self._adj.shape[0]

    def grow(self, n: int) -> None:
        if n > self.n:
            adj = np.zeros((n, n), dtype=bool)
            adj[: self.n, : self.n] = self._adj
            if self._closure is not None:  # new nodes have no edges: pad, don't recompute
                closure = np.zeros((n, n), dtype=bool)
                closure[: self.n, : self.n] = self._closure
                closure.setflags(write=False)
                self._closure = closure
            self._adj = adj

    def add(self, ranking: Ranking) -> None:
        pairs = strict_pairs(ranking)
        if len(pairs):
            self.grow(int(pairs.max()) + 1)
            self._adj[pairs[:, 0], pairs[:, 1]] = True
            self._closure = self._extended(pairs)

    def _extended(self, pairs: np.ndarray) -> np.ndarray | None:
        """The cached closure with the edges ``pairs`` added (already in the graph),
        or None, to be computed again, where that does not hold or cost less.

        An edge a → b gives every policy that reaches a (and a) every one that b
        reaches (and b), and closes a cycle exactly when b already reaches a:
        cycles change which preferences count, so the closure is then left to
        :meth:`_compute_closure`.  The same matrix either way.
        """
        if self._closure is None or not self._acyclic or len(pairs) > EXTEND_AT_MOST:
            return None
        reach = self._closure.copy()
        for a, b in pairs.tolist():
            if reach[b, a]:
                return None
            if reach[a, b]:
                continue
            above = np.append(np.flatnonzero(reach[:, a]), a)
            below = np.append(np.flatnonzero(reach[b]), b)
            reach[np.ix_(above, below)] = True
        reach.setflags(write=False)
        return reach

    def add_all(self, rankings: Iterable[Ranking]) -> None:
        """Add many answers at once: the same graph as :meth:`add` one by one.

        An edge set does not depend on the order it is built in; what costs
        in :meth:`add` is numpy's overhead on one tiny answer after another
        (a restored learner has hundreds), so small answers are expanded in
        plain Python and the graph is written once.
        """
        small: list[tuple[int, int]] = []
        large = []
        for ranking in rankings:
            if len(ranking) == 2 and len(ranking[0]) == len(ranking[1]) == 1:
                small.append((ranking[0][0], ranking[1][0]))  # a pair query's answer
                continue
            sizes = [len(level) for level in ranking if level]
            if len(sizes) < 2:
                continue  # one level states no pair (and, as in add, grows nothing)
            if sum(sizes) > SMALL_ANSWER:
                ids = np.fromiter(chain.from_iterable(ranking), dtype=np.int64, count=sum(sizes))
                large.append((ids, np.repeat(np.arange(len(sizes)), sizes)))
                continue
            for i, level in enumerate(ranking):
                lower = [b for below in ranking[i + 1:] for b in below]
                small.extend((a, b) for a in level for b in lower)
        pairs = np.array(small, dtype=np.int64).reshape(-1, 2)
        top = max([int(pairs.max()) if len(pairs) else -1]
                  + [int(ids.max()) for ids, _ in large])
        if top < 0:
            return
        self.grow(top + 1)
        self._adj[pairs[:, 0], pairs[:, 1]] = True
        # An answer ranking the archive states all its n² pairs: written as one block
        # of the adjacency matrix (the same edges, without n² index pairs).  A
        # consistent expert's answers in archive mode each extend the one before,
        # so most blocks lie within a later one: those are not written again.
        # Later answers come first, so that each is checked against one written.
        # The level of each policy in the last two answers written.
        written: deque[np.ndarray] = deque(maxlen=2)
        for ids, rank in reversed(large):
            if any(_within(ids, rank, level_of) for level_of in written):
                continue
            block = np.ix_(ids, ids)
            self._adj[block] |= rank[:, None] < rank[None, :]
            level_of = np.full(top + 1, -1, dtype=np.int64)
            level_of[ids] = rank
            written.append(level_of)
        self._closure = None if large else self._extended(pairs)

    def cycles(self) -> list[list[int]]:
        """Groups of policies that the answers order in a circle, smallest id first."""
        if self._closure is not None and self._acyclic:
            return []  # the closure's own finding, kept as edges were added
        return [sorted(group) for group in self._components() if len(group) > 1]

    def _components(self) -> list[list[int]]:
        if self.n == 0:
            return []
        # Handed over as a sparse matrix: scipy's check of a dense one masks
        # every cell of it, ten times the search itself at a few hundred policies.
        count, labels = connected_components(sparse.csr_matrix(self._adj), directed=True,
                                             connection="strong")
        groups: list[list[int]] = [[] for _ in range(count)]
        for node, label in enumerate(labels):
            groups[label].append(node)
        return groups

    def closure(self) -> np.ndarray:
        """Boolean matrix R with R[a, b] iff a ≻ b follows from the consistent answers."""
        if self._closure is None:
            self._closure = self._compute_closure()
            self._closure.setflags(write=False)
        return self._closure

    def _compute_closure(self) -> np.ndarray:
        # Without cycles the closure of the whole graph is the answer; a pair of
        # policies reaching each other is what tells a cycle, and only then are
        # the components found and their edges left out.
        reach = self._reach(self._adj.copy())
        self._acyclic = not (reach & reach.T).any()
        if self._acyclic:
            return reach
        adj = self._adj.copy()
        for group in self.cycles():
            adj[np.ix_(group, group)] = False
        return self._reach(adj)

    @staticmethod
    def _reach(reach: np.ndarray) -> np.ndarray:
        """The transitive closure of an adjacency matrix (its own, cycles and all).

        One squaring closes most graphs of archive answers, each of which
        states every pair of its levels (it is tried on graphs with an edge in
        at least one of ``DENSE`` cells); what is left open, and the sparse
        graphs of pair answers, are closed by Warshall's algorithm on rows packed
        eight policies to a byte: a row that reaches k takes on what k
        reaches.  n steps of n / 8 bytes a row, against log2(path length)
        n^3 products of squaring.
        """
        n = reach.shape[0]
        if DENSE * np.count_nonzero(reach) >= n * n:
            step = reach | ((reach.astype(np.float32) @ reach.astype(np.float32)) > 0)
            if np.array_equal(step, reach):
                return reach
            reach = step
        packed = np.packbits(reach, axis=1)
        for k in range(n):
            rows = np.flatnonzero(packed[:, k >> 3] & (0x80 >> (k & 7)))
            if len(rows):
                packed[rows] |= packed[k]
        return np.unpackbits(packed, axis=1, count=n).astype(bool)

    def pairs(self) -> np.ndarray:
        """The constraint set C as (better, worse) rows, in a fixed order."""
        return np.argwhere(self.closure()).astype(np.int64)


def linear_extension(closure: np.ndarray, members: Sequence[int], top: int) -> list[int]:
    """Order ``members`` best first, consistently with ``closure``, with ``top`` first.

    In a transitive closure a policy beats a strict superset of what any policy
    it beats does, so sorting by the number of policies beaten respects every
    constraint; ties are broken by fewer known betters, then by id.
    """
    members = [int(m) for m in members if int(m) != top]
    idx = np.asarray(members, dtype=np.int64)
    beats = closure[np.ix_(idx, idx)].sum(axis=1) if len(idx) else np.zeros(0)
    beaten = closure[np.ix_(idx, idx)].sum(axis=0) if len(idx) else np.zeros(0)
    order = sorted(range(len(members)), key=lambda k: (-beats[k], beaten[k], members[k]))
    return [int(top)] + [members[k] for k in order]
