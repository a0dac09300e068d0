"""``prefpolicy serve --workers N``: N server processes, each with its own listening socket.

uvicorn's workers share one listening socket, and the first of them to wake
takes every connection waiting (asyncio accepts up to the backlog at once): 20
clients that connected together all landed on one worker while the other
idled, and kept there, their connections being kept alive.  Here each worker
binds the port itself with ``SO_REUSEPORT``, and the kernel spreads new
connections over the workers' sockets.  The parent holds the port bound (not
listening, so it takes no connection) for as long as it runs, starts the
workers, starts a worker again when one dies (and gives up when one cannot
start its app, or they keep dying), and stops them all on SIGINT or SIGTERM, each
finishing the requests under way.  A worker whose parent dies without stopping it (a
crash, SIGKILL) is killed at once by Linux's parent-death signal, as its parent was:
a graceful stop could take longer than any bound on a loaded machine, and a killed
server must leave no process behind.  Where ``SO_REUSEPORT`` is missing,
``prefpolicy serve`` uses uvicorn's own workers (see :func:`available`).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections import deque

APP = "prefpolicy.api.app:app_from_env"
BACKLOG = 2048  # uvicorn's default
STARTUP_FAILURE = 3  # a worker's exit code when its app did not start (as uvicorn's)
# More restarts than this within RESTART_WINDOW seconds: the workers keep dying, stop.
MAX_RESTARTS, RESTART_WINDOW = 10, 60.0


class StartupFailed(RuntimeError):
    """The port is taken, a worker could not start its app, or the workers keep exiting."""


def available() -> bool:
    """Whether the kernel spreads connections over sockets sharing a port (Linux)."""
    return hasattr(socket, "SO_REUSEPORT") and sys.platform.startswith("linux")


def check_free(host: str, port: int) -> None:
    """Raise :class:`StartupFailed` unless ``host:port`` can be bound now.

    Without ``SO_REUSEPORT``: a socket that has it binds beside another
    server's reuse-port sockets, and would share their connections."""
    bind(host, port, reuse_port=False).close()


def bind(host: str, port: int, *, reuse_port: bool = True) -> socket.socket:
    """A TCP socket bound to ``host:port``, with ``SO_REUSEPORT`` unless told not
    (not yet listening); :class:`StartupFailed` when the port cannot be bound."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if reuse_port:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise StartupFailed(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from exc
    return sock


def die_with_parent(parent: int) -> None:
    """Be killed (SIGKILL) when the process ``parent`` dies (Linux)."""
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the signal was asked for
        os._exit(0)


def _worker(host: str, port: int, parent: int, options: dict) -> None:
    import uvicorn

    die_with_parent(parent)
    sock = bind(host, port)
    sock.listen(BACKLOG)
    config = uvicorn.Config(APP, factory=True, host=host, port=port, **options)
    server = uvicorn.Server(config)
    server.run(sockets=[sock])
    if not server.started:
        sys.exit(STARTUP_FAILURE)


def serve(workers: int, host: str, port: int, **options) -> None:
    """Run ``workers`` worker processes until SIGINT or SIGTERM (see the module).

    ``options`` go to ``uvicorn.Config``.  Raises :class:`StartupFailed` when the
    port cannot be bound, a worker cannot start the app, or the workers keep dying.
    """
    check_free(host, port)
    guard = bind(host, port)
    context = multiprocessing.get_context("spawn")
    stop = threading.Event()

    def start():
        process = context.Process(target=_worker, args=(host, port, os.getpid(), options),
                                  name="prefpolicy-worker")
        process.start()
        return process

    def request_stop(_signum, _frame) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    running = [start() for _ in range(workers)]
    restarts: deque[float] = deque()
    try:
        while not stop.wait(0.5):
            for k, process in enumerate(running):
                if process.is_alive() or stop.is_set():
                    continue
                if process.exitcode == STARTUP_FAILURE:
                    raise StartupFailed("a server worker could not start the app; "
                                        "see its messages above")
                now = time.monotonic()
                while restarts and restarts[0] < now - RESTART_WINDOW:
                    restarts.popleft()
                if len(restarts) >= MAX_RESTARTS:
                    raise StartupFailed(f"server workers exited {len(restarts) + 1} times "
                                        f"within {RESTART_WINDOW:g} s; see their messages")
                restarts.append(now)
                print(f"prefpolicy: worker {process.pid} exited ({process.exitcode}); "
                      "starting another", file=sys.stderr, flush=True)
                running[k] = start()
    finally:
        for process in running:
            if process.is_alive():
                process.terminate()  # SIGTERM: uvicorn finishes the requests under way
        for process in running:
            process.join(30)
            if process.is_alive():
                process.kill()
                process.join()
        guard.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
