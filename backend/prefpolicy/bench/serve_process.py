"""A real ``prefpolicy serve`` in a child process, for the benchmarks and the
end-to-end tests: a free loopback port, up once it answers, an API token, and
the CPU time it has spent."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

REQUEST_TIMEOUT = 120.0  # seconds; a request slower than this counts as an error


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

    def cpu_seconds(self) -> float | None:
        """CPU time of the server so far, its worker processes included (None without
        Linux's /proc)."""
        if not os.path.isdir("/proc/self/task"):
            return None
        return sum(_cpu_seconds(pid) for pid in process_tree(self.process.pid))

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


def process_tree(pid: int) -> list[int]:
    """``pid`` and its descendants, from /proc; a process or thread that ends while the
    tree is read is left out (its files vanish between the listing and the read)."""
    found, todo = [], [pid]
    while todo:
        pid = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{pid}/task")
        except (FileNotFoundError, ProcessLookupError):
            continue
        found.append(pid)
        for task in tasks:
            try:
                with open(f"/proc/{pid}/task/{task}/children") as children:
                    todo.extend(int(child) for child in children.read().split())
            except (FileNotFoundError, ProcessLookupError):
                continue
    return found


def _cpu_seconds(pid: int) -> float:
    """User and system CPU seconds of ``pid``; 0 for a process that has ended since."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def api_token(db_url: str, user: str) -> str:
    """A new API token of ``user`` on the database, the user created when missing."""
    from ..service.accounts import Accounts
    from ..service.errors import Conflict
    from ..store import Database

    db = Database(db_url)
    try:
        accounts = Accounts(db)
        try:
            return accounts.add_user(user)
        except Conflict:
            return accounts.issue_token(user, "benchmark")[1]
    finally:
        db.dispose()
