"""Replays and imports as jobs: 202 with the job's Location past the budget, the job's
progress to done or failed, the owner's alone, and a job whose worker went never left
running.  The jobs run here through the worker's own code (``run_jobs``): an app
under TestClient starts no job pool (the end-to-end tests run the pool itself)."""

from __future__ import annotations

import threading
from datetime import timedelta

import pytest

from factories import finished, make_client, make_session, other_user, run_jobs
from prefpolicy.core.learn.config import LearnerConfig
from prefpolicy.service import bounds, jobs
from prefpolicy.store.models import utcnow


def grown(client, answers: int, **overrides) -> str:
    """A one-patient session answered ``answers`` times by its emulated expert."""
    sid = make_session(client, **overrides)["id"]
    while (n := client.get(f"/api/sessions/{sid}").json()["n_answers"]) < answers:
        response = client.post(f"/api/sessions/{sid}/auto", json={"n": min(answers - n, 200)})
        assert response.status_code == 200, response.text
    return sid


def rerun_cost(client, sid: str) -> int:
    doc = client.get(f"/api/sessions/{sid}/export").json()
    return client.app.state.service.exchange.check_import(doc).rerun_ns


LONG = 80  # answers whose replay is modelled past a second (FAST settings)


@pytest.fixture(scope="module")
def long_session(tmp_path_factory):
    """An app and a session of LONG answers, shared: every test runs its jobs to the end."""
    with make_client(tmp_path_factory.mktemp("jobs")) as client:
        yield client, grown(client, LONG)


def test_a_small_session_replays_and_imports_at_once(client):
    sid = grown(client, 3)
    assert rerun_cost(client, sid) <= bounds.IMMEDIATE_NS
    for method in ("get", "post"):
        response = client.request(method.upper(), f"/api/sessions/{sid}/replay")
        assert response.status_code == 200, response.text
        assert response.json() == {"identical": True, "n_answers": 3, "divergence": None}
    doc = client.get(f"/api/sessions/{sid}/export").json()
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 201 and response.json()["n_answers"] == 3


def test_a_long_replay_is_a_job_that_runs_to_done(long_session):
    client, sid = long_session
    response = client.post(f"/api/sessions/{sid}/replay")
    assert response.status_code == 202, response.text
    job = response.json()
    assert response.headers["Location"] == f"/api/v1/jobs/{job['id']}"
    assert (job["kind"], job["state"], job["done"], job["total"], job["session_id"]) == \
        ("replay", "queued", 0, LONG, sid)
    # Asked again while it waits (GET is its alias), the same job answers.
    again = client.get(f"/api/sessions/{sid}/replay")
    assert again.status_code == 202 and again.json()["id"] == job["id"]
    assert run_jobs(client) == 1
    done = client.get(f"/api/jobs/{job['id']}").json()
    assert (done["state"], done["done"], done["total"], done["attempts"]) == \
        ("done", LONG, LONG, 1)
    assert done["result"] == {"identical": True, "n_answers": LONG, "divergence": None}
    assert done["error"] is None and done["finished_at"] >= done["started_at"]
    # Finished, it is not given again: a new replay is a new job.
    again = client.get(f"/api/sessions/{sid}/replay").json()
    assert again["id"] != job["id"]
    run_jobs(client)


def test_a_job_writes_its_progress_as_it_runs(long_session):
    client, sid = long_session
    often = jobs.Jobs(client.app.state.service, heartbeat_s=0.05)
    job = client.post(f"/api/sessions/{sid}/replay").json()
    seen = []
    runner = threading.Thread(target=run_jobs, args=(client,), kwargs={"jobs": often})
    runner.start()
    while runner.is_alive():
        state = client.get(f"/api/jobs/{job['id']}").json()
        seen.append((state["state"], state["done"]))
    runner.join()
    seen.append(tuple(client.get(f"/api/jobs/{job['id']}").json()[k] for k in ("state", "done")))
    assert seen[-1] == ("done", LONG)
    assert any(state == "running" and 0 < done < LONG for state, done in seen), seen
    counts = [done for _, done in seen]
    assert counts == sorted(counts)


def test_a_long_import_is_a_job_that_names_the_new_session(client):
    sid = grown(client, 60)  # the end-to-end tests import 220 answers
    doc = client.get(f"/api/sessions/{sid}/export").json()
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 202, response.text
    job = response.json()
    assert (job["kind"], job["total"], job["session_id"]) == ("import", 60, None)
    run_jobs(client)
    done = client.get(response.headers["Location"]).json()
    assert done["state"] == "done" and done["done"] == 60
    copy = done["result"]["session"]
    assert done["session_id"] == done["result"]["session_id"] == copy["id"] != sid
    assert client.get(f"/api/sessions/{copy['id']}").json() == copy
    assert copy["n_answers"] == 60 and copy["name"] == doc["session"]["name"] + " (copy)"
    assert finished(client, client.get(f"/api/sessions/{copy['id']}/replay"), 200) == \
        {"identical": True, "n_answers": 60, "divergence": None}


def test_an_import_job_that_does_not_reproduce_fails_with_the_refusals_words(client):
    sid = grown(client, 60)
    doc = client.get(f"/api/sessions/{sid}/export").json()
    doc["policies"][-1]["params"][0] += 1e-12
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 202, response.text
    before = client.get("/api/sessions").json()
    run_jobs(client)
    job = client.get(response.headers["Location"]).json()
    assert job["state"] == "failed" and job["result"] is None and job["session_id"] is None
    assert job["error"].startswith("This file does not reproduce its session at query ")
    assert client.get("/api/sessions").json() == before  # nothing stored


def test_an_export_malformed_is_refused_in_the_request(client):
    sid = grown(client, 60)
    doc = client.get(f"/api/sessions/{sid}/export").json()
    doc["answers"][5]["seq"] = 7
    response = client.post("/api/sessions/import", json=doc)
    assert response.status_code == 422
    assert "the log must be numbered 0, 1, … in order" in response.json()["detail"]
    assert run_jobs(client) == 0


def test_a_job_is_its_owners_alone(long_session):
    client, sid = long_session
    job = client.post(f"/api/sessions/{sid}/replay").json()
    intruder = other_user(client, "intruder")
    response = client.get(f"/api/jobs/{job['id']}", headers=intruder)
    assert response.status_code == 404
    assert response.json()["detail"] == f"job {job['id']} not found"
    assert client.get("/api/jobs/0123456789abcdef").status_code == 404
    assert client.get(f"/api/jobs/{job['id']}").status_code == 200
    run_jobs(client)


def test_a_job_whose_worker_went_is_run_again_then_failed(long_session):
    client, sid = long_session
    service = client.app.state.jobs
    job = client.post(f"/api/sessions/{sid}/replay").json()
    db = client.app.state.service.db
    for attempt in (1, 2):
        with db.write() as repo:  # a worker takes it, then its process exits
            row, _owner = repo.claim_job(f"gone:{attempt}", utcnow())
            assert row.id == job["id"] and row.attempts == attempt
        assert client.get(f"/api/jobs/{job['id']}").json()["state"] == "running"
        assert service.reap_worker(f"gone:{attempt}") == 1
    failed = client.get(f"/api/jobs/{job['id']}").json()
    assert failed["state"] == "failed" and "stopped before it finished" in failed["error"]
    assert run_jobs(client) == 0


def test_a_silent_worker_is_noticed_by_the_next_and_its_job_run_again(long_session):
    client, sid = long_session
    job = client.post(f"/api/sessions/{sid}/replay").json()
    db = client.app.state.service.db
    with db.write() as repo:  # taken by a worker whose machine then went silent
        repo.claim_job("elsewhere:1", utcnow() - timedelta(seconds=2 * jobs.STALE_S))
    assert run_jobs(client) == 1
    done = client.get(f"/api/jobs/{job['id']}").json()
    assert (done["state"], done["attempts"]) == ("done", 2)
    # The silent worker's late writes change nothing.
    with db.write() as repo:
        assert not repo.beat_job(job["id"], "elsewhere:1", 3, utcnow())
        assert not repo.finish_job(job["id"], "elsewhere:1", state="failed", now=utcnow())
    assert client.get(f"/api/jobs/{job['id']}").json()["state"] == "done"


def test_imports_take_what_a_session_can_grow_to():
    config = LearnerConfig(method="ppl-ei")
    # Every proposal a session makes fits in a request, and an import re-runs as many as
    # its answers: the simulation limit never refuses an import the answer limit takes.
    assert bounds.proposal_ns(config) <= bounds.MAX_REQUEST_NS
    assert bounds.MAX_IMPORT_SIMULATION_NS >= \
        (bounds.MAX_IMPORT_ANSWERS + 1) * bounds.MAX_REQUEST_NS
    assert bounds.JOB_ANSWER_NS >= bounds.MAX_REQUEST_NS


def test_a_user_has_a_few_jobs_under_way_at_most(long_session):
    client, sid = long_session
    doc = client.get(f"/api/sessions/{sid}/export").json()
    doc["policies"][0]["params"][0] += 1e-12  # its jobs fail at the first query, at once
    started = [client.post("/api/sessions/import", json=doc) for _ in range(jobs.MAX_OPEN_JOBS)]
    assert [r.status_code for r in started] == [202] * jobs.MAX_OPEN_JOBS
    refused = client.post("/api/sessions/import", json=doc)
    assert refused.status_code == 429 and refused.headers["Retry-After"] == "10"
    assert "queued or running; wait for one to end" in refused.json()["detail"]
    # Another user's jobs are their own.
    assert client.post("/api/sessions/import", json=doc,
                       headers=other_user(client, "colleague")).status_code == 202
    assert run_jobs(client) == jobs.MAX_OPEN_JOBS + 1
    assert client.post("/api/sessions/import", json=doc).status_code == 202
    run_jobs(client)
