"""Emulated experts: the paper's oracle and noisy experts after B-Pref (Lee et al. 2021).

Every expert answers any query mode the same way a person does: it receives a
:class:`~prefpolicy.core.answers.queries.Query` (the shown policies and their
trajectories) and returns a ranking, best first, as a tuple of levels of tied
policy ids.  The learner never knows which kind of expert answered.

All judge by the paper's criterion, the trajectory's score (the largest tumor
or toxicity over the treatment, lower is better), or for ``myopic`` a version
of it that weighs later months more; the survival curve is ignored.

=============  ===========  ==================================================
kind           parameter    behaviour
=============  ===========  ==================================================
``oracle``     —            exact order, ties only for equal scores
``stochastic`` beta=10      Plackett–Luce with weights exp(−β·score); on a
                            pair this is Bradley–Terry with rationality β
``mistake``    epsilon=0.1  exact order, then each adjacent pair swapped with
                            probability ε (on a pair: a flip with prob. ε)
``equal``      delta=0.1    exact order, but scores within δ of a level's
                            best are tied with it
``myopic``     gamma=0.9    exact order of max_t γ^(H−t)·max(M_t, W_t): month
                            t counts less the further it lies from the end
``skip``       threshold=3  exact order, but declines (ties everything) when
                            every shown policy scores above the threshold
=============  ===========  ==================================================

``myopic`` and ``skip`` follow B-Pref's teachers of the same names: one that
weighs recent steps more, one that declines to compare when both are bad.

A cohort's treatment is judged by its ``criterion`` (every kind but ``myopic``
takes one): ``mean`` (the default), the mean of its patients' scores; ``worst``,
the worst patient's; ``cvar20``, the mean of the worst fifth of them (see
:meth:`~prefpolicy.core.sim.cancer.Trajectory.criterion_score`). For one patient the
three are the same.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from ..sim.cancer import CRITERIA
from .preferences import Ranking
from .queries import Query

EXPERT_KINDS = ("oracle", "stochastic", "mistake", "equal", "myopic", "skip")


class Expert(Protocol):
    def answer(self, query: Query) -> Ranking: ...


def _scores(query: Query, criterion: str = "mean") -> np.ndarray:
    return np.array([float(t.criterion_score(criterion)) for t in query.trajectories])


def _levels(ids: list[int], scores: np.ndarray, delta: float) -> Ranking:
    """Group ids (already sorted best first) into levels within ``delta`` of their head."""
    levels: list[list[int]] = []
    head = None
    for pid, s in zip(ids, scores, strict=True):
        if head is not None and s - head <= delta:
            levels[-1].append(pid)
        else:
            levels.append([pid])
            head = s
    return tuple(tuple(level) for level in levels)


def _true_order(query: Query, scores: np.ndarray | None = None,
                criterion: str = "mean") -> tuple[list[int], np.ndarray]:
    scores = _scores(query, criterion) if scores is None else scores
    order = np.argsort(scores, kind="stable")
    return [query.policies[i] for i in order], scores[order]


class OracleExpert:
    """The paper's emulated expert: prefers the lower score, exactly."""

    def __init__(self, criterion: str = "mean"):
        self.criterion = criterion

    def answer(self, query: Query) -> Ranking:
        ids, scores = _true_order(query, criterion=self.criterion)
        return _levels(ids, scores, 0.0)


class EqualExpert:
    """Ties policies whose scores differ by less than ``delta``.

    Parameters
    ----------
    delta : float, default=0.1
    """

    def __init__(self, delta: float = 0.1, criterion: str = "mean"):
        if not delta >= 0:
            raise ValueError(f"delta must be ≥ 0, got {delta!r}")
        self.delta = float(delta)
        self.criterion = criterion

    def answer(self, query: Query) -> Ranking:
        ids, scores = _true_order(query, criterion=self.criterion)
        # Strictly less than δ apart ties; nextafter turns "≤" into "<".
        return _levels(ids, scores, np.nextafter(self.delta, -np.inf) if self.delta > 0 else 0.0)


class StochasticExpert:
    """Plackett–Luce answers with rationality ``beta`` (large β → the oracle).

    Parameters
    ----------
    beta : float, default=10.0
    rng : numpy.random.Generator
    """

    def __init__(self, beta: float = 10.0, criterion: str = "mean", *,
                 rng: np.random.Generator):
        if not beta >= 0:
            raise ValueError(f"beta must be ≥ 0, got {beta!r}")
        self.beta = float(beta)
        self.criterion = criterion
        self.rng = rng

    def answer(self, query: Query) -> Ranking:
        scores = _scores(query, self.criterion)
        # Gumbel-max: sorting utilities plus Gumbel noise samples Plackett–Luce.
        keys = -self.beta * scores + self.rng.gumbel(size=len(scores))
        order = np.argsort(-keys, kind="stable")
        return tuple((query.policies[i],) for i in order)


class MistakeExpert:
    """The exact order with each adjacent pair swapped with probability ``epsilon``.

    Parameters
    ----------
    epsilon : float, default=0.1
    rng : numpy.random.Generator
    """

    def __init__(self, epsilon: float = 0.1, criterion: str = "mean", *,
                 rng: np.random.Generator):
        if not 0 <= epsilon <= 1:
            raise ValueError(f"epsilon must lie in [0, 1], got {epsilon!r}")
        self.epsilon = float(epsilon)
        self.criterion = criterion
        self.rng = rng

    def answer(self, query: Query) -> Ranking:
        levels = [list(level) for level in OracleExpert(self.criterion).answer(query)]
        flips = self.rng.random(max(len(levels) - 1, 0)) < self.epsilon
        for k in np.flatnonzero(flips):
            levels[k], levels[k + 1] = levels[k + 1], levels[k]
        return tuple(tuple(level) for level in levels)


class MyopicExpert:
    """Judges by max_t γ^(H−t)·max(M_t, W_t), t = 0 … H: the last months weigh most.

    Parameters
    ----------
    gamma : float, default=0.9
        In (0, 1]; 1 is the oracle.
    """

    def __init__(self, gamma: float = 0.9):
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma must lie in (0, 1], got {gamma!r}")
        self.gamma = float(gamma)

    def answer(self, query: Query) -> Ranking:
        scores = []
        for t in query.trajectories:
            worst = np.maximum(np.asarray(t.tumor), np.asarray(t.toxicity))
            weights = self.gamma ** np.arange(len(worst) - 1, -1, -1, dtype=float)
            scores.append(float((weights * worst).max()))
        ids, ordered = _true_order(query, np.asarray(scores))
        return _levels(ids, ordered, 0.0)


class SkipExpert:
    """The oracle, except that it declines when every shown policy scores above ``threshold``.

    Declining is an answer that ties every shown policy: it adds no preference.

    Parameters
    ----------
    threshold : float, default=3.0
    """

    def __init__(self, threshold: float = 3.0, criterion: str = "mean"):
        if not np.isfinite(threshold):
            raise ValueError(f"threshold must be a finite number, got {threshold!r}")
        self.threshold = float(threshold)
        self.criterion = criterion

    def answer(self, query: Query) -> Ranking:
        if _scores(query, self.criterion).min() > self.threshold:
            return (tuple(query.policies),)
        return OracleExpert(self.criterion).answer(query)


PARAMETERS = {"oracle": {}, "stochastic": {"beta": 10.0}, "mistake": {"epsilon": 0.1},
              "equal": {"delta": 0.1}, "myopic": {"gamma": 0.9}, "skip": {"threshold": 3.0}}


def expert_spec(spec: Mapping[str, Any] | str | None) -> dict[str, Any]:
    """The full spec of an emulated expert, its parameter filled with the default.

    Stored sessions keep this form, so the value in force can always be shown.
    """
    spec = {"kind": spec} if isinstance(spec, str) else dict(spec or {"kind": "oracle"})
    kind = spec.pop("kind", "oracle")
    if kind not in PARAMETERS:
        raise ValueError(f"unknown expert {kind!r}; expected one of {', '.join(EXPERT_KINDS)}")
    if "criterion" in spec:  # kept only where given: stored specs keep their form
        if kind == "myopic":
            raise ValueError("expert 'myopic' judges by its own discounted peak and takes "
                             "no criterion")
        if spec["criterion"] not in CRITERIA:
            raise ValueError(f"unknown criterion {spec['criterion']!r}; choose from "
                             f"{', '.join(CRITERIA)}")
    extra = sorted(set(spec) - set(PARAMETERS[kind]) - {"criterion"})
    if extra:
        raise ValueError(f"expert {kind!r} takes no parameter {extra[0]!r}")
    return {"kind": kind, **PARAMETERS[kind], **spec}


def make_expert(spec: Mapping[str, Any] | str | None, rng: np.random.Generator) -> Expert:
    """Build an expert from ``{"kind": …, <parameter>: …}`` (or a bare kind name)."""
    params = expert_spec(spec)
    kind = params.pop("kind")
    if kind == "oracle":
        return OracleExpert(**params)
    if kind == "equal":
        return EqualExpert(**params)
    if kind == "stochastic":
        return StochasticExpert(**params, rng=rng)
    if kind == "myopic":
        return MyopicExpert(**params)
    if kind == "skip":
        return SkipExpert(**params)
    return MistakeExpert(**params, rng=rng)
