"""The REST API's speed, never asserted in tests.

``answer_latency``: an in-process app on a temporary SQLite file grows one
session per query mode with the oracle (the learner's default budget) to each
archive size, then times ``POST …/answers`` repeatedly at exactly that size,
undoing each timed answer.  The time covers everything a request does: load
the latest snapshot, rebuild the learner, tell, self-train the next proposal,
store answer, snapshot and policies, and render the next query.  The
learner's own ``tell`` (fit J_t, self-train the next proposal) is timed apart
on the same state, as its share of the request.

The throughput under concurrent clients is measured in :mod:`prefpolicy.bench.load`.

Run ``python -m prefpolicy.bench.api [--out FILE]`` for the latency table alone.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

from ..server.threads import one_thread
from .load import oracle_answer, p95


def _tell_seconds(app, sid: str, ranking, repeats: int) -> list[float]:
    """The learner's own share: ``tell`` alone, on the learner rebuilt from the latest snapshot."""
    from ..service.records import learner_after
    from .timing import tell_seconds

    with app.state.service.db.read() as repo:
        row = repo.session("bench", sid)
        # Whole, so that every repeat starts from the same state with no database read.
        state = learner_after(repo, row, repo.n_answers(sid)).state_dict()
    return tell_seconds(state, ranking, repeats)


@contextmanager
def _in_process_client(tmp: str, password: str | None = None, **settings):
    """A TestClient of an app on a SQLite file in ``tmp``, started as a server starts
    it, and an API token of its user ``bench`` (sent by the client)."""
    with warnings.catch_warnings():
        # Starlette would prefer another HTTP client than httpx; this one works.
        warnings.filterwarnings("ignore", message="Using `httpx` with `starlette.testclient`")
        from fastapi.testclient import TestClient

    from ..api import Settings, create_app

    app = create_app(Settings(database_url=f"sqlite:///{tmp}/bench.sqlite", **settings))
    token = app.state.accounts.add_user("bench", password)
    with TestClient(app, headers={"Authorization": f"Bearer {token}"}) as client:
        yield client, token


# The latency targets: pair and ranking modes to 400, archive mode
# (the whole archive shown) to 200.
DEFAULT_PLAN = {"pair": (10, 50, 200, 400), "ranking": (10, 50, 200, 400),
                "archive": (10, 50, 200)}
# Answers one ``auto`` request may give while a session grows to a size (the most
# it takes; the service stops it earlier where its work would pass a request's).
GROW_STEP = 200


def answer_latency(plan: Mapping[str, Sequence[int]] = DEFAULT_PLAN, repeats: int = 20,
                   method: str = "ppl") -> list[dict]:
    """Median and 95th percentile of answer → next query, in ms, per (mode, archive size).

    ``plan`` maps each query mode to its archive sizes; one session per mode
    grows through them.
    """
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with _in_process_client(tmp) as (client, _):
            return _latencies(client, plan, repeats, method)


def _latencies(client, plan: Mapping[str, Sequence[int]], repeats: int,
               method: str) -> list[dict]:
    rows = []
    for mode, sizes in plan.items():
        session = client.post("/api/sessions", json={
            "name": f"bench {mode}", "method": method, "query_mode": mode, "seed": 0,
            "expert": {"kind": "emulated"}}).json()
        sid = session["id"]
        for size in sorted(sizes):
            while (calls := client.get(f"/api/sessions/{sid}").json()["n_calls"]) < size:
                grown = client.post(f"/api/sessions/{sid}/auto",
                                    json={"n": min(GROW_STEP, size - calls)})
                assert grown.status_code == 200, grown.text
            query = client.get(f"/api/sessions/{sid}/query").json()
            times = []
            for _ in range(repeats):
                seconds, after = _timed_answer(client, sid, query)
                times.append(seconds)
                query = _undo(client, sid, after)  # the same query, under a new id
            tell = statistics.median(_tell_seconds(client.app, sid, oracle_answer(query),
                                                   repeats))
            median = statistics.median(times)
            in_a_row = _answers_in_a_row(client, sid, query, repeats)
            rows.append({"query_mode": mode, "archive": size, "shown": len(query["policies"]),
                         "median_ms": 1000 * median, "p95_ms": 1000 * p95(times),
                         "tell_ms": 1000 * tell, "tell_share": tell / median,
                         "in_a_row_median_ms": 1000 * statistics.median(in_a_row),
                         "in_a_row_p95_ms": 1000 * p95(in_a_row), "repeats": repeats})
    return rows


def _timed_answer(client, sid: str, query: dict) -> tuple[float, dict]:
    """The oracle's answer to ``query``: its seconds, and the next query."""
    body = {"query_id": query["id"], "ranking": oracle_answer(query)}
    start = time.perf_counter()
    response = client.post(f"/api/sessions/{sid}/answers", json=body)
    seconds = time.perf_counter() - start
    assert response.status_code == 200, response.text
    return seconds, response.json()


def _answers_in_a_row(client, sid: str, query: dict, repeats: int) -> list[float]:
    """``repeats`` answers timed one after the other, as an expert gives them (the
    server keeps the learner between them), after one untimed; all undone after."""
    _, query = _timed_answer(client, sid, query)
    times = []
    for _ in range(repeats):
        seconds, query = _timed_answer(client, sid, query)
        times.append(seconds)
    for _ in range(repeats + 1):
        query = _undo(client, sid, query)
    return times


def _undo(client, sid: str, query: dict) -> dict:
    """Undo the answer before ``query`` (the open one); the query it reopens."""
    response = client.post(f"/api/sessions/{sid}/undo", json={"query_id": query["last_query_id"]})
    assert response.status_code == 200, response.text
    return response.json()


def auth_costs(repeats: int = 20) -> dict:
    """What credentials cost a request: medians in ms, in process, on a temporary SQLite file.

    ``health`` is a request that needs no credentials, ``token`` the cheapest one
    that does (``GET /api/auth/me`` with a Bearer token: one indexed lookup of
    its SHA-256); ``login_ok`` and ``login_wrong`` are password sign-ins (argon2
    with argon2-cffi's defaults, then a write).
    """
    from ..service.accounts import SignInPolicy

    password = "benchmark password"
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # No lock-out here: the wrong passwords are timed, not limited.
        policy = SignInPolicy(max_failures_per_name=10**9, max_failures_per_client=10**9)
        with _in_process_client(tmp, password, sign_in=policy) as (client, _):
            return _auth_times(client, password, repeats)


def _auth_times(client, password: str, repeats: int) -> dict:
    anonymous = {"Authorization": ""}
    calls = {
        "health": lambda: client.get("/api/health", headers=anonymous),
        "token": lambda: client.get("/api/auth/me"),
        "login_ok": lambda: client.post("/api/auth/login", headers=anonymous,
                                        json={"name": "bench", "password": password}),
        "login_wrong": lambda: client.post("/api/auth/login", headers=anonymous,
                                           json={"name": "bench", "password": "wrong!!"}),
    }
    result = {"repeats": repeats}
    for name, call in calls.items():
        call()  # warm-up
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            call()
            times.append(time.perf_counter() - start)
            client.cookies.clear()
        result[f"{name}_ms"] = 1000 * statistics.median(times)
    return result


def markdown(rows: Sequence[dict]) -> str:
    lines = ["| query mode | archive size | policies shown | median (ms) | p95 (ms) "
             "| of which learner.tell (ms) | tell / request | in a row: median (ms) "
             "| in a row: p95 (ms) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['query_mode']} | {r['archive']} | {r['shown']} | {r['median_ms']:.1f} | "
              f"{r['p95_ms']:.1f} | {r['tell_ms']:.1f} | {r['tell_share']:.2f} | "
              f"{r['in_a_row_median_ms']:.1f} | {r['in_a_row_p95_ms']:.1f} |" for r in rows]
    return "\n".join(lines)


def parse_plan(text: str) -> dict[str, tuple[int, ...]]:
    """``pair=10,50;archive=10,200`` → {"pair": (10, 50), "archive": (10, 200)}."""
    plan = {}
    for part in filter(None, (p.strip() for p in text.split(";"))):
        mode, _, sizes = part.partition("=")
        plan[mode.strip()] = tuple(int(s) for s in sizes.split(","))
    return plan


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plan", default=";".join(f"{m}={','.join(map(str, s))}"
                                                   for m, s in DEFAULT_PLAN.items()),
                        help="query modes and their archive sizes, e.g. pair=10,400;archive=200")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--out", type=Path, help="Also write the table to this markdown file.")
    args = parser.parse_args(argv)
    with one_thread():  # as the server runs
        rows = answer_latency(parse_plan(args.plan), args.repeats)
    table = markdown(rows)
    print(table)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("# REST API: answer → next query latency\n\n"
                            "In-process app, SQLite file, ppl with the default self-training "
                            f"budget, {args.repeats} repeats per row "
                            "(`python -m prefpolicy.bench.api`).\n\n" + table + "\n")


if __name__ == "__main__":
    main()
