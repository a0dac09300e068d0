"""Batches on a real Dask cluster (a LocalCluster of 2 worker processes) give exactly
the results of a local joblib run."""

import json
import subprocess
import sys

import joblib
import pytest

distributed = pytest.importorskip("dask.distributed", reason="the dask extra is not installed")

from prefpolicy.core.study.experiment import run_batch  # noqa: E402

METHODS = ["ppl-ei:rounds=20", "ppl", "es"]


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        yield cluster


def test_a_batch_on_the_cluster_equals_the_local_run(cluster):
    local = run_batch(METHODS, 3, 6, jobs=1)
    with distributed.Client(cluster) as client, joblib.parallel_config(backend="dask"):
        remote = run_batch(METHODS, 3, 6, jobs=-1)
        workers = {w["name"] for w in client.scheduler_info()["workers"].values()}
    assert len(workers) == 2
    assert [(r.method, r.run) for r in remote] == [(r.method, r.run) for r in local]
    for a, b in zip(local, remote, strict=True):
        assert a.best_scores.tobytes() == b.best_scores.tobytes()
        assert a.best_params.tobytes() == b.best_params.tobytes()
        assert (a.n_comparisons, a.n_conflicts) == (b.n_comparisons, b.n_conflicts)


def reproduce(out, *extra):
    proc = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "reproduce", "--runs", "2",
                           "--calls", "4", "--methods", "ppl-ei:rounds=20,es", "--out", str(out),
                           *extra], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_reproduce_on_a_scheduler_writes_what_a_local_run_writes(cluster, tmp_path):
    reproduce(tmp_path / "local", "--jobs", "1")
    proc = reproduce(tmp_path / "dask", "--scheduler", cluster.scheduler_address)
    assert f"running on the Dask cluster at {cluster.scheduler_address} (2 workers)" in proc.stderr
    for name in ("runs.csv", "best_policies.json"):
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    summary = (tmp_path / "dask" / "summary.md").read_text()
    assert f"Dask scheduler: {cluster.scheduler_address}" in summary
    assert json.loads((tmp_path / "dask" / "best_policies.json").read_text())


def test_a_scheduler_address_that_is_not_one_is_a_clear_error(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "reproduce", "--runs", "1",
                           "--calls", "2", "--out", str(tmp_path), "--scheduler", "nowhere://x"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "--scheduler: cannot reach a Dask scheduler at 'nowhere://x'" in proc.stderr
