"""How much memory a server takes to export a long session; never asserted in tests.

Two steps, since the largest sessions take an hour to grow and a minute to export:

``python -m prefpolicy.bench.export grow --db sqlite:///big.sqlite --patients 64``
    grows one session through the app in-process, the oracle answering (``auto``, as
    the API does), until the learner refuses the next refit (what bounds a session's
    length) or ``--seconds`` have passed, printing its size as it goes.

``python -m prefpolicy.bench.export measure --db sqlite:///big.sqlite``
    starts a real ``prefpolicy serve`` on that database and downloads every session's
    export, JSON then CSV, printing the bytes, the seconds and the server's resident
    memory before and at its peak during each download (Linux: the peak is reset
    through ``/proc/PID/clear_refs`` before each one).  ``--code DIR`` serves with the
    ``backend`` folder of another checkout, to compare versions on the same sessions;
    ``--save DIR`` keeps the files.
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import tempfile
import time
from pathlib import Path

from .serve_process import ServeProcess, api_token, process_tree

USER = "bench"
# A proposal as cheap as the creation limits allow: the time goes into answers and
# refits, which are what make a session long.
CHEAPEST = {"rounds": 1, "offspring": 1}


def grow(db_url: str, *, patients: int = 64, horizon: int = 120, method: str = "ppl",
         query_mode: str = "pair", seconds: float = 3600, seed: int = 3,
         session: str | None = None) -> None:
    """Grow one session on ``db_url`` (a new one, or ``session``) until a refit is
    refused or ``seconds`` pass."""
    from fastapi.testclient import TestClient

    from ..api import Settings, create_app

    app = create_app(Settings(database_url=db_url))
    http = TestClient(app, headers={"Authorization": f"Bearer {api_token(db_url, USER)}"})
    body = {"name": f"{method} {query_mode}, {patients} patients, {horizon} months",
            "seed": seed, "horizon": horizon, "method": method, "query_mode": query_mode,
            "settings": CHEAPEST, **({"cohort": {"size": patients}} if patients > 1 else {})}
    sid = session
    if sid is None:
        created = http.post("/api/sessions", json=body)
        created.raise_for_status()
        sid = created.json()["id"]
    began = time.monotonic()
    while time.monotonic() - began < seconds:
        response = http.post(f"/api/sessions/{sid}/auto", json={"n": 50})
        n = http.get(f"/api/sessions/{sid}").json()["n_answers"]
        why = (response.headers.get("Prefpolicy-Auto-Stopped") if response.status_code == 200
               else response.json()["detail"])
        print(f"{time.monotonic() - began:7.0f} s  {n} answers  {why or ''}", flush=True)
        if response.status_code != 200:
            break
    with app.state.service.db.read() as repo:
        print(f"session {sid}: {repo.n_answers(sid)} answers, {repo.n_policies(sid)} policies")


def _status_mib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) // 1024
    return 0


def measure(db_url: str, code: str | None = None, save: str | None = None) -> None:
    """Every session's JSON and CSV export from a real server, with its peak memory;
    the files are written to the folder ``save`` if given."""
    database = db_url.removeprefix("sqlite:///")
    sids = [row[0] for row in sqlite3.connect(database).execute("SELECT id FROM sessions")]
    if code is not None:
        os.environ["PYTHONPATH"] = str(Path(code).resolve())
    with tempfile.TemporaryDirectory() as work:
        server = ServeProcess(db_url, 1, work, timeout=300, user=USER)
        try:
            pids = process_tree(server.process.pid)
            with server.client(timeout=3600) as http:
                for sid in sids:
                    for kind in ("json", "csv"):
                        http.get("/api/health")
                        before = max(_status_mib(p, "VmRSS") for p in pids)
                        for p in pids:
                            Path(f"/proc/{p}/clear_refs").write_text("5")
                        began, size = time.monotonic(), 0
                        path = Path(save or os.devnull)
                        with http.stream("GET", f"/api/sessions/{sid}/export?format={kind}"
                                         ) as response, open(path / f"{sid}.{kind}" if save
                                                             else path, "wb") as file:
                            for chunk in response.iter_bytes():
                                size += len(chunk)
                                file.write(chunk)
                        peak = max(_status_mib(p, "VmHWM") for p in pids)
                        print(f"{sid} {kind:4} {response.status_code} {size:>13,} bytes "
                              f"{time.monotonic() - began:6.1f} s  RSS {before} MiB before, "
                              f"{peak} MiB at the peak", flush=True)
        finally:
            server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    steps = parser.add_subparsers(dest="step", required=True)
    growing = steps.add_parser("grow", help="grow one long session")
    growing.add_argument("--db", required=True, help="a SQLAlchemy URL")
    growing.add_argument("--patients", type=int, default=64)
    growing.add_argument("--horizon", type=int, default=120)
    growing.add_argument("--method", default="ppl")
    growing.add_argument("--mode", default="pair", help="the query mode")
    growing.add_argument("--seconds", type=float, default=3600)
    growing.add_argument("--session", help="grow this session of the database further")
    measuring = steps.add_parser("measure", help="export every session of a SQLite file")
    measuring.add_argument("--db", required=True, help="sqlite:///PATH")
    measuring.add_argument("--code", help="the backend folder of the server to measure")
    measuring.add_argument("--save", help="a folder to write the exports to")
    args = parser.parse_args()
    if args.step == "grow":
        grow(args.db, patients=args.patients, horizon=args.horizon, method=args.method,
             query_mode=args.mode, seconds=args.seconds, session=args.session)
    else:
        measure(args.db, args.code, args.save)


if __name__ == "__main__":
    main()
