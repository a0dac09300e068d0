"""Other users' answers while long work runs as a job, never asserted in tests.

A real ``prefpolicy serve`` (one server process and its pool of one job process) on a
temporary SQLite file.  One user grows a session of ``answers`` answers (the
self-training budget of ``job_settings``); another user answers ``timed`` queries of a
new session of their own, in a row, as the oracle, and every answer is timed: first
with the server idle, then while the first user's replay of the long session runs as a
job, then while its import runs as one.  A thread keeps that job under way for the
whole of a phase (a new one as soon as the last is done).  The other user's sessions
have the same seed and settings in every phase, so that their answers do the same work
and only the job beside them differs.

Run ``python -m prefpolicy.bench.jobs [--out FILE]`` for this table alone.

It measures the jobs of `service/jobs.py` through their routes, `api/routes/jobs.py`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import threading
import time

from .load import oracle_answer, p95
from .serve_process import ServeProcess, api_token

JOB_SETTINGS = {"rounds": 3, "offspring": 5}
CLINICIAN: dict = {}  # a new session's defaults: ppl-ei, its self-training budget


def _grow(http, answers: int, settings: dict) -> str:
    sid = http.post("/api/sessions", json={"name": "long", "seed": 5,
                                           "settings": settings}).json()["id"]
    while (n := http.get(f"/api/sessions/{sid}").json()["n_answers"]) < answers:
        response = http.post(f"/api/sessions/{sid}/auto", json={"n": min(200, answers - n)})
        response.raise_for_status()
    return sid


class _KeepBusy(threading.Thread):
    """Keeps one job of ``start(http)`` under way until stopped; counts the jobs and the
    answers they re-ran, and the seconds they ran."""

    def __init__(self, http, start):
        super().__init__(daemon=True)
        self.http, self.start_job = http, start
        self.stop_event, self.running = threading.Event(), threading.Event()
        self.jobs, self.rerun, self.current, self.states = 0, 0, 0, []
        self.error: Exception | None = None

    def run(self) -> None:
        try:
            self._keep_busy()
        except Exception as exc:  # noqa: BLE001 - told to the bench's thread
            self.error = exc
            self.running.set()

    def _keep_busy(self) -> None:
        while not self.stop_event.is_set():
            response = self.start_job(self.http)
            if response.status_code != 202:
                raise RuntimeError(f"not a job: {response.status_code} {response.text[:200]}")
            location = response.headers["Location"]
            while not self.stop_event.is_set():
                job = self.http.get(location).json()
                if job["state"] == "running":
                    self.running.set()
                self.current = job["done"]
                if job["state"] in ("done", "failed"):
                    self.states.append(job["state"])
                    self.jobs += 1
                    self.rerun += job["done"]
                    self.current = 0
                    break
                time.sleep(0.2)

    def stop(self) -> None:
        self.stop_event.set()
        self.join()
        self.rerun += self.current  # the job under way, as far as it got


def _answers(server: ServeProcess, token: str, timed: int, seed: int) -> list[float]:
    """``timed`` answers of a new session of the other user, each timed (seconds)."""
    import httpx

    with httpx.Client(base_url=server.url, timeout=120,
                      headers={"Authorization": f"Bearer {token}"}) as http:
        sid = http.post("/api/sessions", json={"name": "clinician", "seed": seed,
                                               **CLINICIAN}).json()["id"]
        query = http.get(f"/api/sessions/{sid}/query").json()
        times = []
        for _ in range(timed):
            began = time.perf_counter()
            response = http.post(f"/api/sessions/{sid}/answers", json={
                "query_id": query["id"], "ranking": oracle_answer(query), "source": "script"})
            times.append(time.perf_counter() - began)
            response.raise_for_status()
            query = response.json()
    return times


def _row(phase: str, times: list[float], loads: list[float], jobs: int, rerun: int,
         seconds: float) -> dict:
    return {"phase": phase, "answers": len(times),
            "median_ms": 1000 * statistics.median(times), "p95_ms": 1000 * p95(times),
            "jobs": jobs, "rerun_per_second": rerun / seconds if rerun else None,
            "load_before": statistics.median(loads)}


def job_latency(answers: int = 200, timed: int = 40, repeats: int = 3,
                job_settings: dict | None = None) -> dict:
    """Another user's answer latency idle, during a replay job and during an import job:
    ``repeats`` rounds of the three phases in turn, each phase's answers pooled."""
    import httpx

    settings = dict(JOB_SETTINGS if job_settings is None else job_settings)
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{tmp}/bench.sqlite"
        server = ServeProcess(url, 1, tmp)
        try:
            other = api_token(url, "clinician")
            with server.client() as http:
                sid = _grow(http, answers, settings)
                doc = http.get(f"/api/sessions/{sid}/export").content
            _answers(server, other, 3, seed=1)  # warm: the first requests' imports
            phases = {
                "idle": None,
                f"during a replay job of {answers} answers":
                    lambda own: own.post(f"/api/sessions/{sid}/replay"),
                f"during an import job of {answers} answers":
                    lambda own: own.post("/api/sessions/import", content=doc,
                                         headers={"Content-Type": "application/json"})}
            pooled = {phase: {"times": [], "loads": [], "jobs": 0, "rerun": 0, "seconds": 0.0}
                      for phase in phases}
            for _ in range(repeats):
                for phase, start in phases.items():
                    got = pooled[phase]
                    with httpx.Client(base_url=server.url, timeout=120, headers={
                            "Authorization": f"Bearer {server.token}"}) as own:
                        busy = None if start is None else _KeepBusy(own, start)
                        if busy is not None:
                            busy.start()
                            busy.running.wait(120)
                            if busy.error is not None:
                                raise busy.error
                        got["loads"].append(os.getloadavg()[0])
                        began = time.perf_counter()
                        got["times"] += _answers(server, other, timed, seed=2)
                        got["seconds"] += time.perf_counter() - began
                        if busy is not None:
                            busy.stop()
                            got["jobs"] += busy.jobs
                            got["rerun"] += busy.rerun
        finally:
            server.stop()
    rows = [_row(phase, **got) for phase, got in pooled.items()]
    idle = rows[0]["p95_ms"]
    for row in rows:
        row["p95_ratio_to_idle"] = row["p95_ms"] / idle
    return {"answers": answers, "timed": timed, "repeats": repeats, "job_settings": settings,
            "clinician": CLINICIAN or "a new session's defaults", "rows": rows}


def markdown(result: dict) -> str:
    settings = ", ".join(f"{k} = {v}" for k, v in result["job_settings"].items())
    lines = [f"A real `prefpolicy serve` (one server process, one job process) on a "
             f"temporary SQLite file, loopback only. One user's session of "
             f"{result['answers']} answers (self-training {settings}) is replayed, then "
             f"imported, as jobs, one after another for the whole phase; another user "
             f"answers {result['timed']} queries of a new session with a new session's "
             f"defaults (ppl-ei, one patient, its self-training budget; the same seed in "
             f"every phase) in a row, each timed. {result['repeats']} rounds of the three "
             f"phases in turn, each phase's answers pooled. Jobs run is how many ended "
             f"in the phase, answers re-run/s the jobs' pace (the one under way counted as "
             f"far as it got); the load average is the machine's median as the phase began "
             f"(it has {os.cpu_count()} cores).", "",
             "| phase | answers | median (ms) | p95 (ms) | p95 × idle | jobs run "
             "| answers re-run/s | load before |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in result["rows"]:
        rate = "–" if r["rerun_per_second"] is None else f"{r['rerun_per_second']:.1f}"
        lines.append(f"| {r['phase']} | {r['answers']} | {r['median_ms']:.1f} | "
                     f"{r['p95_ms']:.1f} | {r['p95_ratio_to_idle']:.2f} | {r['jobs']} | {rate} | "
                     f"{r['load_before']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="JSON results")
    parser.add_argument("--answers", type=int, default=200)
    parser.add_argument("--timed", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from ..server.threads import one_thread

    with one_thread():
        result = job_latency(args.answers, args.timed, args.repeats)
    if args.out:
        with open(args.out, "w") as out:
            json.dump(result, out, indent=1)
    print(markdown(result))


if __name__ == "__main__":
    main()
