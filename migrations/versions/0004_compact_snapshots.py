"""Compact learner snapshots: version 2 states, J_t's weights only where they changed.

A version 1 snapshot holds the whole learner, every policy's parameters and
every answer included, and one is stored after every answer: a session's
snapshots grew with the square of its length.  A version 2 state leaves out
what the ``policies`` and ``answers`` tables keep, and the ``utility`` of a
snapshot whose query is at step s > 0 is left null (it is that of snapshot
seq − s).  The schema does not change.

Upgrade compacts every version 1 snapshot whose embedded parameters and
answers are exactly the tables' and whose archive order the answers give
again; any other is left as it is (version 1 still restores).  The text is
rewritten here, so that the conversion stays what it was when this revision
was written; the service checks the order's checksum again on every restore.
The freed space returns to the file system after ``VACUUM`` (SQLite) or
``VACUUM FULL`` (PostgreSQL), which are not run here: they lock the database.

Downgrade turns every version 2 snapshot back into version 1, restoring the
learner with the tables and saving it whole (J_t fitted again where needed),
and fills in every ``utility``: what revision 0003's code reads.

Revision ID: 0004
Revises: 0003

"""
import zlib
from collections.abc import Sequence

import numpy as np
import sqlalchemy as sa
from alembic import op


# revision identifiers, used by Alembic.
revision: str = '0004'
down_revision: str | Sequence[str] | None = '0003'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

snapshots = sa.table("snapshots", sa.column("session_id", sa.String), sa.column("seq", sa.Integer),
                     sa.column("state", sa.JSON), sa.column("summary", sa.JSON),
                     sa.column("utility", sa.JSON))
answers = sa.table("answers", sa.column("session_id", sa.String), sa.column("seq", sa.Integer),
                   sa.column("ranking", sa.JSON))
policies = sa.table("policies", sa.column("session_id", sa.String), sa.column("pid", sa.Integer),
                    sa.column("params", sa.JSON))
CHANGE = (sa.update(snapshots)
          .where(snapshots.c.session_id == sa.bindparam("sid"),
                 snapshots.c.seq == sa.bindparam("at"))
          .values(state=sa.bindparam("new_state"), utility=sa.bindparam("new_utility")))


def _session_ids(bind) -> list[str]:
    return list(bind.execute(sa.select(snapshots.c.session_id).distinct()).scalars())


def _log(bind, sid: str) -> tuple[list, list, list]:
    """A session's rankings, policies' parameters and snapshots, in order."""
    rankings = list(bind.execute(sa.select(answers.c.ranking).where(answers.c.session_id == sid)
                                 .order_by(answers.c.seq)).scalars())
    params = list(bind.execute(sa.select(policies.c.params).where(policies.c.session_id == sid)
                               .order_by(policies.c.pid)).scalars())
    rows = bind.execute(sa.select(snapshots.c.seq, snapshots.c.state, snapshots.c.summary,
                                  snapshots.c.utility)
                        .where(snapshots.c.session_id == sid).order_by(snapshots.c.seq)).all()
    return rankings, params, rows


def _order_crc(order) -> int:
    return zlib.crc32(np.asarray(order, dtype=np.int64).tobytes())


def _compact(state: dict) -> dict:
    """Learner.compact_state() of the learner that Learner.state_dict() saved as ``state``."""
    placement = state["placement"]
    return {
        "version": 2, "config": state["config"], "seed": state["seed"], "rng": state["rng"],
        "n_policies": len(state["params"]), "n_archive": state["n_archive"],
        "n_answers": len(state["answers"]), "n_comparisons": state["n_comparisons"],
        "sigma": state["sigma"], "alpha": state["alpha"], "best": state["best"],
        "improved": state["improved"],
        "placement": {"candidate": placement["candidate"], "top": placement["order"][0],
                      "lo": placement["lo"], "hi": placement["hi"], "step": placement["step"],
                      "order_crc": _order_crc(placement["order"])},
        "es": state["es"],
    }


def _order_again(rankings: list, n_policies: int, n_archive: int, top: int) -> list[int]:
    """The archive order the learner makes from these answers (see Learner._propose)."""
    from prefpolicy.core.answers.preferences import PreferenceGraph, linear_extension

    graph = PreferenceGraph(n_policies)
    graph.add_all(tuple(tuple(level) for level in answer) for answer in rankings)
    return linear_extension(graph.closure(), range(n_archive), top)


def upgrade() -> None:
    bind = op.get_bind()
    for sid in _session_ids(bind):
        rankings, params, rows = _log(bind, sid)
        seqs = {row.seq for row in rows}
        orders: dict[tuple, list[int]] = {}
        changes = []
        for seq, state, summary, utility in rows:
            if state.get("version") != 1:
                continue
            step = state["placement"]["step"]
            order = state["placement"]["order"]
            if state["params"] != params[: len(state["params"])] or \
                    state["answers"] != rankings[:seq] or not order:
                continue
            # One order per placement: all its snapshots share it.
            key = (seq - step, len(state["params"]), state["n_archive"], order[0])
            if key not in orders:
                orders[key] = _order_again(rankings[: seq - step], *key[1:])
            if orders[key] != order:
                continue
            keep = summary["query"]["step"] == 0 or seq - summary["query"]["step"] not in seqs
            changes.append({"sid": sid, "at": seq, "new_state": _compact(state),
                            "new_utility": utility if keep else None})
        if changes:
            bind.execute(CHANGE, changes)


def downgrade() -> None:
    from prefpolicy.core.learn.learner import Learner

    bind = op.get_bind()
    for sid in _session_ids(bind):
        rankings, params, rows = _log(bind, sid)
        shown = {seq: utility for seq, _, _, utility in rows}
        fitted: dict[int, object] = {}  # J_t by the snapshot of its fit: one fit per placement
        changes = []
        for seq, state, summary, utility in rows:
            fit = seq - summary["query"]["step"]
            if state.get("version") == 1:
                continue
            if fit in fitted:
                state = {**state, "utility": fitted[fit]}
            full = Learner.from_state(state, params=params, answers=rankings).state_dict()
            fitted[fit] = full["utility"]
            changes.append({"sid": sid, "at": seq, "new_state": full,
                            "new_utility": utility if utility is not None else shown.get(fit)})
        if changes:
            bind.execute(CHANGE, changes)
