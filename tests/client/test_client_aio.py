"""prefpolicy.client.AsyncClient against a real server: the same surface as Client's,
awaited: the loop to done, the pages, a 304, refusals, a retried answer stored once and
a job waited for."""

from __future__ import annotations

import asyncio
from concurrent.futures import ThreadPoolExecutor

import pytest

from client_support import SMALL, AsyncDropAfterSending, by_score
from prefpolicy.client import AsyncClient, AsyncSession, Conflict, NotFound, Retry, Unauthorized
from prefpolicy.client.responses import BestOut

QUICK = Retry(attempts=4, backoff=0.01, max_backoff=0.05)


def on_own_loop(coroutine):
    """``asyncio.run(coroutine)`` in a thread of its own: a test of the same worker may
    leave an event loop running in this one (Playwright's sync API does)."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


def test_the_loop_runs_to_done(server, token):
    async def run():
        async with AsyncClient(server.url, token) as pp:
            s = await pp.sessions.create(method="ppl-ei", query_mode="pair", **SMALL)
            assert isinstance(s, AsyncSession)
            while not (q := await s.ask()).done and not q.can_stop:
                await s.tell(q, by_score(q.policies))
            return q, await s.best(), await s.history(), await s.refresh()

    q, best, history, info = on_own_loop(run())
    assert q.done and q.n_answers == 3 == info.n_answers == len(history)
    assert isinstance(best, BestOut) and best.id == q.recommended


def test_the_pages_of_120_sessions(server, pager):
    token, newest_first = pager

    async def run():
        async with AsyncClient(server.url, token) as pp:
            return [s.id async for s in pp.sessions.list(limit=50)]

    assert on_own_loop(run()) == newest_first


def test_an_unchanged_query_is_a_304(server, token):
    statuses = []

    async def run():
        async with AsyncClient(server.url, token) as pp:
            async def seen(response):
                if response.url.path.endswith("/query"):
                    statuses.append(response.status_code)

            pp.http.event_hooks["response"].append(seen)
            s = await pp.sessions.create(**SMALL)
            first = await s.ask()
            return first, await s.ask()

    first, again = on_own_loop(run())
    assert statuses == [200, 304] and again is first


def test_refusals_raise_their_class(server, token):
    async def run():
        async with AsyncClient(server.url, token) as pp:
            with pytest.raises(NotFound):
                await pp.sessions.get("0123456789abcdef")
            s = await pp.sessions.create(**SMALL)
            q = await s.ask()
            with pytest.raises(Conflict) as caught:
                await s.tell(q.id + 3, by_score(q.policies))
            assert caught.value.open_query_id == q.id and caught.value.kind == "query-not-open"
        async with AsyncClient(server.url, "ppa_" + "y" * 43) as stranger:
            with pytest.raises(Unauthorized):
                await stranger.sessions.get(s.id)

    on_own_loop(run())


def test_a_retried_answer_after_a_dropped_connection_is_stored_once(server, token):
    transport = AsyncDropAfterSending(
        lambda r: r.method == "POST" and r.url.path.endswith("/answers"))

    async def run():
        async with AsyncClient(server.url, token, retry=QUICK, transport=transport) as pp:
            s = await pp.sessions.create(**SMALL)
            q = await s.ask()
            nxt = await s.tell(q, by_score(q.policies))
            return nxt, q, await s.history()

    nxt, q, history = on_own_loop(run())
    assert transport.dropped == 1 and nxt.id == q.id + 1 and len(history) == 1


def test_export_import_and_a_replay_job(server, token):
    seen = []

    async def run():
        async with AsyncClient(server.url, token) as pp:
            s = await pp.sessions.create(seed=5, planned_answers=8)
            await s.auto(8)
            replay = await s.replay(progress=lambda job: seen.append(job.state))
            copy = await pp.sessions.import_(await s.export())
            await copy.delete()
            return replay, copy

    replay, copy = on_own_loop(run())
    assert replay.identical and replay.n_answers == 8 and seen[-1] == "done"
    assert copy.info.n_answers == 8


def test_a_panel_through_the_async_client(server, token):
    expert_name = f"aio-expert-{token[-8:].lower()}"
    expert_token = server.new_token(expert_name)

    async def run():
        async with AsyncClient(server.url, token) as pp:
            s = await pp.sessions.create(**SMALL)
            assert (await s.add_member(expert_name, "observer")).role == "observer"
            assert (await s.add_member(expert_name)).role == "expert"  # the role changes
            listed = await s.members()
        async with AsyncClient(server.url, expert_token) as expert:
            mine = await expert.sessions.get(s.id)
            q = await mine.ask()
            await mine.tell(q, by_score(q.policies))
            history = await mine.history()
            panel = await mine.panel()
        async with AsyncClient(server.url, token) as pp:
            await (await pp.sessions.get(s.id)).remove_member(expert_name)
        async with AsyncClient(server.url, expert_token) as expert:
            with pytest.raises(NotFound):
                await expert.sessions.get(s.id)
        return listed, history, panel

    listed, history, panel = on_own_loop(run())
    assert [m.role for m in listed.members] == ["owner", "expert"]
    assert [(m.role, m.answers) for m in panel.members] == [("owner", 0), ("expert", 1)]
    assert [e.answered_by for e in history] == [expert_name]
