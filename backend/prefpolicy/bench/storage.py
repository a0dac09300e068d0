"""How much a session's snapshots take in the database, and how long a restore takes;
never asserted in tests.

``snapshot_bytes`` grows one real session through the service, on a temporary
SQLite file, with the session's emulated oracle expert answering (``auto``,
one transaction per answer, as the API does).  At each size it reports the
characters of all stored snapshots (their JSON texts: state, summary and
utility) and the time to rebuild the learner after the latest answer exactly
as a request does (read the latest snapshot and what it refers to, restore).
"""

from __future__ import annotations

import tempfile
import time
import warnings
from collections.abc import Sequence

from ..server.threads import one_thread
from ..service.records import learner_after
from ..service.sessions import Service
from ..store import Database, upgrade
from .timing import median_seconds

USER = "bench"
RESTORE_REPEATS = 7


def _restore_seconds(service: Service, sid: str, repeats: int) -> float:
    def once() -> None:
        with service.db.read() as repo:
            row = repo.session(USER, sid)
            learner_after(repo, row, repo.n_answers(sid))

    once()  # untimed: lazy imports and first-call set-up
    return median_seconds(once, repeats)


def snapshot_bytes(sizes: Sequence[int] = (40, 400), method: str = "ppl-ei",
                   query_mode: str = "pair", seed: int = 0,
                   settings: dict | None = None) -> list[dict]:
    """Total snapshot characters and restore time of one session at each number of answers."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp, one_thread(), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        url = f"sqlite:///{tmp}/bench.sqlite"
        upgrade(url)
        db = Database(url)
        try:
            service = Service(db)
            sid = service.create_session(
                USER, name="storage", patient={}, horizon=12, method=method,
                query_mode=query_mode, seed=seed, settings=settings or {},
                expert={"kind": "emulated", "noise": {"kind": "oracle"}})["id"]
            given, start = 0, time.perf_counter()
            for size in sorted(set(sizes)):
                while given < size:
                    service.auto(USER, sid, 1)
                    given += 1
                grown = time.perf_counter() - start
                with db.read() as repo:
                    total = repo.snapshot_bytes(sid)
                    policies = repo.n_policies(sid)
                rows.append({"method": method, "query_mode": query_mode, "answers": size,
                             "policies": policies, "snapshot_bytes": total,
                             "bytes_per_answer": total / (size + 1),
                             "restore_seconds": _restore_seconds(service, sid, RESTORE_REPEATS),
                             "grow_seconds": grown})
        finally:
            db.dispose()
    for row in rows:
        row["ratio_to_smallest"] = row["snapshot_bytes"] / rows[0]["snapshot_bytes"]
    return rows


def markdown(rows: Sequence[dict]) -> str:
    first = rows[0]
    lines = [f"One {first['method']} session in {first['query_mode']} mode answered by its "
             "emulated oracle through the service, on a temporary SQLite file: the characters of "
             "every stored snapshot (state, summary, J_t's weights), and the median time to "
             "rebuild the learner after the latest answer as a request does.", "",
             "| answers | policies | snapshot bytes | × the smallest | bytes per answer "
             "| restore ms |", "|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row['answers']} | {row['policies']} | {row['snapshot_bytes']:,} | "
                     f"{row['ratio_to_smallest']:.2f} | {row['bytes_per_answer']:,.0f} | "
                     f"{row['restore_seconds'] * 1e3:.1f} |")
    return "\n".join(lines)
