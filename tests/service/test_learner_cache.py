"""A server process keeps the learner each session's last answer left: sessions answered
through it are stored exactly as sessions whose every answer rebuilt the learner."""

import pytest

from factories import FAST, db_url
from prefpolicy.bench.load import oracle_answer
from prefpolicy.service.learner_cache import LearnerCache
from prefpolicy.service.sessions import Conflict, Service
from prefpolicy.store import Database, upgrade

USER = "tester"


def stored(service: Service, sid: str) -> tuple:
    """The session's log, snapshots and policies, as exported, without times and ids."""
    doc = service.exchange.export(USER, sid)
    for answer in doc["answers"]:
        answer.pop("answered_at")
    doc["session"].pop("id")
    doc["session"].pop("created_at", None)
    with service.db.read() as repo:
        states = [(s.seq, s.state, s.summary, s.utility) for s in
                  (repo.snapshot(sid, k) for k in sorted(repo.summaries(sid)))]
        policies = [(p.pid, p.params, p.trajectory) for p in repo.policies(sid).values()]
    return doc["answers"], states, policies


def drive(service: Service, sid: str, steps) -> None:
    for step in steps:
        if step == "undo":
            service.undo(USER, sid, service.query(USER, sid)["last_query_id"])
        elif step == "auto":
            service.auto(USER, sid, 3)
        else:
            query = service.query(USER, sid)
            ranking = oracle_answer(query)
            if step == "other":  # another answer than the oracle's: the reverse order
                ranking = ranking[::-1]
            service.answer(USER, sid, query["id"], ranking)


STEPS = ["a"] * 6 + ["undo", "other", "a", "auto", "undo", "undo", "a", "a", "auto", "a"]


@pytest.mark.parametrize("method,mode", [("ppl", "pair"), ("ppl", "archive"),
                                         ("ppl-ei", "ranking"), ("ppl-parametric", "pair")])
def test_a_kept_learner_stores_the_session_a_rebuilt_one_does(tmp_path, method, mode):
    url = db_url(tmp_path)
    upgrade(url)
    db = Database(url)
    kept, rebuilt = Service(db), Service(db, LearnerCache(size=0))
    sids = [service.create_session(USER, name="s", patient={}, horizon=12, method=method,
                                   query_mode=mode, seed=5, settings=FAST)["id"]
            for service in (kept, rebuilt)]
    for service, sid in zip((kept, rebuilt), sids, strict=True):
        drive(service, sid, STEPS)
    assert kept.learners.hits >= 8 and rebuilt.learners.hits == 0
    assert stored(kept, sids[0]) == stored(rebuilt, sids[1])
    db.dispose()


def test_two_processes_answering_one_session_each_see_the_others_answers(tmp_path):
    # Two services on one database stand for two server processes: each keeps the
    # learner of its own last answer, which the other's answers make stale.
    url = db_url(tmp_path)
    upgrade(url)
    first, second = Service(Database(url)), Service(Database(url))
    alone = Service(Database(url), LearnerCache(size=0))
    sid = first.create_session(USER, name="s", patient={}, horizon=12, method="ppl",
                               query_mode="pair", seed=6, settings=FAST)["id"]
    reference = alone.create_session(USER, name="s", patient={}, horizon=12, method="ppl",
                                     query_mode="pair", seed=6, settings=FAST)["id"]
    turns = [first, first, second, first, second, second, first, first]
    for service in turns:
        drive(service, sid, ["a"])
    drive(first, sid, ["undo"])
    drive(second, sid, ["other", "a"])
    drive(first, sid, ["a"])
    drive(alone, reference, ["a"] * len(turns) + ["undo", "other", "a", "a"])
    assert first.learners.misses >= 3  # it noticed the other's answers
    assert stored(first, sid) == stored(alone, reference)


def test_the_cache_keeps_the_latest_within_its_sessions_and_policies(tmp_path):
    url = db_url(tmp_path)
    upgrade(url)
    service = Service(Database(url), LearnerCache(size=3, policies=12))
    sids = [service.create_session(USER, name="s", patient={}, horizon=12, method="ppl",
                                   query_mode="archive", seed=k, settings=FAST)["id"]
            for k in range(4)]
    for sid in sids:
        drive(service, sid, ["a", "a"])  # 3 calls each: 4 policies
    cache = service.learners
    assert list(cache._items) == sids[1:] and cache._held == 12  # three sessions
    drive(service, sids[3], ["a"])  # 5 policies: the oldest left goes
    assert list(cache._items) == sids[2:] and cache._held == 9
    hits = cache.hits
    drive(service, sids[0], ["a"])  # dropped: rebuilt, then kept again
    assert cache.hits == hits and sids[0] in cache._items


def test_an_answer_undone_before_its_response_is_read_returns_the_session_as_it_is(tmp_path):
    # The next query is read after the answer's commit: another client's undo can
    # come in between (here, from the moment the answer commits) and take away the
    # policies that query would show.  The response is then the open query now.
    from sqlalchemy import event

    url = db_url(tmp_path)
    upgrade(url)
    service, other = Service(Database(url)), Service(Database(url))
    sid = service.create_session(USER, name="s", patient={}, horizon=12, method="ppl",
                                 query_mode="pair", seed=8, settings=FAST)["id"]
    drive(service, sid, ["a", "a"])
    armed = []

    @event.listens_for(service.db._write, "after_commit")
    def undo_at_once(_session):
        if armed:
            armed.clear()
            other.undo(USER, sid, other.query(USER, sid)["last_query_id"])

    query = service.query(USER, sid)
    armed.append(True)
    response = service.answer(USER, sid, query["id"], oracle_answer(query))
    assert not armed  # the undo did come in between
    assert response == service.query(USER, sid)
    # The query the undo reopened, with a new id: the answer to the old one is gone.
    assert (response["id"], response["n_answers"]) == (query["id"] + 2, 2)
    with pytest.raises(Conflict, match="no longer open") as refused:
        service.answer(USER, sid, query["id"], oracle_answer(query))
    assert refused.value.facts == {"open_query_id": response["id"]}
    again = service.answer(USER, sid, response["id"], oracle_answer(response))
    assert again["id"] == response["id"] + 1 and again == service.query(USER, sid)
