"""End to end: replays and imports as jobs in a real `prefpolicy serve`, run by its job
pool's processes: progress to done, a job worker killed mid-job (its job is run again),
and a job outliving the server that took its request."""

from __future__ import annotations

import os
import signal
import time

import pytest
import sqlalchemy

from factories import FAST, Server

# Enough answers that the import and the replay run as jobs (their re-runs are modelled
# beyond bounds.IMMEDIATE_NS) and run long enough to be seen running and be killed.
ANSWERS = 120


def grow(http, answers: int) -> str:
    sid = http.post("/api/sessions", json={"name": "jobs", "seed": 3,
                                           "settings": FAST}).json()["id"]
    while (n := http.get(f"/api/sessions/{sid}").json()["n_answers"]) < answers:
        response = http.post(f"/api/sessions/{sid}/auto", json={"n": min(200, answers - n)})
        assert response.status_code == 200, response.text
    return sid


def follow(http, location: str, until=("done", "failed"), timeout: float = 600.0) -> list:
    """The job's states, polled every 50 ms, up to one in ``until``."""
    seen, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = http.get(location).json()
        seen.append(job)
        if job["state"] in until:
            return seen
        time.sleep(0.05)
    raise AssertionError(f"job still {seen[-1]['state']} after {timeout} s: {seen[-1]}")


def column(url: str, job_id: str, name: str):
    """A column of the job's row, read from the database itself."""
    engine = sqlalchemy.create_engine(url)
    try:
        with engine.connect() as db:
            return db.execute(sqlalchemy.text(f"SELECT {name} FROM jobs WHERE id = :id"),
                              {"id": job_id}).scalar_one()
    finally:
        engine.dispose()


def worker_of(url: str, job_id: str) -> int:
    return int(column(url, job_id, "worker").rsplit(":", 1)[1])


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'x.sqlite'}"
    return request.getfixturevalue("postgres").create_database(f"jobs_{tmp_path.name}"[:60])


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_an_import_and_a_replay_run_as_jobs_and_a_killed_worker_is_replaced(tmp_path, database):
    server = Server(database, tmp_path)
    try:
        with server.client() as http:
            sid = grow(http, ANSWERS)
            doc = http.get(f"/api/sessions/{sid}/export").json()
            started = time.monotonic()
            response = http.post("/api/sessions/import", json=doc)
            assert time.monotonic() - started < 5
            assert response.status_code == 202, response.text
            seen = follow(http, response.headers["Location"])
            done = seen[-1]
            assert (done["state"], done["done"], done["total"]) == ("done", ANSWERS, ANSWERS), done
            assert any(j["state"] == "running" and 0 < j["done"] < ANSWERS for j in seen)
            copy = done["result"]["session"]
            assert done["session_id"] == copy["id"] and copy["n_answers"] == ANSWERS
            assert http.get(f"/api/sessions/{copy['id']}/query").json()["policies"] == \
                http.get(f"/api/sessions/{sid}/query").json()["policies"]

            # The worker running a replay is killed: the pool starts another, and the
            # job is run again from the start, to done.
            response = http.post(f"/api/sessions/{sid}/replay")
            assert response.status_code == 202, response.text
            job_id = response.json()["id"]
            follow(http, response.headers["Location"], until=("running", "done", "failed"))
            pid = worker_of(database, job_id)
            os.kill(pid, signal.SIGKILL)
            seen = follow(http, response.headers["Location"])
            assert not alive(pid)
            done = seen[-1]
            assert (done["state"], done["attempts"]) == ("done", 2), done
            assert done["result"] == {"identical": True, "n_answers": ANSWERS, "divergence": None}
            assert worker_of(database, job_id) != pid
    finally:
        server.stop()


def test_a_job_outlives_the_server_that_took_its_request(tmp_path, monkeypatch):
    monkeypatch.setenv("PREFPOLICY_JOB_STALE_S", "3")
    url = f"sqlite:///{tmp_path / 'x.sqlite'}"
    server = Server(url, tmp_path)
    with server.client() as http:
        sid = grow(http, 150)
        response = http.post(f"/api/sessions/{sid}/replay")
        assert response.status_code == 202, response.text
        location, job_id = response.headers["Location"], response.json()["id"]
        follow(http, location, until=("running", "done", "failed"))
    pid = worker_of(url, job_id)
    server.kill()  # as a crash: the job's row still says running
    deadline = time.monotonic() + 10
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(pid)  # the job worker died with its server
    assert column(url, job_id, "state") == "running"
    again = Server(url, tmp_path)
    try:
        with again.client() as http:
            done = follow(http, location)[-1]
            assert (done["state"], done["attempts"]) == ("done", 2), done
            assert done["result"]["identical"] is True
    finally:
        again.stop()
