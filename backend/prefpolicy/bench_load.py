"""The REST API under load (``prefpolicy bench``), never asserted in tests.

``throughput``: a real ``prefpolicy serve --workers N`` on a temporary SQLite
file, loopback only, and concurrent clients (threads, one httpx client each),
each driving its own session with a scripted oracle for a fixed number of
answers; every request is timed.  The run is bounded in requests (clients ×
answers) and in time (a deadline, after which clients stop).
"""

from __future__ import annotations

import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path


def oracle_answer(query: dict) -> list[list[int]]:
    scored = sorted((max(max(p["trajectory"]["tumor"]), max(p["trajectory"]["toxicity"])), p["id"])
                    for p in query["policies"])
    return [[pid] for _, pid in scored]


def p95(values: Sequence[float]) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))]


# ---------------------------------------------------------------------------- throughput
REQUEST_TIMEOUT = 120.0  # seconds; a request slower than this counts as an error


class _Stop(Exception):
    """A client gives up its session: an error, or the run's deadline."""


def free_port() -> int:
    """A loopback port free at the time of asking."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class ServeProcess:
    """``prefpolicy serve`` in a child process on a free loopback port, up once it answers
    /api/health (shared with the end-to-end tests); ``token`` is an API token of ``user``
    (created, token-only, when missing)."""

    def __init__(self, db_url: str, workers: int, workdir, timeout: float = 120.0,
                 user: str = "bench"):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = Path(workdir) / f"serve-{self.port}.log"
        with open(self.log, "wb") as log:  # the child keeps its own handle
            self.process = subprocess.Popen(
                [sys.executable, "-m", "prefpolicy.cli", "serve", "--host", "127.0.0.1",
                 "--port", str(self.port), "--db", db_url, "--workers", str(workers)],
                cwd=workdir, stdout=log, stderr=subprocess.STDOUT)
        self._wait_until_up(timeout)
        self.token = api_token(db_url, user)

    def client(self, timeout: float = REQUEST_TIMEOUT, **kwargs):
        """An httpx client of this server, authenticated as the user."""
        import httpx

        return httpx.Client(base_url=self.url, timeout=timeout,
                            headers={"Authorization": f"Bearer {self.token}"}, **kwargs)

    def _wait_until_up(self, timeout: float) -> None:
        import httpx

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"prefpolicy serve exited:\n{self.log.read_text()}")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"prefpolicy serve did not come up:\n{self.log.read_text()}")

    def kill(self) -> None:
        """SIGKILL: no shutdown handlers, no flushing — as a crash."""
        self.process.kill()
        self.process.wait(timeout=10)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.kill()


def api_token(db_url: str, user: str) -> str:
    """A new API token of ``user`` on the database, the user created when missing."""
    from .accounts import Accounts
    from .service import Conflict
    from .store import Database

    db = Database(db_url)
    try:
        accounts = Accounts(db)
        try:
            return accounts.add_user(user)
        except Conflict:
            return accounts.issue_token(user, "benchmark")[1]
    finally:
        db.dispose()


def _drive_session(server: ServeProcess, k: int, answers: int, body: dict,
                   start: threading.Barrier, deadline: float, record) -> None:
    """One client: create a session, fetch its query, answer ``answers`` times as the oracle."""
    import httpx

    with server.client() as http:
        def call(kind: str, method: str, path: str, **kwargs) -> dict:
            if time.monotonic() > deadline:
                record(kind, None, "deadline")
                raise _Stop
            began = time.perf_counter()
            try:
                response = http.request(method, path, **kwargs)
            except httpx.HTTPError as exc:
                record(kind, time.perf_counter() - began, type(exc).__name__)
                raise _Stop from exc
            record(kind, time.perf_counter() - began, response.status_code)
            if response.status_code >= 400:
                raise _Stop
            return response.json()

        start.wait()
        try:
            sid = call("create", "POST", "/api/sessions",
                       json={**body, "name": f"client {k}", "seed": k})["id"]
            query = call("query", "GET", f"/api/sessions/{sid}/query")
            for _ in range(answers):
                query = call("answer", "POST", f"/api/sessions/{sid}/answers",
                             json={"query_id": query["id"], "ranking": oracle_answer(query),
                                   "source": "script"})
        except _Stop:
            return
        except Exception as exc:  # a response the client could not read: an error too
            record("client", None, type(exc).__name__)


def throughput(clients: int = 20, answers: int = 20, workers: int = 2,
               query_mode: str = "pair", settings: dict | None = None,
               time_limit: float = 600.0, db_url: str | None = None) -> dict:
    """One run: requests per second and answer latency of a real server under load.

    The server gets a temporary SQLite file unless ``db_url`` names a database
    (its sessions stay there).
    """
    from sqlalchemy.engine import make_url

    with tempfile.TemporaryDirectory() as tmp:
        url = db_url or f"sqlite:///{tmp}/bench.sqlite"
        server = ServeProcess(url, workers, tmp)
        records: list[tuple[str, float | None, object]] = []
        lock = threading.Lock()

        def record(kind, seconds, outcome):
            with lock:
                records.append((kind, seconds, outcome))

        body = {"method": "ppl", "query_mode": query_mode, "settings": dict(settings or {})}
        start = threading.Barrier(clients + 1)
        deadline = time.monotonic() + time_limit
        threads = [threading.Thread(target=_drive_session,
                                    args=(server, k, answers, body, start, deadline, record))
                   for k in range(clients)]
        load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
        try:
            for thread in threads:
                thread.start()
            start.wait()
            began = time.perf_counter()
            for thread in threads:
                thread.join()
            wall = time.perf_counter() - began
        finally:
            server.stop()
    ok = [isinstance(outcome, int) and outcome < 400 for _, _, outcome in records]
    done = [(kind, seconds) for (kind, seconds, _), good in zip(records, ok) if good]
    answer_times = [seconds for kind, seconds in done if kind == "answer"]
    return {
        "workers": workers, "clients": clients, "answers_per_client": answers,
        "database": make_url(url).get_backend_name() + ("" if db_url else " (temporary file)"),
        "query_mode": query_mode, "settings": body["settings"] or "default",
        "requests": len(done), "answers": len(answer_times),
        "errors": sum(1 for (_, _, outcome), good in zip(records, ok)
                      if not good and outcome != "deadline"),
        "stopped_by_deadline": sum(1 for _, _, outcome in records if outcome == "deadline"),
        "seconds": wall, "requests_per_second": len(done) / wall,
        "answers_per_second": len(answer_times) / wall,
        "answer_median_ms": 1000 * statistics.median(answer_times) if answer_times else None,
        "answer_p95_ms": 1000 * p95(answer_times) if answer_times else None,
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
                           "answer_median_ms", "answer_p95_ms", "load_before")},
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


def throughput_markdown(rows: Sequence[dict]) -> str:
    first = rows[0]
    settings = first["settings"]
    budget = "the default self-training budget" if settings == "default" else \
        "self-training " + ", ".join(f"{k} = {v}" for k, v in settings.items())
    lines = [f"A real `prefpolicy serve --workers N` on {first['database']}, loopback only; "
             f"{first['clients']} client threads (one httpx client each), each creating its own "
             f"ppl session in `{first['query_mode']}` mode ({budget}) and answering "
             f"{first['answers_per_client']} queries as the oracle. Requests are the "
             "creation, the first query and the answers; latency is the answers'. "
             f"Medians of {first['repeats']} runs per row (runs alternate between the rows); "
             "requests and errors are totals over the runs. The clients share the cores "
             "with the server.", "",
             "| workers | requests | errors | wall (s) | requests/s | answers/s "
             f"| answer median (ms) | answer p95 (ms) | × {first['workers']} worker"
             f"{'s' if first['workers'] > 1 else ''} | load before |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['workers']} | {r['requests']} | {r['errors']} | {r['seconds']:.1f} | "
                     f"{r['requests_per_second']:.1f} | {r['answers_per_second']:.1f} | "
                     f"{_fmt(r['answer_median_ms'])} | {_fmt(r['answer_p95_ms'])} | "
                     f"{r['ratio_to_first']:.2f} | {_fmt(r['load_before'], 2)} |")
    return "\n".join(lines)


def _fmt(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"
