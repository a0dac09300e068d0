"""The job pool: a fixed number of worker processes that run long work (replays, imports)
beside the server's processes, started once by ``prefpolicy serve`` whatever its
``--workers``.

Each worker process runs at a lower priority (``os.nice``), with one BLAS and OpenMP
thread and one thread of the compiled rollout, so that the cores go first to the
requests of the server's own processes: a job costs other users' answers little of
their latency (docs/benchmarks.md).  The pool's thread in the parent starts a worker
again when one exits, telling ``on_exit(pid)`` first (the jobs it was running are
queued again at once), gives up restarting when they keep dying, and stops them all
(SIGTERM, then SIGKILL) with the server.  A worker whose parent dies is killed by
Linux's parent-death signal, as the server's own workers are.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence

from .workers import MAX_RESTARTS, RESTART_WINDOW, die_with_parent

NICENESS = 10  # added to a job worker's niceness: the server's requests come first


def _child(target: str, args: Sequence, parent: int, niceness: int) -> None:
    """A worker process: lower priority, one thread per pool, then ``target(*args)``
    (``module:function``, imported here, after the thread settings are made)."""
    if sys.platform.startswith("linux"):
        die_with_parent(parent)
    os.nice(niceness)
    os.environ["PREFPOLICY_KERNEL_THREADS"] = "1"  # read when the rollout is imported
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = "1"
    from .threads import one_thread

    module, function = target.split(":")
    with one_thread():
        getattr(importlib.import_module(module), function)(*args)


class ProcessPool:
    """``size`` processes running ``target`` (``module:function``) with ``args``, kept
    running until :meth:`stop`."""

    def __init__(self, target: str, args: Sequence, size: int, *,
                 on_exit: Callable[[int], None] | None = None, niceness: int = NICENESS):
        self.target, self.args, self.size = target, tuple(args), size
        self.on_exit, self.niceness = on_exit, niceness
        self._context = multiprocessing.get_context("spawn")
        self._running: list = []
        self._stop = threading.Event()
        self._watcher: threading.Thread | None = None

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._running if p.is_alive()]

    def _start_one(self):
        process = self._context.Process(
            target=_child, args=(self.target, self.args, os.getpid(), self.niceness),
            name="prefpolicy-jobs", daemon=True)
        process.start()
        return process

    def start(self) -> ProcessPool:
        self._running = [self._start_one() for _ in range(self.size)]
        self._watcher = threading.Thread(target=self._watch, name="prefpolicy-job-pool",
                                         daemon=True)
        self._watcher.start()
        return self

    def _watch(self) -> None:
        restarts: deque[float] = deque()
        while not self._stop.wait(0.5):
            for k, process in enumerate(self._running):
                if process.is_alive() or self._stop.is_set():
                    continue
                if self.on_exit is not None:
                    try:
                        self.on_exit(process.pid)
                    except Exception as exc:  # noqa: BLE001 - its jobs go stale instead
                        print(f"prefpolicy: after job worker {process.pid}: {exc}",
                              file=sys.stderr, flush=True)
                now = time.monotonic()
                while restarts and restarts[0] < now - RESTART_WINDOW:
                    restarts.popleft()
                if len(restarts) >= MAX_RESTARTS:
                    print("prefpolicy: job workers keep exiting; jobs wait for a restart",
                          file=sys.stderr, flush=True)
                    return
                restarts.append(now)
                print(f"prefpolicy: job worker {process.pid} exited ({process.exitcode}); "
                      "starting another", file=sys.stderr, flush=True)
                self._running[k] = self._start_one()

    def stop(self, timeout: float = 10.0) -> None:
        """SIGTERM every worker (a job under way goes back to the queue), SIGKILL those
        still running after ``timeout`` seconds."""
        self._stop.set()
        if self._watcher is not None:
            self._watcher.join()
        for process in self._running:
            if process.is_alive():
                process.terminate()
        for process in self._running:
            process.join(timeout)
            if process.is_alive():
                process.kill()
                process.join()
