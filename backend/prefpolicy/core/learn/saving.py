"""Saving a :class:`~prefpolicy.core.learn.learner.Learner` as plain data and restoring it.

Two forms.  Version 1 (:meth:`Saving.state_dict`) is the whole state, every
policy's parameters and every answer included.  Version 2
(:meth:`Saving.compact_state`) leaves out what grows with the run, for a
caller that keeps the parameters and the answers anyway, append-only (the
service's ``policies`` and ``answers`` tables): its size does not depend on the
run's length, so one kept after every answer adds up to linear storage.
Both restore (:meth:`Saving.from_state`) to a learner that continues bit for
bit as the original would.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence

import numpy as np

from ..answers import queries
from ..answers.preferences import linear_extension
from ..sim.policy import N_PARAMS
from .config import LearnerConfig

FULL_STATE_VERSION = 1
STATE_VERSION = 2
# A compact state without J_t: fit it again (None is a J_t, the one before any constraint).
_REFIT = object()


class Saving:
    """The saving and restoring methods of :class:`~prefpolicy.core.learn.learner.Learner`."""

    def state_dict(self) -> dict:
        """Everything needed to continue the run, as JSON-compatible plain data."""
        self._ensure_utility()
        return {
            "version": FULL_STATE_VERSION,
            "config": self.config.to_dict(),
            "seed": self.seed,
            "rng": self._rng.bit_generator.state,
            "params": self._params.tolist(),
            "n_archive": self._n_archive,
            "answers": [[list(level) for level in answer] for answer in self.answers],
            "n_comparisons": self.n_comparisons,
            "sigma": self.sigma,
            "alpha": self.alpha,
            "best": self.best,
            "improved": self._improved,
            "placement": self._placement.to_dict(),
            "utility": None if self._utility is None else self._utility.tolist(),
            "es": {"queue": self._es_queue.tolist(), "improved": self._es_improved},
        }

    def compact_state(self) -> dict:
        """:meth:`state_dict` without what grows with the run, for a caller that keeps
        the policies' parameters and the answers anyway (append-only, by id and in order).

        Its size does not depend on the run's length: the parameters and the
        answers are left out (:meth:`from_state` takes them apart), and so is
        what follows from them.  The placement's archive order is the order of
        the archive when the candidate was proposed, with the best of then
        first; J_t is what its last fit gave, a deterministic fit, and is
        refitted only if read.
        """
        placement = self._placement
        return {
            "version": STATE_VERSION,
            "config": self.config.to_dict(),
            "seed": self.seed,
            "rng": self._rng.bit_generator.state,
            "n_policies": len(self._params),
            "n_archive": self._n_archive,
            "n_answers": len(self.answers),
            "n_comparisons": self.n_comparisons,
            "sigma": self.sigma,
            "alpha": self.alpha,
            "best": self.best,
            "improved": self._improved,
            "placement": {"candidate": placement.candidate, "top": placement.order[0],
                          "lo": placement.lo, "hi": placement.hi, "step": placement.step,
                          "order_crc": _order_crc(placement.order)},
            "es": {"queue": self._es_queue.tolist(), "improved": self._es_improved},
        }

    @classmethod
    def from_state(cls, state: Mapping, *, params: Sequence | None = None,
                   answers: Sequence | None = None):
        """Rebuild a learner from :meth:`state_dict` or :meth:`compact_state` output.

        A compact state (version 2) needs ``params``, the policies' parameters by
        id, and ``answers``, the answers in order; of each, only as many as the
        state counts are used.  It may carry ``"utility"`` as :meth:`state_dict`
        does, J_t exactly; else J_t is fitted again when first read.
        """
        version = state.get("version")
        if version == FULL_STATE_VERSION:
            params, answers = state["params"], state["answers"]
        elif version == STATE_VERSION:
            if params is None or answers is None:
                raise ValueError("a compact learner state needs the params and the answers")
            params = params[: state["n_policies"]]
            answers = answers[: state["n_answers"]]
            if len(params) != state["n_policies"] or len(answers) != state["n_answers"]:
                raise ValueError(f"the learner state has {state['n_policies']} policies and "
                                 f"{state['n_answers']} answers; got {len(params)} and "
                                 f"{len(answers)}")
        else:
            raise ValueError(f"unsupported learner state version {version!r}")
        self = cls.__new__(cls)
        self.config = LearnerConfig.from_dict(state["config"])
        self.seed = int(state["seed"])
        self._setup()
        self._rng = np.random.default_rng()
        self._rng.bit_generator.state = state["rng"]
        self._append(np.asarray(params, dtype=float).reshape(-1, N_PARAMS))
        self._n_archive = int(state["n_archive"])
        self.answers = [tuple(map(tuple, a)) for a in answers]
        self.n_comparisons = int(state["n_comparisons"])
        self.sigma, self.alpha = float(state["sigma"]), float(state["alpha"])
        self.best = int(state["best"])
        self._improved = bool(state["improved"])
        self._pending_fit = None
        if version == FULL_STATE_VERSION:
            self._graph.add_all(self.answers)
            self._placement = queries.Placement.from_dict(state["placement"])
            utility = state["utility"]
        else:
            self._restore_placement(state["placement"])
            utility = state.get("utility", _REFIT)
        if utility is not _REFIT:
            self._utility = None if utility is None else np.asarray(utility, dtype=float)
        self._posterior = None  # refitted by the next placement, before it is needed
        self._recommendation = None  # drawn again when read: the same figures
        self._es_queue = np.asarray(state["es"]["queue"], dtype=float).reshape(-1, N_PARAMS)
        self._es_improved = bool(state["es"]["improved"])
        return self

    def _restore_placement(self, saved: Mapping) -> None:
        """The graph, the open placement and what J_t's last fit saw, from a compact state.

        The candidate was proposed, and J_t last fitted, after all answers but
        the ``step`` of the open placement; the archive's order was then made
        from the graph of those answers with the best of then first, exactly
        as :meth:`_propose` does.
        """
        step = int(saved["step"])
        proposed = len(self.answers) - step
        self._graph.add_all(self.answers[:proposed])
        order = tuple(linear_extension(self._graph_closure(), range(self._n_archive),
                                       int(saved["top"])))
        if _order_crc(order) != saved["order_crc"]:
            raise ValueError("the learner state does not fit these answers: the archive's "
                             "order it was saved with differs")
        self._placement = queries.Placement(int(saved["candidate"]), order, int(saved["lo"]),
                                            int(saved["hi"]), step)
        self._utility = None
        if self.config.method != "es" and self._n_archive > 1:
            pairs = self._graph.pairs()
            n = self._n_archive
            self._pending_fit = (n, pairs[(pairs < n).all(axis=1)], self.answers[:proposed])
        self._graph.add_all(self.answers[proposed:])




def _order_crc(order: Sequence[int]) -> int:
    """A checksum of an archive order, to tell that one made again is the one saved."""
    return zlib.crc32(np.asarray(order, dtype=np.int64).tobytes())
