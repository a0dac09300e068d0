"""``prefpolicy serve --workers 2`` on Linux: connections opened together are spread over
the workers, a worker that dies is started again, and a killed server leaves none behind."""

import os
import signal
import socket
import time

import pytest

from factories import Server
from prefpolicy.bench.serve_process import process_tree
from prefpolicy.server import workers
from prefpolicy.server.pool import NICENESS

pytestmark = pytest.mark.skipif(not workers.available(), reason="SO_REUSEPORT spreads "
                                "connections on Linux only")


def children(server) -> list[int]:
    """The server's worker processes: its descendants that listen (not the helpers, nor
    the job processes, which run at a lower priority)."""
    mine = niceness(server.process.pid)
    return [pid for pid in process_tree(server.process.pid)[1:]
            if connections(pid) is not None and niceness(pid) == mine]


def niceness(pid: int) -> int | None:
    try:
        return int(open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[16])
    except (OSError, IndexError, ValueError):
        return None


def sockets(pid: int) -> set[str] | None:
    """The sockets the process holds open (their inodes); None when it does not serve HTTP."""
    try:
        cmdline = open(f"/proc/{pid}/cmdline", "rb").read()
    except OSError:
        return None
    if b"resource_tracker" in cmdline:
        return None
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:  # it ended since
        return None
    found = set()
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:"):
            found.add(target)
    return found


def connections(pid: int) -> int | None:
    """How many sockets the process holds open; None when it does not serve HTTP."""
    held = sockets(pid)
    return None if held is None else len(held)


def alive(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().split()[2] != "Z"
    except OSError:
        return False


def test_connections_opened_together_reach_both_workers(tmp_path):
    server = Server(f"sqlite:///{tmp_path / 'w.sqlite'}", tmp_path, workers=2)
    try:
        pids = children(server)
        assert len(pids) == 2
        # One pool of job processes for the server, not one per worker.
        lower = niceness(server.process.pid) + NICENESS
        assert len([pid for pid in process_tree(server.process.pid)
                    if niceness(pid) == lower]) == 1
        before = {pid: sockets(pid) for pid in pids}
        opened = [socket.create_connection(("127.0.0.1", server.port)) for _ in range(32)]
        request = f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n\r\n".encode()
        for sock in opened:
            sock.sendall(request)
        for sock in opened:
            assert sock.recv(4096).startswith(b"HTTP/1.1 200")
        # The sockets each worker opened since: a connection it held before (the start-up
        # health check's, say) may close meanwhile, so totals would not subtract.
        taken = {pid: len(sockets(pid) - before[pid]) for pid in pids}
        assert sum(taken.values()) == 32 and min(taken.values()) >= 4, taken
        for sock in opened:
            sock.close()
    finally:
        server.stop()


def test_a_dead_worker_is_replaced_and_a_killed_server_leaves_none(tmp_path):
    server = Server(f"sqlite:///{tmp_path / 'w.sqlite'}", tmp_path, workers=2)
    try:
        first = children(server)
        os.kill(first[0], signal.SIGKILL)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            now = children(server)
            if len(now) == 2 and first[0] not in now:
                break
            time.sleep(0.2)
        assert len(now) == 2 and first[0] not in now
        with server.client() as http:
            assert all(http.get("/api/health").status_code == 200 for _ in range(10))
        server.kill()
        deadline = time.monotonic() + 10
        while any(alive(pid) for pid in now) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(alive(pid) for pid in now)
    finally:
        server.stop()
