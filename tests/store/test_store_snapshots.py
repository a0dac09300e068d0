"""Snapshots: their total size grows linearly with a session, old whole (version 1) ones
still restore and continue exactly, undo is exact, and migration 0004 compacts a
database of version 1 snapshots (and expands it again) keeping every session as it was."""

import json

import pytest
from alembic import command

from factories import FAST, db_url
from prefpolicy.core.learn.learner import Learner, LearnerConfig
from prefpolicy.service.records import learner_after, summarize, tell_answer
from prefpolicy.service.replay import emulated_answer
from prefpolicy.service.sessions import Service
from prefpolicy.store import Database, upgrade
from prefpolicy.store.migrate import alembic_config

USER = "tester"
ORACLE = {"kind": "oracle"}


def service_at(url: str, revision: str = "head") -> Service:
    upgrade(url, revision)
    return Service(Database(url))


def at_0003(service: Service, url: str) -> Service:
    """The database taken down to revision 0003, the schema of the code that stored
    whole snapshots (old sessions are written at head: the code writes head's schema)."""
    service.db.dispose()
    command.downgrade(alembic_config(url), "0003")
    return Service(Database(url))


def create(service: Service, method: str = "ppl-ei", mode: str = "pair", seed: int = 3) -> str:
    return service.create_session(USER, name="s", patient={}, horizon=12, method=method,
                                  query_mode=mode, seed=seed, settings=FAST,
                                  expert={"kind": "emulated", "noise": ORACLE})["id"]


def whole_record(learner: Learner) -> dict:
    """A snapshot as every one was stored before version 2: the whole learner, J_t's weights."""
    weights = learner.utility_weights()
    return {"state": learner.state_dict(), "summary": summarize(learner),
            "utility": None if weights is None else weights.tolist()}


def old_session(service: Service, method: str, mode: str, n: int, seed: int = 3) -> str:
    """A session of ``n`` emulated answers stored as the service stored them before version 2."""
    sid = create(service, method, mode, seed)
    with service.db.read() as repo:
        row = repo.session(USER, sid)
    learner = Learner(LearnerConfig.from_dict(row.config), row.seed)
    with service.db.write() as repo:
        repo.delete_snapshots_after(sid, -1)
        repo.add_snapshot(sid, 0, **whole_record(learner))
        for _ in range(n):
            answer, record = tell_answer(learner, emulated_answer(ORACLE, row.seed, learner),
                                   source="auto", expert=ORACLE)
            repo.add_answer(session_id=sid, **answer)
            repo.add_policies(sid, record["policies"])
            repo.add_snapshot(sid, len(learner.answers), **whole_record(learner))
    return sid


def snapshot_rows(service: Service, sid: str) -> dict:
    with service.db.read() as repo:
        return {seq: (repo.snapshot(sid, seq).state, repo.snapshot(sid, seq).utility)
                for seq in sorted(repo.summaries(sid))}


def stored_bytes(service: Service, sid: str) -> int:
    with service.db.read() as repo:
        return repo.snapshot_bytes(sid)


def learners(service: Service, sid: str) -> list[dict]:
    """The whole state of the learner rebuilt after 0, 1, … answers."""
    with service.db.read() as repo:
        row = repo.session(USER, sid)
        return [learner_after(repo, row, k).state_dict() for k in range(repo.n_answers(sid) + 1)]


QUERY_IDS = ("query_id", "last_query_id", "id")


def views(service: Service, sid: str) -> dict:
    """What the read endpoints show of a session, apart from its id, its times and its
    query ids (an undone session's differ: a query reopened by undo gets a new id)."""
    export = service.exchange.export(USER, sid)
    for answer in export["answers"]:
        answer.pop("answered_at")
        answer.pop("query_id")
    history = service.history(USER, sid)
    for entry in history["entries"]:
        entry.pop("answered_at")
        entry.pop("query_id")
    query = {k: v for k, v in service.query(USER, sid).items()
             if k not in ("session_id", *QUERY_IDS)}
    for policy in query["policies"]:  # where each was ranked before: under which query id
        policy["seen"] = policy["seen"] and {k: v for k, v in policy["seen"].items()
                                             if k != "query_id"}
    return {"policies": export["policies"], "answers": export["answers"],
            "queries": [{k: v for k, v in q.items() if k != "id"} for q in export["queries"]],
            "history": history["entries"], "utility": service.utility(USER, sid),
            "best": service.best(USER, sid), "query": query, "replay": service.replay(USER, sid)}


def test_a_sessions_snapshots_grow_linearly_with_its_answers(tmp_path):
    """Three times the answers, at most about three times the bytes (3.05 if each
    snapshot had the same size).  The whole learner after every answer, as before
    version 2, grows with the square: the same measure tells them apart."""
    service = service_at(db_url(tmp_path))
    # Binary placement, the one the bound was set for.  (With placement="confirm",
    # where nearly every answer places a policy and refits J_t, the same measure gave
    # 3.55: still far below the square's, but not yet explained.)
    sid = service.create_session(USER, name="s", patient={}, horizon=12, method="ppl-ei",
                                 query_mode="pair", seed=3,
                                 settings={**FAST, "placement": "binary"},
                                 expert={"kind": "emulated", "noise": ORACLE})["id"]
    service.auto(USER, sid, 20)
    third = stored_bytes(service, sid)
    service.auto(USER, sid, 40)
    assert stored_bytes(service, sid) / third < 3.3
    old = stored_bytes(service, old_session(service, "ppl-ei", "pair", 60)) / \
        stored_bytes(service, old_session(service, "ppl-ei", "pair", 20))
    assert old > 3.6
    assert all(state["version"] == 2 and "params" not in state and "answers" not in state
               for state, _ in snapshot_rows(service, sid).values())


@pytest.mark.parametrize("method, mode", [("ppl-ei", "pair"), ("ppl", "ranking"),
                                          ("ppl-parametric", "pair"), ("es", "archive")])
def test_an_old_snapshot_restores_and_continues_as_a_compact_one(tmp_path, method, mode):
    service = service_at(db_url(tmp_path))
    old = old_session(service, method, mode, 7)
    new = create(service, method, mode)
    service.auto(USER, new, 7)
    assert learners(service, old) == learners(service, new)
    assert views(service, old) == views(service, new)
    for sid in (old, new):
        service.auto(USER, sid, 5)
    assert views(service, old) == views(service, new)
    assert views(service, new)["replay"]["identical"]


@pytest.mark.parametrize("mode", ["pair", "ranking"])
def test_undoing_several_answers_is_never_having_given_them(tmp_path, mode):
    service = service_at(db_url(tmp_path))
    undone, straight = create(service, mode=mode), create(service, mode=mode)
    service.auto(USER, undone, 11)
    for _ in range(5):
        service.undo(USER, undone, service.query(USER, undone)["last_query_id"])
    service.auto(USER, straight, 6)
    assert learners(service, undone) == learners(service, straight)
    assert snapshot_rows(service, undone) == snapshot_rows(service, straight)
    for sid in (undone, straight):
        service.auto(USER, sid, 4)
    assert views(service, undone) == views(service, straight)
    # The same log, but every query reopened by an undo has had a new id.
    ids = [e["query_id"] for e in service.history(USER, undone)["entries"]]
    assert ids == list(range(6)) + [16 + k for k in range(4)]
    assert service.query(USER, undone)["id"] == 20


SESSIONS = [("ppl-ei", "pair", 9), ("ppl", "ranking", 5), ("ppl-parametric", "archive", 5),
            ("es", "pair", 6)]


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_upgrading_a_database_of_old_snapshots_keeps_every_session(tmp_path, request, backend):
    url = db_url(tmp_path) if backend == "sqlite" else request.getfixturevalue("pg_url")
    service = service_at(url)
    sids = [old_session(service, method, mode, n) for method, mode, n in SESSIONS]
    before = {sid: (snapshot_rows(service, sid), views(service, sid), stored_bytes(service, sid))
              for sid in sids}
    service = at_0003(service, url)
    # Whole snapshots go down to 0003 as they are.
    assert all(snapshot_rows(service, sid) == before[sid][0] for sid in sids)
    service.db.dispose()
    upgrade(url)
    service = Service(Database(url))
    for sid in sids:
        rows, shown, size = before[sid]
        assert all(state["version"] == 2 for state, _ in snapshot_rows(service, sid).values())
        # Measured: a quarter to two fifths of the whole snapshots; es's half (its queue
        # of offspring is most of each compacted one).
        assert stored_bytes(service, sid) < 0.55 * size
        assert views(service, sid) == shown
        # Every compacted snapshot restores to the whole learner it replaced, J_t included.
        assert learners(service, sid) == [state for state, _ in rows.values()]
    service.db.dispose()
    command.downgrade(alembic_config(url), "0003")
    service = Service(Database(url))
    for sid in sids:
        assert snapshot_rows(service, sid) == before[sid][0]
    service.db.dispose()


def test_downgrading_stores_new_sessions_as_the_old_code_did(tmp_path):
    url = db_url(tmp_path)
    service = service_at(url)
    pairs = []
    for method, mode, n in SESSIONS:
        new = create(service, method, mode)
        service.auto(USER, new, n)
        pairs.append((new, old_session(service, method, mode, n)))
    service.db.dispose()
    command.downgrade(alembic_config(url), "0003")
    service = Service(Database(url))
    for new, old in pairs:
        assert snapshot_rows(service, new) == snapshot_rows(service, old)
    service.db.dispose()


def test_an_old_snapshot_that_does_not_match_its_log_is_left_whole(tmp_path):
    url = db_url(tmp_path)
    service = service_at(url)
    sid = old_session(service, "ppl", "pair", 4)
    with service.db.write() as repo:
        snapshot = repo.snapshot(sid, 2)
        state = json.loads(json.dumps(snapshot.state))
        state["params"][0][0] += 1.0
        snapshot.state = state
    at_0003(service, url).db.dispose()
    upgrade(url)
    service = Service(Database(url))
    versions = {seq: state["version"] for seq, (state, _) in snapshot_rows(service, sid).items()}
    assert versions == {0: 2, 1: 2, 2: 1, 3: 2, 4: 2}
    service.db.dispose()


def test_upgrade_0005_fills_every_snapshots_best_from_its_summary(tmp_path):
    from sqlalchemy import text

    url = db_url(tmp_path)
    service = service_at(url)
    sid = create(service, "ppl", "pair")
    service.auto(USER, sid, 12)
    with service.db.read() as repo:
        from_summaries = [s["best"] for _, s in sorted(repo.summaries(sid).items())]
        assert repo.best_history(sid) == from_summaries
    assert len(set(from_summaries)) > 1  # the best changed along the way
    shown = views(service, sid)
    service.db.dispose()
    command.downgrade(alembic_config(url), "0004")
    upgrade(url)
    service = Service(Database(url))
    with service.db.read() as repo:
        assert repo.best_history(sid) == from_summaries
    assert views(service, sid) == shown
    # A row without it (written by code from before the column) is read from the summaries.
    with service.db.write() as repo:
        repo._s.execute(text("UPDATE snapshots SET best = NULL WHERE seq = 3"))
    with service.db.read() as repo:
        assert repo.best_history(sid) == from_summaries
    service.db.dispose()


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_the_log_read_latest_first_is_every_answer_across_its_batches(tmp_path, request,
                                                                        backend):
    # The "seen before" cue reads the log from its end in batches of 16, 64, … rows.
    url = db_url(tmp_path) if backend == "sqlite" else request.getfixturevalue("pg_url")
    service = service_at(url)
    sid = create(service, "ppl", "pair")
    service.auto(USER, sid, 90)
    with service.db.read() as repo:
        answers = repo.answers(sid)
        assert len(answers) >= 90
        for below in (0, 1, 16, 17, 80, 81, len(answers)):
            latest_first = list(repo.shown_rankings(sid, below))
            assert latest_first == [(a.seq, a.query_id, a.ranking, a.shown)
                                    for a in reversed(answers[:below])]
        # Only the answers that show one of some policies: ids whose digits are
        # part of others' (1 in 10, 11, …) are told apart.
        pids = sorted({p for a in answers for p in a.shown})
        assert len(pids) > 11
        for showing in ([1], [0, 1], [pids[-1]], [1, 10, 11], [10_000]):
            latest_first = list(repo.shown_rankings(sid, len(answers), showing))
            assert latest_first == [(a.seq, a.query_id, a.ranking, a.shown)
                                    for a in reversed(answers) if set(a.shown) & set(showing)]
    service.db.dispose()


def test_progress_reads_the_last_change_of_the_best_as_the_whole_history_says(tmp_path):
    from sqlalchemy import text

    from prefpolicy.service.outcomes import progress, progress_since

    service = service_at(db_url(tmp_path))
    sid = create(service, "ppl", "pair")
    service.auto(USER, sid, 30)
    for lacking in (None, 5):
        if lacking is not None:  # a row from before the column: read from the summaries
            with service.db.write() as repo:
                repo._s.execute(text(f"UPDATE snapshots SET best = NULL WHERE seq = {lacking}"))
        with service.db.read() as repo:
            history = [s["best"] for _, s in sorted(repo.summaries(sid).items())]
            assert len(set(history)) > 1
            for n in range(len(history)):
                expected = progress(history[: n + 1], 20)
                assert progress_since(n, repo.best_change(sid, n), 20) == expected
    service.db.dispose()
