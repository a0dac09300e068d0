"""The client, on asyncio: :class:`AsyncClient` (its ``sessions`` and ``jobs``) and
:class:`AsyncSession`, the same surface as :mod:`.sync`'s, awaited.

::

    async with AsyncClient(url, token) as pp:
        s = await pp.sessions.create(method="ppl-ei", query_mode="pair")
        while not (q := await s.ask()).done and not q.can_stop:
            await s.tell(q, my_ranking(q.policies))
        print(await s.best())
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Callable, Mapping
from typing import Any, Literal, TypeVar

import httpx
from pydantic import BaseModel

from .. import __version__
from . import calls
from .calls import Call, Ranking, Retry
from .errors import JobFailed, error_of
from .responses import (
    BestOut,
    HealthOut,
    HistoryEntryOut,
    HistoryOut,
    ImportedOut,
    JobOut,
    MemberOut,
    MembersOut,
    PanelOut,
    PolicyOut,
    Query,
    ReplayOut,
    SessionOut,
    SessionPageOut,
    UtilityOut,
)

M = TypeVar("M", bound=BaseModel)
Progress = Callable[[JobOut], object]  # called, not awaited


class AsyncClient:
    """:class:`~prefpolicy.client.Client`, awaited: a prefpolicy server at ``url``
    (``http://host:8000``; a trailing ``/api/v1`` is taken off), as the user of API token
    ``token``.

    Parameters
    ----------
    url : str
        The server's address.
    token : str
        An API token (``prefpolicy users add NAME`` prints one).
    timeout : float, default=60
        Seconds one request may take (an answer is bounded by the server at about 5 s of
        work; a busy server takes longer).
    retry : Retry, optional
        When a request is sent again (default :class:`~prefpolicy.client.Retry`: 5 sends,
        from 0.25 s apart up to 8 s).
    headers : mapping, optional
        More headers on every request.
    transport : httpx.AsyncBaseTransport, optional
        httpx's transport (a test's, a proxy's).

    Use it in an ``async with`` block, or await :meth:`close`.
    """

    def __init__(self, url: str, token: str, *, timeout: float = 60.0,
                 retry: Retry | None = None, headers: Mapping[str, str] | None = None,
                 transport: httpx.AsyncBaseTransport | None = None):
        self.retry = retry or Retry()
        self.http = httpx.AsyncClient(
            base_url=calls.base_url(url), timeout=timeout, transport=transport,
            headers={"Authorization": f"Bearer {token}",
                     "User-Agent": f"prefpolicy-client/{__version__}", **(headers or {})})
        self.sessions = AsyncSessions(self)
        self.jobs = AsyncJobs(self)

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        await self.http.aclose()

    async def health(self) -> HealthOut:
        """Whether the server is up and its database answers."""
        return await self.send_for(HealthOut, calls.health())

    async def request(self, method: str, path: str, *, json: Any = None,
                params: Mapping[str, Any] | None = None,
                headers: Mapping[str, str] | None = None, safe: bool = True
                ) -> httpx.Response:
        """Any route (``path`` under ``/api/v1``), sent and retried as the others are; a
        refusal raises its :class:`~prefpolicy.client.PrefpolicyError`."""
        return await self.send(Call(method, path, json=json, params=params, headers=headers or {},
                              safe=safe))

    async def send(self, call: Call) -> httpx.Response:
        """``call``'s response (2xx or 304), after the retries that :attr:`retry` allows;
        a refusal raises its :class:`~prefpolicy.client.PrefpolicyError`."""
        for attempt in range(1, self.retry.attempts + 1):
            last = attempt == self.retry.attempts
            try:
                response = await self.http.request(call.method, call.url, json=call.json,
                                             content=call.content, params=call.params,
                                             headers=call.headers)
            except httpx.TransportError as error:
                if last or not call.may_retry(error):
                    raise
                await asyncio.sleep(self.retry.delay(attempt))
                continue
            if response.status_code == calls.RETRIED_STATUS and not last:
                await asyncio.sleep(self.retry.delay(attempt, response.headers.get("retry-after")))
                continue
            if response.status_code >= 400:
                if (response.status_code == 404 and call.method == "DELETE"
                        and attempt > 1):
                    return response  # deleted by the attempt whose answer was lost
                raise error_of(response)
            return response
        raise AssertionError("unreachable: the last attempt returns or raises")

    async def send_for(self, model: type[M], call: Call) -> M:
        """``call``'s body as ``model``."""
        return model.model_validate_json((await self.send(call)).content)

    async def finished(self, response: httpx.Response, progress: Progress | None) -> Any:
        """The result of work that may have become a job: the body of a 200 or 201, or,
        for a 202, the ``result`` of its job once done (waited for)."""
        if response.status_code != 202:
            return response.json()
        job = await self.jobs.wait(JobOut.model_validate_json(response.content), progress)
        assert job.result is not None
        return job.result.model_dump(mode="json")


class AsyncJobs:
    """The user's jobs: long work (a replay, an import) run outside its request."""

    def __init__(self, client: AsyncClient):
        self._client = client

    async def get(self, job_id: str) -> JobOut:
        return await self._client.send_for(JobOut, calls.get_job(job_id))

    async def wait(self, job: JobOut | str, progress: Progress | None = None,
             timeout: float | None = None) -> JobOut:
        """The job once done, polled every 0.2 s to 2 s; ``progress(job)`` after each poll.
        A job that fails raises :class:`~prefpolicy.client.JobFailed`; one still under way
        after ``timeout`` seconds, :class:`TimeoutError`."""
        current = await self.get(job) if isinstance(job, str) else job
        deadline = None if timeout is None else time.monotonic() + timeout
        poll = 0
        while True:
            if progress is not None:
                progress(current)
            if current.state == "done":
                return current
            if current.state == "failed":
                raise JobFailed(current)
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"job {current.id} is still {current.state} after "
                                   f"{timeout} s")
            await asyncio.sleep(calls.poll_delay(poll))
            poll += 1
            current = await self.get(current.id)


class AsyncSessions:
    """The user's sessions."""

    def __init__(self, client: AsyncClient):
        self._client = client

    async def create(self, name: str = "script", **fields: Any) -> AsyncSession:
        """A new session, its first query open: ``fields`` are the body's
        (``method``, ``query_mode``, ``ranking_size``, ``seed``, ``patient``, ``horizon``,
        ``expert``, ``start``, ``planned_answers``, ``settings``, …: docs/service.md).
        Safe to retry: sent with an ``Idempotency-Key``."""
        return AsyncSession(self._client, await self._client.send_for(
            SessionOut, calls.create_session(name, fields)))

    async def get(self, session_id: str) -> AsyncSession:
        return AsyncSession(self._client, await self._client.send_for(SessionOut,
                                                           calls.get_session(session_id)))

    async def list(self, limit: int = 50) -> AsyncIterator[AsyncSession]:
        """Every session of the user, newest first, read ``limit`` (1 to 200) a page, the
        next page asked for when the iteration reaches it."""
        call = calls.list_sessions(limit)
        while True:
            page = await self._client.send_for(SessionPageOut, call)
            for info in page.items:
                yield AsyncSession(self._client, info)
            if page.next is None:
                return
            call = calls.follow(page.next)

    async def delete(self, session_id: str) -> None:
        """Delete the session with its whole log."""
        await self._client.send(calls.delete_session(session_id))

    async def export(self, session_id: str, format: Literal["json", "csv"] = "json") -> Any:
        """The session's export: the JSON document (as a dict, what :meth:`import_`
        takes), or the CSV text."""
        response = await self._client.send(calls.export_session(session_id, format))
        return response.text if format == "csv" else response.json()

    async def import_(self, data: Mapping[str, Any] | bytes | str,
                progress: Progress | None = None) -> AsyncSession:
        """A new session rebuilt from an export (a dict, or the file's bytes or text);
        :class:`~prefpolicy.client.Invalid` (or, when the re-run was a job,
        :class:`~prefpolicy.client.JobFailed`) if its log does not reproduce it.  A long
        re-run is a job, waited for (``progress(job)`` after each poll).  Safe to retry:
        sent with an ``Idempotency-Key``."""
        response = await self._client.send(calls.import_session(data))
        result = await self._client.finished(response, progress)
        if response.status_code == 202:
            result = ImportedOut.model_validate(result).session.model_dump(mode="json")
        return AsyncSession(self._client, SessionOut.model_validate(result))

    async def replay(self, session_id: str, progress: Progress | None = None) -> ReplayOut:
        """Re-run the session's log from its config and seed: does it reproduce every
        stored query?  A long replay is a job, waited for."""
        response = await self._client.send(calls.start_replay(session_id))
        return ReplayOut.model_validate(await self._client.finished(response, progress))


class AsyncSession:
    """A handle on one session: :attr:`info` is the session as last read."""

    def __init__(self, client: AsyncClient, info: SessionOut):
        self._client = client
        self.info = info
        self.id = info.id
        self._tag: str | None = None  # the ETag of the open query last read, and the query
        self._query: Query | None = None

    def __repr__(self) -> str:
        return (f"<AsyncSession {self.id} {self.info.name!r} {self.info.method} "
                f"{self.info.query_mode}: {self.info.n_answers} answers>")

    async def refresh(self) -> SessionOut:
        """The session as it is now (also kept as :attr:`info`)."""
        self.info = await self._client.send_for(SessionOut, calls.get_session(self.id))
        return self.info

    async def ask(self) -> Query:
        """The open query.  Asked with the ETag of the last one read: unchanged, the
        server answers 304 with no body and the query read before is returned."""
        response = await self._client.send(calls.open_query(self.id, self._tag))
        if response.status_code == 304 and self._query is not None:
            return self._query
        self._query = Query.model_validate_json(response.content)
        self._tag = response.headers.get("etag")
        return self._query

    async def tell(self, query: Query | int, ranking: Ranking, note: str | None = None,
             source: Literal["script", "human"] = "script") -> Query:
        """Answer ``query`` (or its id) with ``ranking``, best first: policies (their
        ids, or the shown policies themselves), a level of tied ones a list of them.
        Returns the next query.  Safe to retry (the same answer to the same query)."""
        return await self._client.send_for(Query, calls.answer(self.id, query, ranking, note,
                                                         source))

    async def undo(self, query: Query | int | None = None) -> Query:
        """Drop the answer to ``query`` (or its id), the last answered one (by default
        the open query's ``last_query_id``); returns the query it answered, open again
        under a new id.  Safe to retry."""
        if query is None:
            last = (await self.ask()).last_query_id
            if last is None:
                raise ValueError(f"session {self.id} has no answer to undo")
            query = last
        return await self._client.send_for(Query, calls.undo_answer(self.id, query))

    async def auto(self, n: int = 1, noise: Mapping[str, Any] | None = None) -> Query:
        """Let an emulated expert answer ``n`` (1 to 200) queries (``noise``: the expert,
        as ``{"kind": "mistake", "epsilon": 0.1}``; default the session's); returns the
        open query after them.  Sent again only if it never reached the server."""
        return await self._client.send_for(Query, calls.auto_answer(self.id, n, noise))

    async def history(self, limit: int = 200) -> list[HistoryEntryOut]:
        """Every answered query, oldest first (read ``limit``, 1 to 200, a page)."""
        entries: list[HistoryEntryOut] = []
        call = calls.session_history(self.id, limit)
        while True:
            page = await self._client.send_for(HistoryOut, call)
            entries += page.entries
            if page.next is None:
                return entries
            call = calls.follow(page.next)

    async def members(self) -> MembersOut:
        """The session's panel: its owner, then its members (``members``), and the role of
        this client's user (``role``: owner, expert or observer)."""
        return await self._client.send_for(MembersOut, calls.list_members(self.id))

    async def panel(self) -> PanelOut:
        """How the panel agrees: each member's answers, estimated rate of mistakes and
        agreement with the rest, who is flagged, Krippendorff's alpha and the splits."""
        return await self._client.send_for(PanelOut, calls.session_panel(self.id))

    async def add_member(self, username: str,
                         role: Literal["expert", "observer"] = "expert") -> MemberOut:
        """Put the account ``username`` on the panel as ``role`` (the owner only): an
        expert answers, an observer reads.  Already a member: its role becomes
        ``role``.  Safe to retry."""
        return await self._client.send_for(MemberOut, calls.add_member(self.id, username, role))

    async def remove_member(self, username: str) -> None:
        """Take the account ``username`` off the panel (the owner only); it no longer
        sees the session."""
        await self._client.send(calls.remove_member(self.id, username))

    async def best(self) -> BestOut:
        """The recommended policy, its dose map and outcome."""
        return await self._client.send_for(BestOut, calls.best_policy(self.id))

    async def policy(self, pid: int) -> PolicyOut:
        return await self._client.send_for(PolicyOut, calls.get_policy(self.id, pid))

    async def utility(self) -> UtilityOut:
        return await self._client.send_for(UtilityOut, calls.utility_weights(self.id))

    async def export(self, format: Literal["json", "csv"] = "json") -> Any:
        return await self._client.sessions.export(self.id, format)

    async def replay(self, progress: Progress | None = None) -> ReplayOut:
        return await self._client.sessions.replay(self.id, progress)

    async def delete(self) -> None:
        await self._client.sessions.delete(self.id)
