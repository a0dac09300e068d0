"""Long work as jobs: a replay or an import whose re-run would hold a request for more
than about a second (:data:`~prefpolicy.service.bounds.IMMEDIATE_NS`, by the work model
of :mod:`.bounds`) is stored as a job in the database and re-run by a worker process.

The request answers at once either way: with the result when the work fits the budget,
else with the queued job.  A worker (:func:`work`, one per process of the server's job
pool) polls the jobs table, claims the oldest queued job (one worker per job, see
:meth:`~prefpolicy.store.repository.Repository.claim_job`), writes its progress and a
heartbeat every :data:`HEARTBEAT_S` from a thread beside the work, and ends it ``done``
with its result or ``failed`` with the words a request would have answered with.  An
import's session and its job's end are written in one transaction: a job never leaves a
session without saying so, nor says done without one.

A job whose worker has gone is never left running: the pool reaps the jobs of a worker
process that exited at once (:meth:`Jobs.reap_worker`), and every worker, before it
claims, reaps running jobs whose heartbeat is older than :data:`STALE_S` (a server that
was killed or restarted, a machine that went away).  A reaped job is queued again, and
failed once it has been tried :data:`MAX_ATTEMPTS` times.  State lives in the database,
so a job outlives the server process that took its request.

Their routes are `api/routes/jobs.py`'s; `bench/jobs.py` measures them.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import signal
import socket
import sys
import threading
import time
from collections.abc import Mapping
from datetime import datetime, timedelta
from typing import Any, NamedTuple

from ..core.learn.learner import LearnerConfig
from ..store import Database, Repository
from ..store.models import JobRow, utcnow
from .accounts import RateLimited
from .bounds import IMMEDIATE_NS, rerun_ns
from .errors import NotFound, ServiceError
from .exchange import ranking_pairs
from .records import session_access
from .sessions import Service

HEARTBEAT_S = 1.0  # a running job's progress and heartbeat are written this often
# A running job silent for this long has lost its worker (PREFPOLICY_JOB_STALE_S).
STALE_S = float(os.environ.get("PREFPOLICY_JOB_STALE_S", "30"))
POLL_S = 0.5       # an idle worker looks for a queued job this often
MAX_ATTEMPTS = 2   # a job whose worker went is run again once, then failed
MAX_OPEN_JOBS = 4  # a user's jobs queued or running at once; more wait (429)
RETRY_AFTER_S = 10
STOPPED = {"error": f"the process running this job stopped before it finished, "
                    f"{MAX_ATTEMPTS} times (the server was restarted or the process "
                    f"killed); submit it again"}
INTERNAL = {"error": "internal error while running the job; the server log has the details"}
logger = logging.getLogger("prefpolicy.jobs")


class Started(NamedTuple):
    """What a request that may start a job answers: the result of work done at once
    (``job`` None), or the job that will do it (``result`` None)."""

    job: dict | None
    result: dict | None


class _Superseded(Exception):
    """The job is no longer this worker's (it was reaped): its work is not stored."""


def job_view(row: JobRow) -> dict:
    """A job as ``GET /api/jobs/{id}`` shows it."""
    failed = row.state == "failed"
    return {"id": row.id, "kind": row.kind, "state": row.state, "done": row.done,
            "total": row.total, "session_id": row.session_id,
            "result": None if failed else row.result,
            "error": (row.result or {}).get("error") if failed else None,
            "attempts": row.attempts, "created_at": row.created_at,
            "started_at": row.started_at, "finished_at": row.finished_at}


def worker_name(pid: int | None = None) -> str:
    """How a worker process is named in the jobs it runs: host and process id."""
    return f"{socket.gethostname()[:80]}:{os.getpid() if pid is None else pid}"


def _jsonable(value: Any) -> Any:
    """``value`` as the JSON a result column stores (times in ISO 8601)."""
    return json.loads(json.dumps(value, default=lambda v: v.isoformat()
                                 if isinstance(v, datetime) else str(v)))


class Jobs:
    """Starting, reading and running jobs, over the database of ``service``; a running
    job's progress is written every ``heartbeat_s`` seconds."""

    def __init__(self, service: Service, heartbeat_s: float = HEARTBEAT_S):
        self.service = service
        self.db = service.db
        self.heartbeat_s = heartbeat_s

    # ---------------------------------------------------------------- requests
    def get(self, user: str, job_id: str) -> dict:
        with self.db.read() as repo:
            row = repo.job(user, job_id)
            if row is None:
                raise NotFound(f"job {job_id} not found")
            return job_view(row)

    def replay(self, user: str, sid: str) -> Started:
        """Replay session ``sid`` at once if it fits the budget, else as a job (the
        replay job of that session not yet finished, if there is one)."""
        with self.db.read() as repo:
            row = session_access(repo, user, sid, "own")
            pending = repo.open_job(user, "replay", sid)
            if pending is not None:
                return Started(job_view(pending), None)
            n = repo.n_answers(sid)
            pairs = sum(ranking_pairs(r) for r in repo.rankings(sid, n))
            cost = rerun_ns(LearnerConfig.from_dict(row.config), n, repo.n_policies(sid), pairs,
                            stored=False)
        if cost <= IMMEDIATE_NS:
            return Started(None, self.service.replay(user, sid))
        return Started(self._add(user, "replay", total=n, session_id=sid), None)

    def import_session(self, user: str, data: Mapping) -> Started:
        """Import an export (JSON as sent: times as text) at once if its re-run fits the
        budget, else as a job; what a re-run need not do is checked here first."""
        plan = self.service.exchange.check_import(data)
        if plan.rerun_ns <= IMMEDIATE_NS:
            return Started(None, self.service.exchange.import_session(user, data))
        return Started(self._add(user, "import", total=len(data["answers"]),
                                 payload=dict(data)), None)

    def _add(self, user: str, kind: str, **fields: Any) -> dict:
        with self.db.write() as repo:
            if repo.open_jobs(user) >= MAX_OPEN_JOBS:
                raise RateLimited(f"you have {MAX_OPEN_JOBS} replays or imports queued or "
                                  f"running; wait for one to end", RETRY_AFTER_S)
            row = repo.add_job(id=secrets.token_hex(16), owner_id=repo.ensure_user(user),
                               kind=kind, state="queued", done=0, attempts=0,
                               created_at=utcnow(), **fields)
            return job_view(row)

    # ---------------------------------------------------------------- workers
    def reap_worker(self, worker: str) -> int:
        """Queue again (or fail) the running jobs of ``worker``, a process that exited."""
        with self.db.write() as repo:
            return len(repo.reap_jobs(utcnow(), max_attempts=MAX_ATTEMPTS,
                                      failed_result=STOPPED, worker=worker))

    def run_next(self, worker: str) -> bool:
        """Reap silent jobs, then claim the oldest queued job and run it in this thread
        as ``worker``; False when there was none to run."""
        stale_before = utcnow() - timedelta(seconds=STALE_S)
        with self.db.read() as repo:
            queued, stale = repo.job_waiting(stale_before)
        if stale:
            with self.db.write() as repo:
                repo.reap_jobs(utcnow(), max_attempts=MAX_ATTEMPTS, failed_result=STOPPED,
                               stale_before=stale_before)
            queued = True  # a reaped job may be queued again
        if not queued:
            return False
        with self.db.write() as repo:
            claimed = repo.claim_job(worker, utcnow())
        if claimed is None:
            return False
        row, owner = claimed
        self._run(row, owner, worker)
        return True

    def _run(self, row: JobRow, owner: str, worker: str) -> None:
        beat = _Heartbeat(self.db, row.id, worker, self.heartbeat_s)
        beat.start()

        def finish(repo: Repository, state: str, result: dict, **fields: Any) -> None:
            if not repo.finish_job(row.id, worker, state=state, now=utcnow(),
                                   result=_jsonable(result), **fields):
                raise _Superseded

        def imported(repo: Repository, view: dict) -> None:
            finish(repo, "done", {"session_id": view["id"], "session": view},
                   done=row.total, session_id=view["id"])

        try:
            try:
                if row.kind == "replay":
                    assert row.session_id is not None  # a replay names its session
                    result = self.service.replay(owner, row.session_id, on_progress=beat.set)
                    with self.db.write() as repo:
                        finish(repo, "done", result, done=row.total)
                else:
                    assert row.payload is not None  # an import holds its file until it runs
                    self.service.exchange.import_session(
                        owner, row.payload, as_job=True, on_progress=beat.set, then=imported)
            except ServiceError as exc:  # a divergence, a refusal, a session deleted
                with self.db.write() as repo:
                    finish(repo, "failed", {"error": str(exc)})
            except Exception:  # noqa: BLE001 - the job fails, the worker goes on
                logger.exception("job %s failed", row.id)
                with self.db.write() as repo:
                    finish(repo, "failed", INTERNAL)
        except _Superseded:
            logger.warning("job %s was taken from worker %s before it ended", row.id, worker)
        except BaseException:  # told to stop: the job goes back to the queue
            with self.db.write() as repo:
                repo.release_job(row.id, worker)
            raise
        finally:
            beat.stop()


class _Heartbeat(threading.Thread):
    """Writes a running job's progress (``set``) and heartbeat every ``every`` seconds."""

    def __init__(self, db: Database, job_id: str, worker: str, every: float):
        super().__init__(name=f"job-{job_id[:8]}", daemon=True)
        self.db, self.job_id, self.worker, self.every = db, job_id, worker, every
        self.done = 0
        self._stop_event = threading.Event()

    def set(self, done: int) -> None:
        self.done = done

    def run(self) -> None:
        while not self._stop_event.wait(self.every):
            try:
                with self.db.write() as repo:
                    repo.beat_job(self.job_id, self.worker, self.done, utcnow())
            except Exception:  # noqa: BLE001 - a missed beat is retried on the next
                logger.exception("heartbeat of job %s", self.job_id)

    def stop(self) -> None:
        self._stop_event.set()
        self.join()


def work(database_url: str) -> None:
    """A job pool's worker process: run queued jobs until SIGTERM (the job under way
    is given back to the queue)."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    db = Database(database_url)
    jobs, worker = Jobs(Service(db)), worker_name()
    try:
        while True:
            try:
                ran = jobs.run_next(worker)
            except Exception:  # noqa: BLE001 - the database went away a moment, say
                logger.exception("job worker %s", worker)
                ran = False
            if not ran:
                time.sleep(POLL_S)
    finally:
        db.dispose()
