import json
import os
import subprocess
import sys

import pytest

from prefpolicy.server import allocator

# Refits of J_t on an archive of 300 random policies under their full order:
# arrays of a few hundred KB to a few MB, allocated and freed again and again.
REFITS = """
import json, resource, sys
import numpy as np
if sys.argv[1] == "kept":
    from prefpolicy.server.allocator import keep_freed_memory
    assert keep_freed_memory()
from prefpolicy.core.sim.cancer import CancerTreatment
from prefpolicy.core.sim.features import BinLayout, visitation
from prefpolicy.core.sim.policy import random_params
from prefpolicy.core.model.ranking import LinearRankSVM, pairs_from_levels
traj = CancerTreatment().rollout(random_params(np.random.default_rng(0), 300))
X, pairs = visitation(traj, BinLayout()), pairs_from_levels(-traj.score())
model = LinearRankSVM(C=1000.0, solver="exact")
for _ in range(2):  # the first fits compile or load what the later ones run
    model.fit(X, pairs=pairs)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(3):
    model.fit(X, pairs=pairs)
print(json.dumps(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before))
"""


def without_setting():
    """This process's environment without the allocator's variables."""
    return {k: v for k, v in os.environ.items() if k not in allocator.ENVIRONMENT}


def page_faults(mode):
    out = subprocess.run([sys.executable, "-c", REFITS, mode], check=True, capture_output=True,
                         text=True, timeout=120, env=without_setting())
    return json.loads(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_freed_memory_is_kept_instead_of_paged_in_again():
    default, kept = page_faults("default"), page_faults("kept")
    assert default > 1000  # megabytes paged in again at every refit
    assert kept < default / 20


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_the_processes_started_later_get_the_setting(monkeypatch):
    for name in allocator.ENVIRONMENT:
        monkeypatch.setenv(name, "")  # so that the variables are removed again after
        monkeypatch.delenv(name)
    assert allocator.keep_freed_memory()
    probe = "import os, json; print(json.dumps({k: os.environ.get(k) for k in %r}))" % (
        list(allocator.ENVIRONMENT),)
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True,
                         text=True, timeout=60)
    assert json.loads(out.stdout) == allocator.ENVIRONMENT


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_a_threshold_the_user_set_is_left_alone(monkeypatch):
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "131072")
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "")
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_")
    assert not allocator.keep_freed_memory()
    assert "MALLOC_MMAP_THRESHOLD_" not in os.environ
