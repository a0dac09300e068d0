"""The learner each session's last answer left, kept by the process that computed it.

A request otherwise rebuilds its learner from the latest snapshot and the
log: at 400 policies that is a third of an answer's time, and ``auto``
rebuilds it for every answer it gives.  A learner told the log's answers is
the learner restored from it (``tests/core/learn/test_learner.py`` checks that a
restored learner continues exactly as one that was never saved), so the one
that computed answer n serves answer n + 1, if the log is still the one it
wrote: the entry is keyed by the log's version (its length, the last
answer's row and time, as the optimistic write checks), and taken out of the
cache while in use, so that a request that fails part-way leaves none behind.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from ..core.learn.learner import Learner

__all__ = ["LearnerCache"]

# What a server process keeps at most: learners of this many sessions, of this
# many policies in all (a learner holds about 17 kB per policy: 6.7 MB at 400,
# so about 100 MB in all), the least recently used going first.
SIZE = 64
POLICIES = 6_000


class LearnerCache:
    """Learners by session, each with the version of the log it was told."""

    def __init__(self, size: int = SIZE, policies: int = POLICIES):
        self.size, self.policies = size, policies
        self._items: OrderedDict[str, tuple[tuple, Learner]] = OrderedDict()
        self._held = 0  # policies of the learners kept
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def take(self, sid: str, version: tuple) -> Learner | None:
        """The learner of ``sid`` if it was told exactly the log of ``version``; it
        leaves the cache either way."""
        with self._lock:
            kept = self._items.pop(sid, None)
            if kept is not None:
                self._held -= _weight(kept[1])
            if kept is not None and kept[0] == version:
                self.hits += 1
                return kept[1]
            self.misses += 1
            return None

    def put(self, sid: str, version: tuple, learner: Learner) -> None:
        if self.size <= 0 or _weight(learner) > self.policies:
            return
        with self._lock:
            old = self._items.pop(sid, None)
            if old is not None:
                self._held -= _weight(old[1])
            self._items[sid] = (version, learner)
            self._held += _weight(learner)
            while len(self._items) > self.size or self._held > self.policies:
                _, (_, dropped) = self._items.popitem(last=False)
                self._held -= _weight(dropped)


def _weight(learner: Learner) -> int:
    """The policies a learner holds: the archive and the open candidate."""
    return learner.n_calls + 1
