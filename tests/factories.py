"""Builders shared by the store, API and end-to-end tests (plain functions, no fixtures)."""

from __future__ import annotations

from pathlib import Path

from fastapi.testclient import TestClient

from prefpolicy.api import Settings, create_app

# The learner's self-training budget does not matter to what these tests check.
FAST = {"rounds": 3, "offspring": 5}


def db_url(tmp_path: Path, name: str = "test.sqlite") -> str:
    return f"sqlite:///{tmp_path / name}"


def make_client(tmp_path: Path, **settings) -> TestClient:
    """An isolated app on its own SQLite file in ``tmp_path``."""
    return TestClient(create_app(Settings(database_url=db_url(tmp_path), **settings)))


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


class Server:
    """A real ``prefpolicy serve [--workers N]`` process on a free port (for end-to-end tests)."""

    def __init__(self, db: str, workdir: Path, workers: int = 1):
        import socket
        import subprocess
        import sys

        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = workdir / f"server-{self.port}.log"
        with open(self.log, "wb") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "prefpolicy.cli", "serve", "--db", db,
                 "--port", str(self.port), "--workers", str(workers)],
                cwd=workdir, stdout=log, stderr=subprocess.STDOUT)
        self._wait_until_up()

    def _wait_until_up(self, timeout: float = 60.0) -> None:
        import time

        import httpx

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited:\n{self.log.read_text()}")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"server did not come up:\n{self.log.read_text()}")

    def kill(self) -> None:
        """SIGKILL: no shutdown handlers, no flushing — as a crash."""
        import signal

        self.process.send_signal(signal.SIGKILL)
        self.process.wait(timeout=10)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except Exception:
                self.kill()
