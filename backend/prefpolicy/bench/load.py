"""The REST API under load (``prefpolicy bench``), never asserted in tests.

``throughput``: a real ``prefpolicy serve --workers N`` on a temporary SQLite
file, loopback only, and concurrent clients, each driving its own session with
a scripted oracle for a fixed number of answers; every request is timed.  The
run is bounded in requests (clients × answers) and in time (a deadline, after
which clients stop).  The clients are, by default, aiohttp clients of one
connection each (:mod:`~prefpolicy.bench.load_client`) on one event loop
(``client="asyncio"``), or httpx clients in threads (``client="httpx"``), which
take far more of the cores the server runs on; the CPU both sides spend is
measured.
"""

from __future__ import annotations

import asyncio
import os
import statistics
import tempfile
import threading
import time
from collections.abc import Sequence

from .serve_process import REQUEST_TIMEOUT, ServeProcess


def oracle_answer(query: dict) -> list[list[int]]:
    scored = sorted((max(max(p["trajectory"]["tumor"]), max(p["trajectory"]["toxicity"])), p["id"])
                    for p in query["policies"])
    return [[pid] for _, pid in scored]


def p95(values: Sequence[float]) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))]


# ---------------------------------------------------------------------------- throughput
class _Stop(Exception):
    """A client gives up its session: an error, or the run's deadline."""


def _script(k: int, answers: int, body: dict):
    """One client's requests, as (kind, method, path, JSON body); each is sent the
    parsed response: create a session, fetch its query, answer as the oracle."""
    sid = (yield "create", "POST", "/api/sessions",
           {**body, "name": f"client {k}", "seed": k})["id"]
    query = yield "query", "GET", f"/api/sessions/{sid}/query", None
    for _ in range(answers):
        query = yield "answer", "POST", f"/api/sessions/{sid}/answers", {
            "query_id": query["id"], "ranking": oracle_answer(query), "source": "script"}


class _Timing:
    """What each client does around a request: give up at the deadline, time the
    request, record its outcome, give up on an error."""

    def __init__(self, deadline: float, record):
        self.deadline, self.record = deadline, record

    def begin(self, kind: str) -> float:
        if time.monotonic() > self.deadline:
            self.record(kind, None, "deadline")
            raise _Stop
        return time.perf_counter()

    def failed(self, kind: str, began: float, exc: Exception) -> _Stop:
        self.record(kind, time.perf_counter() - began, type(exc).__name__)
        return _Stop()

    def answered(self, kind: str, began: float, status: int) -> None:
        self.record(kind, time.perf_counter() - began, status)
        if status >= 400:
            raise _Stop


def _drive_thread(server: ServeProcess, k: int, answers: int, body: dict,
                  start: threading.Barrier, timing: _Timing) -> None:
    """One client in its own thread, with an httpx client."""
    import httpx

    with server.client() as http:
        def call(kind: str, method: str, path: str, json) -> dict:
            began = timing.begin(kind)
            try:
                response = http.request(method, path, json=json)
            except httpx.HTTPError as exc:
                raise timing.failed(kind, began, exc) from exc
            timing.answered(kind, began, response.status_code)
            return response.json()

        start.wait()
        script = _script(k, answers, body)
        try:
            step = next(script)
            while True:
                step = script.send(call(*step))
        except (_Stop, StopIteration):
            return
        except Exception as exc:  # a response the client could not read: an error too
            timing.record("client", None, type(exc).__name__)


def _run_threads(server: ServeProcess, clients: int, answers: int, body: dict,
                 deadline: float, record) -> float:
    start = threading.Barrier(clients + 1)
    timing = _Timing(deadline, record)
    threads = [threading.Thread(target=_drive_thread,
                                args=(server, k, answers, body, start, timing))
               for k in range(clients)]
    for thread in threads:
        thread.start()
    start.wait()
    began = time.perf_counter()
    for thread in threads:
        thread.join()
    return time.perf_counter() - began


async def _run_async(server: ServeProcess, clients: int, answers: int, body: dict,
                     deadline: float, record) -> float:
    from .load_client import Connection, HTTPError

    start, timing = asyncio.Event(), _Timing(deadline, record)

    async def drive(k: int) -> None:
        http = Connection("127.0.0.1", server.port, {"Authorization": f"Bearer {server.token}"})

        async def call(kind: str, method: str, path: str, json) -> dict:
            began = timing.begin(kind)
            try:
                response = await asyncio.wait_for(http.request(method, path, json),
                                                  REQUEST_TIMEOUT)
            except (TimeoutError, HTTPError, OSError) as exc:
                raise timing.failed(kind, began, exc) from exc
            timing.answered(kind, began, response.status)
            return response.json()

        await start.wait()
        script = _script(k, answers, body)
        try:
            step = next(script)
            while True:
                step = script.send(await call(*step))
        except (_Stop, StopIteration):
            pass
        except Exception as exc:  # a response the client could not read: an error too
            timing.record("client", None, type(exc).__name__)
        finally:
            await http.close()

    tasks = [asyncio.create_task(drive(k)) for k in range(clients)]
    await asyncio.sleep(0)  # every client waits at the start
    began = time.perf_counter()
    start.set()
    await asyncio.gather(*tasks)
    return time.perf_counter() - began


CLIENTS = ("asyncio", "httpx")


def throughput(clients: int = 20, answers: int = 20, workers: int = 2,
               query_mode: str = "pair", settings: dict | None = None,
               time_limit: float = 600.0, db_url: str | None = None,
               client: str = "asyncio") -> dict:
    """One run: requests per second and answer latency of a real server under load.

    The server gets a temporary SQLite file unless ``db_url`` names a database
    (its sessions stay there).  ``client`` is one of :data:`CLIENTS`.
    """
    from sqlalchemy.engine import make_url

    if client not in CLIENTS:
        raise ValueError(f"client: one of {', '.join(CLIENTS)}, not {client!r}")
    with tempfile.TemporaryDirectory() as tmp:
        url = db_url or f"sqlite:///{tmp}/bench.sqlite"
        server = ServeProcess(url, workers, tmp)
        records: list[tuple[str, float | None, object]] = []
        lock = threading.Lock()

        def record(kind, seconds, outcome):
            with lock:
                records.append((kind, seconds, outcome))

        body = {"method": "ppl", "query_mode": query_mode, "settings": dict(settings or {})}
        deadline = time.monotonic() + time_limit
        load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
        if client == "asyncio":
            from . import load_client  # noqa: F401  imported before the clock starts
        try:
            server_cpu, client_cpu = server.cpu_seconds(), time.process_time()
            if client == "httpx":
                wall = _run_threads(server, clients, answers, body, deadline, record)
            else:
                wall = asyncio.run(_run_async(server, clients, answers, body, deadline, record))
            client_cpu = time.process_time() - client_cpu
            after = server.cpu_seconds()
            server_cpu = None if server_cpu is None or after is None else after - server_cpu
        finally:
            server.stop()
    ok = [isinstance(outcome, int) and outcome < 400 for _, _, outcome in records]
    done = [(kind, seconds) for (kind, seconds, _), good in zip(records, ok, strict=True) if good]
    answer_times = [seconds for kind, seconds in done if kind == "answer"]
    return {
        "workers": workers, "clients": clients, "answers_per_client": answers,
        "database": make_url(url).get_backend_name() + ("" if db_url else " (temporary file)"),
        "query_mode": query_mode, "settings": body["settings"] or "default", "client": client,
        "requests": len(done), "answers": len(answer_times),
        "errors": sum(1 for (_, _, outcome), good in zip(records, ok, strict=True)
                      if not good and outcome != "deadline"),
        "stopped_by_deadline": sum(1 for _, _, outcome in records if outcome == "deadline"),
        "seconds": wall, "requests_per_second": len(done) / wall,
        "answers_per_second": len(answer_times) / wall,
        "answer_median_ms": 1000 * statistics.median(answer_times) if answer_times else None,
        "answer_p95_ms": 1000 * p95(answer_times) if answer_times else None,
        # Per request of the run (creations and first queries included).
        "client_cpu_ms_per_request": 1000 * client_cpu / len(records) if records else None,
        "server_cpu_ms_per_request": (1000 * server_cpu / len(records)
                                      if records and server_cpu is not None else None),
        "load_before": round(load_before, 2) if load_before is not None else None,
    }


def throughput_comparison(workers: Sequence[int] = (1, 2), repeats: int = 3,
                          progress=None, **kwargs) -> list[dict]:
    """:func:`throughput` ``repeats`` times for each number of workers: medians, ratios.

    Runs alternate between the numbers of workers, so that a change in the
    machine's load over the runs falls on all of them alike.
    """
    runs: dict[int, list[dict]] = {n: [] for n in workers}
    for k in range(repeats):
        for n in workers:
            if progress:
                progress(f"API throughput: {n} worker(s), run {k + 1} of {repeats} …")
            runs[n].append(throughput(workers=n, **kwargs))
    rows = []
    for n in workers:
        these = runs[n]
        rows.append({
            **these[0],
            **{key: _median_or_none([r[key] for r in these])
               for key in ("seconds", "requests_per_second", "answers_per_second",
                           "answer_median_ms", "answer_p95_ms", "client_cpu_ms_per_request",
                           "server_cpu_ms_per_request", "load_before")},
            "requests": sum(r["requests"] for r in these),
            "answers": sum(r["answers"] for r in these),
            "errors": sum(r["errors"] for r in these),
            "stopped_by_deadline": sum(r["stopped_by_deadline"] for r in these),
            "repeats": repeats,
            "requests_per_second_runs": [r["requests_per_second"] for r in these],
        })
    for row in rows:
        row["ratio_to_first"] = row["requests_per_second"] / rows[0]["requests_per_second"]
    return rows


def _median_or_none(values: Sequence[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


CLIENT_WORDS = {
    "asyncio": "client connections on one event loop in the bench's process (aiohttp "
               "clients of one connection each, `prefpolicy.bench.load_client`)",
    "httpx": "client threads (one httpx client each)"}


def throughput_markdown(rows: Sequence[dict]) -> str:
    first = rows[0]
    settings = first["settings"]
    budget = "the default self-training budget" if settings == "default" else \
        "self-training " + ", ".join(f"{k} = {v}" for k, v in settings.items())
    lines = [f"A real `prefpolicy serve --workers N` on {first['database']}, loopback only; "
             f"{first['clients']} {CLIENT_WORDS[first.get('client', 'httpx')]}, each creating "
             f"its own ppl session in `{first['query_mode']}` mode ({budget}) and answering "
             f"{first['answers_per_client']} queries as the oracle. Requests are the "
             "creation, the first query and the answers; latency is the answers'. "
             f"Medians of {first['repeats']} runs per row (runs alternate between the rows); "
             "requests and errors are totals over the runs. The clients share the cores "
             "with the server; the CPU each side spent is per request of the run "
             "(the server's worker processes included).", "",
             "| workers | requests | errors | wall (s) | requests/s | answers/s "
             f"| answer median (ms) | answer p95 (ms) | × {first['workers']} worker"
             f"{'s' if first['workers'] > 1 else ''} | server CPU (ms/request) "
             "| client CPU (ms/request) | load before |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['workers']} | {r['requests']} | {r['errors']} | {r['seconds']:.1f} | "
                     f"{r['requests_per_second']:.1f} | {r['answers_per_second']:.1f} | "
                     f"{_fmt(r['answer_median_ms'])} | {_fmt(r['answer_p95_ms'])} | "
                     f"{r['ratio_to_first']:.2f} | {_fmt(r.get('server_cpu_ms_per_request'))} | "
                     f"{_fmt(r.get('client_cpu_ms_per_request'))} | "
                     f"{_fmt(r['load_before'], 2)} |")
    return "\n".join(lines)


def _fmt(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"
