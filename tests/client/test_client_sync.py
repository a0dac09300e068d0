"""prefpolicy.client.Client against a real server: the loop of a scripted expert to done,
the session's handle (undo, auto, history, best, export, import, replay, delete), the
sessions' pages, a 304 for an unchanged query, and a long replay waited for as a job."""

from __future__ import annotations

import httpx
import pytest

from client_support import SMALL, by_score
from prefpolicy.client import Client, NotFound, Query, Session
from prefpolicy.client.responses import BestOut, HistoryEntryOut, ReplayOut


def test_the_loop_of_a_scripted_expert_runs_to_done(pp):
    s = pp.sessions.create(method="ppl-ei", query_mode="pair", **SMALL)
    asked = 0
    while not (q := s.ask()).done and not q.can_stop:
        s.tell(q, by_score(q.policies))
        asked += 1
    assert isinstance(q, Query) and q.done and asked == 3 == q.n_answers
    best = s.best()
    assert isinstance(best, BestOut) and best.id == q.recommended
    history = s.history()
    assert [e.seq for e in history] == [0, 1, 2] and {e.source for e in history} == {"script"}
    assert all(isinstance(e, HistoryEntryOut) for e in history)
    assert s.refresh().n_answers == 3 and "3 answers" in repr(s)


def test_ranking_mode_takes_levels_ties_and_notes(pp):
    s = pp.sessions.create(query_mode="ranking", ranking_size=3, **SMALL)
    q = s.ask()
    first, *rest = by_score(q.policies)
    nxt = s.tell(q, [first, [p.id for p in rest]], note="the rest look alike")
    assert nxt.id == q.id + 1
    entry = s.history()[0]
    assert entry.ranking == [[first.id], sorted(p.id for p in rest)] or \
        entry.ranking == [[first.id], [p.id for p in rest]]
    assert entry.note == "the rest look alike"
    # The same answer again is the same response and stores nothing.
    assert s.tell(q.id, [first, [p.id for p in rest]], note="the rest look alike") == nxt
    assert s.refresh().n_answers == 1


def test_undo_and_auto(pp):
    s = pp.sessions.create(**SMALL)
    q = s.auto(2)
    assert q.n_answers == 2 and q.last_query_id == 1
    reopened = s.undo()
    assert reopened.n_answers == 1 and reopened.id != q.id
    assert s.undo(reopened.last_query_id).n_answers == 0
    assert s.history() == []


def test_export_import_replay_and_delete(pp):
    s = pp.sessions.create(**SMALL)
    s.auto(3)
    doc = s.export()
    assert doc["format"] == "prefpolicy-session" and len(doc["answers"]) == 3
    assert s.export("csv").startswith("seq,")
    copy = pp.sessions.import_(doc)
    assert isinstance(copy, Session) and copy.id != s.id and copy.info.n_answers == 3
    replay = copy.replay()
    assert isinstance(replay, ReplayOut) and replay.identical and replay.n_answers == 3
    assert pp.sessions.get(copy.id).info.name == copy.info.name
    copy.delete()
    with pytest.raises(NotFound):
        pp.sessions.get(copy.id)
    with pytest.raises(NotFound):
        pp.sessions.delete(copy.id)


def test_list_follows_the_pages_through_120_sessions(server, pager):
    token, newest_first = pager
    pages = []
    with Client(server.url, token) as pp:
        pp.http.event_hooks["response"].append(
            lambda r: pages.append(r.url) if r.url.path == "/api/v1/sessions" else None)
        listed = [s.id for s in pp.sessions.list(limit=50)]
        assert listed == newest_first
        assert len(pages) == 3  # 50 + 50 + 20
        # An iteration asks for the next page only when it reaches it.
        pages.clear()
        first = next(iter(pp.sessions.list(limit=200)))
        assert first.id == newest_first[0] and len(pages) == 1


def test_an_unchanged_open_query_is_a_304_and_the_query_read_before(pp):
    statuses = []
    pp.http.event_hooks["response"].append(
        lambda r: statuses.append(r.status_code) if r.url.path.endswith("/query") else None)
    s = pp.sessions.create(**SMALL)
    first = s.ask()
    again = s.ask()
    assert statuses == [200, 304] and again is first
    s.tell(first, by_score(first.policies))
    moved = s.ask()
    assert statuses[-1] == 200 and moved.id == first.id + 1
    # The same ETag by hand, as any HTTP client would send it.
    tagged = pp.http.get(f"/api/v1/sessions/{s.id}/query")
    unchanged = pp.http.get(f"/api/v1/sessions/{s.id}/query",
                            headers={"If-None-Match": tagged.headers["etag"]})
    assert unchanged.status_code == 304 and unchanged.content == b""


def test_a_long_replay_is_a_job_waited_for_with_its_progress(pp):
    # The default self-training budget: a replay of 8 answers is priced past a second of
    # work, so the server runs it as a job (docs/service.md#jobs).
    s = pp.sessions.create(seed=5, planned_answers=8)
    assert s.auto(8).n_answers == 8
    direct = pp.http.post(f"/api/v1/sessions/{s.id}/replay")
    assert direct.status_code == 202, direct.text  # the route does answer with a job
    seen = []
    replay = s.replay(progress=lambda job: seen.append((job.state, job.done, job.total)))
    assert replay.identical and replay.n_answers == 8
    assert seen[-1] == ("done", 8, 8) and all(total == 8 for _, _, total in seen)


def test_the_client_takes_the_address_with_or_without_the_api_prefix(server, token):
    for url in (server.url, server.url + "/", server.url + "/api/v1", server.url + "/api"):
        with Client(url, token) as pp:
            assert pp.health().status == "ok"


def test_request_reaches_any_route(pp):
    response = pp.request("GET", "/auth/me")
    assert isinstance(response, httpx.Response) and response.json()["via"] == "token"


def test_a_panel_through_the_client(server, token):
    """The owner adds an expert and an observer; the expert's answer names it, the
    observer's is Forbidden; a removed member finds no session."""
    from prefpolicy.client import Forbidden
    from prefpolicy.client.responses import MemberOut, MembersOut, PanelOut

    names = {role: f"{role}-{token[-8:].lower()}" for role in ("expert", "observer")}
    tokens = {role: server.new_token(name) for role, name in names.items()}
    with Client(server.url, token) as pp:
        s = pp.sessions.create(**SMALL)
        added = s.add_member(names["expert"], "expert")
        assert isinstance(added, MemberOut) and added.role == "expert"
        assert s.add_member(names["observer"], "observer").role == "observer"
        assert s.add_member(names["observer"], "observer").role == "observer"  # again: the same
        panel = s.members()
        assert isinstance(panel, MembersOut) and panel.role == "owner"
        assert [(m.username, m.role) for m in panel.members][1:] == \
            [(names["expert"], "expert"), (names["observer"], "observer")]
    with Client(server.url, tokens["expert"]) as expert:
        mine = expert.sessions.get(s.id)
        assert [x.id for x in expert.sessions.list()] == [s.id]
        q = mine.ask()
        mine.tell(q, by_score(q.policies))
        assert mine.members().role == "expert"
        assert [e.answered_by for e in mine.history()] == [names["expert"]]
        with pytest.raises(Forbidden) as caught:
            mine.remove_member(names["observer"])
        assert caught.value.kind == "not-the-owner"
    with Client(server.url, tokens["observer"]) as observer:
        theirs = observer.sessions.get(s.id)
        q = theirs.ask()
        with pytest.raises(Forbidden) as caught:
            theirs.tell(q, by_score(q.policies))
        assert caught.value.kind == "not-an-expert" and caught.value.role == "observer"
        assert theirs.refresh().n_answers == 1
        seen = theirs.panel()  # every member reads the panel's agreement
        assert isinstance(seen, PanelOut) and seen.n_answers == 1
        assert [(m.username, m.answers) for m in seen.members] == [
            (seen.members[0].username, 0), (names["expert"], 1), (names["observer"], 0)]
        with Client(server.url, token) as pp:
            owned = pp.sessions.get(s.id)
            owned.remove_member(names["observer"])
            with pytest.raises(NotFound):
                theirs.refresh()
            with pytest.raises(NotFound):
                owned.remove_member(names["observer"])
