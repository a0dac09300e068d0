"""Saving a :class:`~prefpolicy.core.learn.learner.Learner` as plain data and restoring it.

A saved state is the learner's explicit state: its config and seed, its generator's
state, the loop's :class:`~prefpolicy.core.learn.state.LearnerState`, J_t's weights and
the proposer's own (``"es"``).  Two forms.  Version 1 (:func:`full_state`) is the whole
state, every policy's parameters and every answer included.  Version 2
(:func:`compact_state`) leaves out what grows with the run, for a caller that keeps the
parameters and the answers anyway, append-only (the service's ``policies`` and
``answers`` tables): its size does not depend on the run's length, so one kept after
every answer adds up to linear storage.  Both restore (:func:`restore`) to a learner
that continues bit for bit as the original would.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..answers import queries
from ..answers.preferences import linear_extension
from .state import LearnerState, Second

__all__ = ["FULL_STATE_VERSION", "STATE_VERSION", "compact_state", "contents", "full_state",
           "second_dict", "second_from",
           "identity", "restore"]
from ..sim.policy import N_PARAMS
from .config import LearnerConfig
from .run import Run

FULL_STATE_VERSION = 1
STATE_VERSION = 2
# A compact state without J_t: fit it again (None is a J_t, the one before any constraint).
_REFIT = object()


def full_state(learner: Run, proposer: dict[str, Any]) -> dict[str, Any]:
    """Everything needed to continue the run, as JSON-compatible plain data (version 1);
    ``proposer``: what the proposer owns (its snapshot)."""
    state, model = learner.state, learner.utility_model
    model.ensure(learner.demos.features)
    return {
        "version": FULL_STATE_VERSION,
        "config": learner.config.to_dict(),
        "seed": learner.seed,
        "rng": learner.rng.bit_generator.state,
        "params": learner.demos.params.tolist(),
        "n_archive": state.n_archive,
        "answers": [[list(level) for level in answer] for answer in state.answers],
        **_experts(state),
        "n_comparisons": state.n_comparisons,
        "sigma": state.sigma,
        "alpha": state.alpha,
        "best": state.best,
        "improved": state.improved,
        "placement": _placement(state).to_dict(),
        "utility": None if model.weights_ is None else model.weights_.tolist(),
        "es": proposer,
    }


def compact_state(learner: Run, proposer: dict[str, Any]) -> dict[str, Any]:
    """:func:`full_state` without what grows with the run, for a caller that keeps the
    policies' parameters and the answers anyway (append-only, by id and in order).

    Its size does not depend on the run's length: the parameters and the answers are
    left out (:func:`restore` takes them apart), and so is what follows from them.  The
    placement's archive order is the order of the archive when the candidate was
    proposed, with the best of then first; J_t is what its last fit gave, a
    deterministic fit, and is refitted only if read.
    """
    state = learner.state
    placement = _placement(state)
    return {
        "version": STATE_VERSION,
        "config": learner.config.to_dict(),
        "seed": learner.seed,
        "rng": learner.rng.bit_generator.state,
        "n_policies": len(learner.demos),
        "n_archive": state.n_archive,
        "n_answers": len(state.answers),
        **({"n_seconds": len(state.seconds)} if state.seconds else {}),
        "n_comparisons": state.n_comparisons,
        "sigma": state.sigma,
        "alpha": state.alpha,
        "best": state.best,
        "improved": state.improved,
        "placement": {"candidate": placement.candidate, "top": placement.order[0],
                      "lo": placement.lo, "hi": placement.hi, "step": placement.step,
                      "order_crc": _order_crc(placement.order)},
        "es": proposer,
    }


def contents(saved: Mapping[str, Any], params: Sequence[Any] | None = None,
             answers: Sequence[Any] | None = None) -> tuple[Sequence[Any], Sequence[Any]]:
    """The policies' parameters and the answers of a saved state: its own (version 1), or
    as many of ``params`` and ``answers`` as it counts (version 2, which needs them);
    ValueError for a state of another version or that does not fit them."""
    version = saved.get("version")
    if version == FULL_STATE_VERSION:
        params, answers = saved["params"], saved["answers"]
    elif version == STATE_VERSION:
        if params is None or answers is None:
            raise ValueError("a compact learner state needs the params and the answers")
        params = params[: saved["n_policies"]]
        answers = answers[: saved["n_answers"]]
        if len(params) != saved["n_policies"] or len(answers) != saved["n_answers"]:
            raise ValueError(f"the learner state has {saved['n_policies']} policies and "
                             f"{saved['n_answers']} answers; got {len(params)} and "
                             f"{len(answers)}")
    else:
        raise ValueError(f"unsupported learner state version {version!r}")
    return params, answers


def identity(saved: Mapping[str, Any]) -> tuple[LearnerConfig, int]:
    """The config and the seed of a saved state."""
    return LearnerConfig.from_dict(saved["config"]), int(saved["seed"])


def _experts(state: LearnerState) -> dict[str, Any]:
    """Who gave each answer, where anyone was named, and the second opinions, where
    there are any: a run of one unnamed expert saves what it saved before panels."""
    out: dict[str, Any] = {}
    if any(e is not None for e in state.experts):
        out["experts"] = list(state.experts)
    if state.seconds:
        out["seconds"] = [second_dict(s) for s in state.seconds]
    return out


def second_dict(second: Second) -> dict[str, Any]:
    """A second opinion as plain data."""
    return {"of": second.of, "at": second.at,
            "ranking": [list(level) for level in second.ranking], "expert": second.expert}


def second_from(data: Mapping[str, Any] | Second) -> Second:
    """A second opinion from :func:`second_dict`'s data (or itself)."""
    if isinstance(data, Second):
        return data
    return Second(int(data["of"]), int(data["at"]),
                  tuple(tuple(int(p) for p in level) for level in data["ranking"]),
                  None if data.get("expert") is None else str(data["expert"]))


def restore(learner: Run, saved: Mapping[str, Any], params: Sequence[Any],
            answers: Sequence[Any], experts: Sequence[str | None] | None = None,
            seconds: Sequence[Any] | None = None) -> None:
    """Make ``learner``, assembled from :func:`identity` and with no draw made, the one
    :func:`full_state` or :func:`compact_state` saved, with its :func:`contents`; who
    gave each answer and the second opinions are a full state's own, else ``experts``
    (None: no one named) and ``seconds`` (as many as it counts).

    A compact state may carry ``"utility"`` as a full state does, J_t exactly; else J_t
    is fitted again when first read.  What the proposer owns (``saved["es"]``) is the
    caller's to give back to it.
    """
    version = saved["version"]
    learner.rng = np.random.default_rng()
    learner.rng.bit_generator.state = saved["rng"]
    demos = learner.demos
    demos.append(np.asarray(params, dtype=float).reshape(-1, N_PARAMS))
    state = learner.state = LearnerState(
        sigma=float(saved["sigma"]), alpha=float(saved["alpha"]), best=int(saved["best"]),
        answers=[tuple(map(tuple, a)) for a in answers],
        experts=_named(saved.get("experts", experts), len(answers)),
        seconds=_seconds(saved, seconds),
        n_comparisons=int(saved["n_comparisons"]), n_archive=int(saved["n_archive"]),
        improved=bool(saved["improved"]))
    model = learner.utility_model
    if version == FULL_STATE_VERSION:
        demos.graph.add_all(state.answers)
        state.placement = queries.Placement.from_dict(saved["placement"])
        utility = saved["utility"]
    else:
        _restore_placement(learner, saved["placement"])
        utility = saved.get("utility", _REFIT)
    if utility is not _REFIT:
        model.weights_ = None if utility is None else np.asarray(utility, dtype=float)


def _seconds(saved: Mapping[str, Any], given: Sequence[Any] | None) -> list[Second]:
    """A saved state's second opinions: a full state's own, else the first of ``given``
    that a compact state counts."""
    if saved["version"] == FULL_STATE_VERSION:
        return [second_from(s) for s in saved.get("seconds", [])]
    n = int(saved.get("n_seconds", 0))
    found = [second_from(s) for s in (given or [])[:n]]
    if len(found) != n:
        raise ValueError(f"the learner state has {n} second opinions; got {len(found)}")
    return found


def _named(experts: Sequence[str | None] | None, n: int) -> list[str | None]:
    """The experts of ``n`` answers: as given (the first ``n``), or None for each."""
    if experts is None:
        return [None] * n
    named = [None if e is None else str(e) for e in experts[:n]]
    if len(named) != n:
        raise ValueError(f"the learner state has {n} answers; got experts for {len(named)}")
    return named


def _restore_placement(learner: Run, saved: Mapping[str, Any]) -> None:
    """The graph, the open placement and what J_t's last fit saw, from a compact state.

    The candidate was proposed, and J_t last fitted, after all answers but the ``step``
    of the open placement; the archive's order was then made from the graph of those
    answers with the best of then first, exactly as the learner's proposal does.
    """
    state, demos, model = learner.state, learner.demos, learner.utility_model
    step = int(saved["step"])
    proposed = len(state.answers) - step
    demos.graph.add_all(state.answers[:proposed])
    order = tuple(linear_extension(demos.closure(), range(state.n_archive),
                                   int(saved["top"])))
    if _order_crc(order) != saved["order_crc"]:
        raise ValueError("the learner state does not fit these answers: the archive's "
                         "order it was saved with differs")
    state.placement = queries.Placement(int(saved["candidate"]), order, int(saved["lo"]),
                                        int(saved["hi"]), step)
    model.weights_ = None
    if model.fits and state.n_archive > 1:
        pairs = demos.graph.pairs()
        n = state.n_archive
        model.pending = (n, pairs[(pairs < n).all(axis=1)], state.answers[:proposed])
    demos.graph.add_all(state.answers[proposed:])


def _placement(state: LearnerState) -> queries.Placement:
    assert state.placement is not None  # opened by every proposal
    return state.placement


def _order_crc(order: Sequence[int]) -> int:
    """A checksum of an archive order, to tell that one made again is the one saved."""
    return zlib.crc32(np.asarray(order, dtype=np.int64).tobytes())
