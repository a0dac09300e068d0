"""Builders shared by the store, API and end-to-end tests (plain functions, no fixtures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from prefpolicy.api import Settings, create_app
from prefpolicy.bench.serve_process import ServeProcess

# The learner's self-training budget does not matter to what these tests check.
FAST = {"rounds": 3, "offspring": 5}


def db_url(tmp_path: Path, name: str = "test.sqlite") -> str:
    return f"sqlite:///{tmp_path / name}"


USER = "tester"


def bearer(token: str) -> dict:
    return {"Authorization": f"Bearer {token}"}


def make_client(tmp_path: Path, user: str | None = USER, **settings) -> TestClient:
    """An isolated app on its own SQLite file in ``tmp_path``, signed in as ``user``
    with an API token (None: anonymous)."""
    app = create_app(Settings(database_url=db_url(tmp_path), **settings))
    headers = bearer(app.state.accounts.add_user(user)) if user else {}
    return TestClient(app, headers=headers)


def other_user(client, name: str = "other") -> dict:
    """Headers of another, token-only user of the same app."""
    return bearer(client.app.state.accounts.add_user(name))


def session_body(**overrides) -> dict:
    body = {"name": "test session", "seed": 7, "settings": dict(FAST)}
    body.update(overrides)
    return body


def make_session(client, **overrides) -> dict:
    response = client.post("/api/sessions", json=session_body(**overrides))
    assert response.status_code == 201, response.text
    return response.json()


def oracle_ranking(query: dict) -> list[list[int]]:
    """What a scripted oracle answers from the trajectories it is shown.

    Lower max(tumor, toxicity) over the treatment is better; equal scores tie.
    """
    scored = sorted((max(max(p["trajectory"]["tumor"]), max(p["trajectory"]["toxicity"])), p["id"])
                    for p in query["policies"])
    levels: list[list[int]] = []
    last = None
    for score, pid in scored:
        if score == last:
            levels[-1].append(pid)
        else:
            levels.append([pid])
        last = score
    return levels


def worst_first(query: dict) -> list[list[int]]:
    """The oracle's answer reversed: a different, still valid, answer."""
    return [[pid] for level in reversed(oracle_ranking(query)) for pid in level]


def answer_open(client, sid: str, rank=oracle_ranking) -> dict:
    query = client.get(f"/api/sessions/{sid}/query").json()
    response = client.post(f"/api/sessions/{sid}/answers",
                           json={"query_id": query["id"], "ranking": rank(query)})
    assert response.status_code == 200, response.text
    return response.json()


def state_of(client, sid: str) -> dict:
    """Everything a user can see of a session, to check that a refused request changed nothing."""
    return {path: client.get(f"/api/sessions/{sid}{path}").json()
            for path in ("", "/query", "/history", "/utility", "/best")}


def run_jobs(client, worker: str = "tests:1", jobs=None) -> int:
    """Run the app's queued jobs here, one after another, as a job worker process does
    (an app under TestClient has no job pool); how many ran."""
    ran, jobs = 0, jobs or client.app.state.jobs
    while jobs.run_next(worker):
        ran += 1
    return ran


def finished(client, response, status: int = 201, **headers) -> dict:
    """The body of work done at once (``status``), or the job of a 202 run here to its
    end (it must end ``done``): an import's session, a replay's result."""
    if response.status_code == status:
        return response.json()
    assert response.status_code == 202, response.text
    location = response.headers["Location"]
    run_jobs(client)
    job = client.get(location, headers=headers).json()
    assert job["state"] == "done", job
    return job["result"]["session"] if job["kind"] == "import" else job["result"]


class Server(ServeProcess):
    """A real ``prefpolicy serve [--workers N]`` process on a free port (for end-to-end tests)."""

    def __init__(self, db: str, workdir: Path, workers: int = 1):
        super().__init__(db, workers, workdir, timeout=60.0)




def oracle_session(config, calls: int, seed: int):
    """A core learner of ``config`` and ``seed`` answered by the oracle for ``calls`` calls."""
    from prefpolicy.core.answers.experts import make_expert
    from prefpolicy.core.learn.learner import Learner

    learner = Learner(config, seed)
    judge = make_expert("oracle", np.random.default_rng(seed + 1))
    while learner.n_calls < calls:
        learner.tell(judge.answer(learner.ask()))
    return learner
