"""The test and bench server's process helpers read /proc while processes and threads
come and go: a task that ends mid-read is left out, never an error."""

import os
import subprocess
import sys
import time

import pytest

from prefpolicy.bench.serve_process import process_tree

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="Linux's /proc")

# A process that keeps starting threads and children that end at once.
CHURN = """
import subprocess, sys, threading, time
end = time.monotonic() + 20
while time.monotonic() < end:
    threads = [threading.Thread(target=time.sleep, args=(0.001,)) for _ in range(8)]
    for t in threads: t.start()
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    for t in threads: t.join()
    child.wait()
"""


def test_the_tree_of_a_process_whose_threads_and_children_come_and_go():
    churn = subprocess.Popen([sys.executable, "-c", CHURN])
    try:
        time.sleep(0.3)
        seen_children = 0
        for _ in range(3000):
            tree = process_tree(churn.pid)
            assert tree[0] == churn.pid
            seen_children += len(tree) > 1
        assert seen_children > 0  # it did catch children alive
    finally:
        churn.kill()
        churn.wait()


def test_the_tree_of_a_process_that_has_ended_is_empty():
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    assert process_tree(done.pid) == []
