"""The command line, run as a user runs it: a real process."""

import json
import subprocess
import sys

import pytest

from prefpolicy.core.sim.cancer import CancerTreatment


def run(*args, check=True, stdin=None, env=None):
    import os

    proc = subprocess.run([sys.executable, "-m", "prefpolicy.cli", *args],
                          capture_output=True, text=True, input=stdin,
                          env=None if env is None else {**os.environ, **env})
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_simulate_schedule_as_json():
    out = json.loads(run("simulate", "--doses", "0,0", "--json").stdout)
    assert out["tumor"] == pytest.approx([1.3, 1.9, 2.5])
    assert out["score"] == pytest.approx(2.5)


def test_simulate_random_policy_table_and_chart(tmp_path):
    html = tmp_path / "chart.html"
    out = run("simulate", "--seed", "0", "--html", str(html)).stdout
    assert out.splitlines()[0].split() == ["month", "tumor", "toxicity", "dose", "survival"]
    assert len(out.splitlines()) == 1 + 13 + 2
    text = html.read_text()
    assert "plotly" in text and "cdn.plot.ly" not in text.split("<body>")[0]


def test_simulate_params_file_matches_seeded_policy(tmp_path):
    import numpy as np

    from prefpolicy.core import random_params

    theta = random_params(np.random.default_rng(0))
    path = tmp_path / "policy.json"
    path.write_text(json.dumps({"params": theta.tolist()}))
    from_file = json.loads(run("simulate", "--params", str(path), "--json").stdout)
    from_seed = json.loads(run("simulate", "--seed", "0", "--json").stdout)
    assert from_file == from_seed


@pytest.mark.parametrize(
    "args, message",
    [
        ((), "exactly one of"),
        (("--doses", "0.5,1.5"), "[0, 1]"),
        (("--doses", "a,b"), "comma-separated"),
        (("--seed", "1", "--horizon", "-3"), "horizon"),
        (("--params", "missing.json"), "does not exist"),
    ],
)
def test_simulate_bad_input_names_the_problem(args, message):
    proc = run("simulate", *args, check=False)
    assert proc.returncode == 2
    assert message in proc.stderr


def test_reproduce_writes_the_four_files(tmp_path):
    import csv

    out = tmp_path / "fig"
    proc = run("reproduce", "--runs", "2", "--calls", "4", "--jobs", "1", "--out", str(out))
    assert "| calls |" in proc.stdout
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert list(rows[0]) == ["method", "run", "calls", "best_score"]
    assert {r["method"] for r in rows} == {"ppl-ei", "ppl", "ppl-parametric", "es"}
    assert len(rows) == 4 * 2 * 4 and rows[0]["calls"] == "1"
    best = json.loads((out / "best_policies.json").read_text())
    assert set(best) == {"ppl-ei", "ppl", "ppl-parametric", "es"}
    assert len(best["ppl"]) == 2 and len(best["ppl"][0]["params"]) == 41
    assert "plotly" in (out / "figure1.html").read_text()
    summary = (out / "summary.md").read_text()
    assert "Mann–Whitney" in summary and "p(ppl-ei<es)" in summary
    assert "| method | cured | clicks | contradictions |" in summary
    assert "constant dose 0.5: 2.736" in summary


def test_reproduce_runs_variants_of_a_method_from_a_constant_start(tmp_path):
    import csv

    out = tmp_path / "fig"
    run("reproduce", "--runs", "1", "--calls", "3", "--jobs", "1", "--out", str(out),
        "--methods", "ppl-parametric,ppl-parametric:gamma=5e5", "--start", "constant:dose=0.3")
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert {r["method"] for r in rows} == {"ppl-parametric", "ppl-parametric:gamma=5e5"}
    first = [float(r["best_score"]) for r in rows if r["calls"] == "1"]
    reference = CancerTreatment().rollout_doses([0.3] * 12).score()
    assert first == [pytest.approx(float(reference))] * 2  # both start from the dose 0.3
    summary = (out / "summary.md").read_text()
    assert "PPL-Parametric (γ = 5e5)" in summary and "start: constant:dose=0.3" in summary


def test_reproduce_on_a_cohort_reports_the_held_out_patients(tmp_path):
    from prefpolicy.core.sim.cohort import Cohort
    from prefpolicy.core.study.experiment import held_out_patients

    out = tmp_path / "fig"
    proc = run("reproduce", "--runs", "2", "--calls", "3", "--jobs", "1", "--out", str(out),
               "--methods", "ppl,es", "--cohort", "3", "--held-out", "50",
               "--expert", "oracle:criterion=worst")
    assert "Generalisation: the recommended policy on 50 held-out patients" in proc.stdout
    report = json.loads((out / "generalisation.json").read_text())
    assert report["training"].startswith("a cohort of 3 patients")
    # The figures are the recommended policies' own on the held-out cohort.
    best = json.loads((out / "best_policies.json").read_text())
    traj = Cohort(held_out_patients(50, 0)).rollout([r["params"] for r in best["ppl"]])
    assert report["methods"]["ppl"]["mean"] == pytest.approx(float(traj.score().mean()))
    assert report["methods"]["ppl"]["worst"] == pytest.approx(float(traj.worst_score().mean()))
    assert report["methods"]["ppl"]["tail"] == pytest.approx(float(traj.tail_score().mean()))
    assert "- expert: oracle:criterion=worst" in (out / "summary.md").read_text()
    constant = Cohort(held_out_patients(50, 0)).rollout_doses([0.5] * 12)
    assert report["constant"]["mean"] == pytest.approx(float(constant.score()))
    assert "| constant dose 0.5 |" in (out / "summary.md").read_text()
    # The anchors, found for the expert's criterion on training patients of their own.
    from prefpolicy.core.study.anchors import TRAINING, training_patients

    anchors = report["anchors"]
    assert anchors["criterion"] == "worst" and anchors["training_patients"] == TRAINING
    held = Cohort(held_out_patients(50, 0))
    train = Cohort(training_patients(TRAINING, 0))
    for name in ("constant", "schedule"):
        doses = anchors[name]["doses"]
        assert anchors[name]["mean"] == pytest.approx(float(held.rollout_doses(doses).score()))
        assert anchors[name]["training"] == pytest.approx(
            float(train.rollout_doses(doses).worst_score()))
    assert anchors["schedule"]["training"] <= anchors["constant"]["training"]
    assert f"| best constant dose ({anchors['constant']['dose']:.3f}) |" in proc.stdout
    assert "| best open-loop schedule |" in proc.stdout


@pytest.mark.parametrize("args, message", [
    (("--cohort", "65"), "cohort.size must be an integer in [1, 64]"),
    (("--methods", "ppl,sgd"), "unknown method sgd"),
    (("--expert", "psychic"), "unknown expert"),
    (("--expert", "mistake:epsilon=x"), "must be a number"),
    (("--query-mode", "triple"), "unknown query mode"),
    (("--methods", "ppl-ei:prior_scale=0"), "prior_scale must be a positive number"),
    (("--methods", "ppl:C"), "name=value"),
    (("--methods", "ppl,ppl"), "names a method twice"),
    (("--start", "constant:dose=1"), "a constant dose lies in [0.001, 0.999]"),
    (("--start", "sometimes"), "--start must be random or constant:dose=D"),
    (("--panel", "0.1,x"), "--panel is comma-separated rates of mistakes"),
    (("--panel", "0.1,0.5"), "rates of mistakes lie in [0, 0.5)"),
    (("--panel", "0.1", "--methods", "ppl"), "--panel runs ppl-ei"),
    (("--panel", "0.1", "--cohort", "4"), "--panel runs on the one patient"),
    (("--json",), "--json goes with --panel"),
    (("--panel", "0.1,0.2", "--overlap", "2"), "Invalid value for '--overlap'"),
])
def test_reproduce_bad_input_names_the_problem(args, message, tmp_path):
    proc = run("reproduce", "--runs", "1", "--calls", "2", "--out", str(tmp_path), *args,
               check=False)
    assert proc.returncode == 2 and message in proc.stderr


def test_reproduce_a_panel_writes_its_curves_and_estimates(tmp_path):
    out = tmp_path / "panel"
    proc = run("reproduce", "--panel", "0,0.3", "--runs", "2", "--clicks", "6", "--jobs", "1",
               "--methods", "ppl-ei:rounds=4", "--out", str(out), "--json")
    doc = json.loads(proc.stdout)
    assert set(doc) >= {"clicks", "reliability", "ranked_correctly", "answers_alike", "alone"}
    assert list(doc["clicks"]) == ["6"] and 1.5 < doc["clicks"]["6"] < 10
    assert {n: r["true"] for n, r in doc["reliability"].items()} == {"expert-1": 0.0,
                                                                      "expert-2": 0.3}
    assert all(0 <= r["estimated_mean"] < 0.5 for r in doc["reliability"].values())
    assert set(doc["alone"]) == {"expert-1", "expert-2"}
    rows = (out / "panel_clicks.csv").read_text().splitlines()
    assert rows[0] == "variant,run,clicks,best_score" and len(rows) == 1 + 4 * 2 * 7
    settings = json.loads((out / "panel.json").read_text())["settings"]
    assert settings["panel"] == "0,0.3"
    # A new session's config: today's defaults (not those a stored config is read with).
    assert settings["config"]["numerics"] == "portable"
    assert settings["config"]["reliability"] == "estimated"
    assert settings["config"]["placement"] == "confirm" and settings["config"]["rounds"] == 4
    table = run("reproduce", "--panel", "0,0.3", "--runs", "1", "--clicks", "3", "--jobs", "1",
                "--methods", "ppl-ei:rounds=4", "--out", str(out)).stdout
    assert "| panel, answers alike |" in table and "| expert-2 | 0.3 |" in table


def test_bench_quick_writes_every_figure_to_json_and_markdown(tmp_path):
    out = tmp_path / "bench.json"
    proc = run("bench", "--quick", "--out", str(out))
    assert "growing ppl" in proc.stderr  # progress while the learners grow
    results = json.loads(out.read_text())
    assert results["simulator"]["policy_months_per_second"] > 0
    rows = results["learner"]["rows"]
    assert [(r["method"], r["archive"]) for r in rows] == [
        ("ppl-ei", 3), ("ppl-ei", 5), ("ppl", 3), ("ppl", 5),
        ("ppl-parametric", 3), ("ppl-parametric", 5)]
    assert rows[0]["exponent_from_previous"] is None and "exponent_from_previous" in rows[1]
    assert {(r["query_mode"], r["archive"]) for r in results["api"]} == {
        (mode, size) for mode in ("pair", "ranking", "archive") for size in (3, 5)}
    (load,) = results["throughput"]
    assert load["workers"] == 2 and load["errors"] == 0
    assert load["answers"] == load["clients"] * load["answers_per_client"]
    assert load["client"] == "asyncio"
    assert load["client_cpu_ms_per_request"] > 0 and load["server_cpu_ms_per_request"] > 0
    assert results["reproduce"]["seconds"] > 0
    assert all(results["auth"][f"{k}_ms"] > 0 for k in ("health", "token", "login_ok",
                                                       "login_wrong"))
    assert set(results["load_average"]) == {"start", "learner", "fit", "cohort", "kernel",
                                            "api", "throughput", "jobs", "storage", "reproduce",
                                            "end"}
    idle, replay, imported = results["jobs"]["rows"]
    assert idle["phase"] == "idle" and replay["phase"].startswith("during a replay job")
    assert all(r["answers"] == 3 and r["p95_ms"] > 0 for r in (idle, replay, imported))
    assert set(results["elapsed_seconds"]) == set(results["load_average"])
    assert results["elapsed_seconds"]["end"] >= results["elapsed_seconds"]["reproduce"] > 0
    assert set(results["speed"]) == {"start", "end"}
    assert all(s["python_loop_ms"] > 0 and s["matmul_gflops"] > 0 for s in results["speed"].values())
    assert "openblas" in results["machine"].lower()
    assert {(r["archive"], r["solver"]) for r in results["fit"]} == {
        (10, "exact"), (10, "liblinear"), (20, "exact"), (20, "liblinear")}
    assert [r["patients"] for r in results["cohort"]] == [1, 4]
    assert all(r["ratio_to_plain"] > 0 and r["fast_ratio_to_plain"] > 0
               and 0 < r["draws_seconds"] and r["draws_ratio_to_plain"] > 0
               for r in results["cohort"])
    (new_cohort,) = results["new_cohort"]
    assert new_cohort["patients"] == 4 and new_cohort["sample"] > 0 and new_cohort["cma"] > 0
    kernel = results["kernel"]
    assert [r["patients"] for r in kernel] == [1, 4]
    assert all(r["numpy_ns"] > 0 and r["kernel_ratio"] > 0 and r["offspring_ratio"] > 0
               and r["fast_ratio"] > 0 for r in kernel)
    assert [r["answers"] for r in results["storage"]] == [5, 10]
    assert results["storage"][1]["snapshot_bytes"] > results["storage"][0]["snapshot_bytes"]
    table = out.with_suffix(".md").read_text()
    for heading in ("## Simulator", "## One expert call", "## REST API: answer",
                    "concurrent clients", "## `prefpolicy reproduce`", "load average",
                    "## Credentials", "## One expert call with a cohort", "## Session storage",
                    "## One expert call of a new cohort session",
                    "## RankSVM fit of problem (P)", "matrix product at",
                    "## The compiled rollout against numpy", "call × plain rollout",
                    "fast × plain rollout", "fast offspring", "draws × plain rollout",
                    "## Other users' answers while a replay or an import runs as a job"):
        assert heading in table
    assert "| ppl | 5 |" in table


def test_bench_without_api_and_reproduce(tmp_path):
    out = tmp_path / "bench.json"
    run("bench", "--sizes", "3,4", "--repeats", "1", "--no-api", "--no-reproduce",
        "--no-storage", "--no-cohort", "--out", str(out))
    results = json.loads(out.read_text())
    assert [r["archive"] for r in results["learner"]["rows"]] == [3, 4, 3, 4, 3, 4]
    assert "api" not in results and "throughput" not in results and "reproduce" not in results
    assert "storage" not in results and "cohort" not in results


# ---------------------------------------------------------------------------- users
def test_users_add_prints_an_api_token_as_its_last_line(tmp_path):
    from fastapi.testclient import TestClient

    from factories import bearer
    from prefpolicy.api import Settings, create_app

    db = f"sqlite:///{tmp_path / 'users.sqlite'}"
    added = run("users", "add", "clinician", "--password-stdin", "--db", db,
                stdin="a long enough password\n")
    token = added.stdout.strip().splitlines()[-1]
    assert token.startswith("ppa_") and len(token) > 40
    with TestClient(create_app(Settings(database_url=db))) as client:
        assert client.get("/api/auth/me", headers=bearer(token)).json() == \
            {"name": "clinician", "via": "token"}
        signed_in = client.post("/api/auth/login", json={"name": "clinician",
                                                         "password": "a long enough password"})
        assert signed_in.status_code == 200
    listed = run("users", "list", "--db", db).stdout.splitlines()
    assert listed[1].split()[:4] == ["clinician", "yes", "0", "1"]
    second = run("users", "token", "clinician", "--label", "nightly", "--db", db)
    assert second.stdout.strip().splitlines()[-1].startswith("ppa_")
    tokens = run("users", "tokens", "clinician", "--db", db).stdout.splitlines()
    assert [line.split()[-1] for line in tokens] == ["account", "nightly"]
    first_id = tokens[0].split()[0]
    run("users", "revoke", "clinician", first_id, "--db", db)
    with TestClient(create_app(Settings(database_url=db))) as client:
        assert client.get("/api/auth/me", headers=bearer(token)).status_code == 401


@pytest.mark.parametrize("args, stdin, message", [
    (("users", "add", "clinician", "--password-stdin"), "short\n", "at least 8 characters"),
    (("users", "add", "bad name", "--no-password"), None, "is not valid"),
    (("users", "add", "clinician"), "", "no terminal to ask for a password"),
    (("users", "add", "x", "--no-password", "--password-stdin"), None, "exclude each other"),
    (("users", "token", "nobody"), None, "no user called 'nobody'"),
    (("users", "revoke", "nobody"), None, "name one token id, or --all"),
])
def test_users_commands_refuse_bad_input_clearly(tmp_path, args, stdin, message):
    proc = run(*args, "--db", f"sqlite:///{tmp_path / 'u.sqlite'}", stdin=stdin, check=False)
    assert proc.returncode == 2
    assert message in proc.stderr


def test_a_user_name_is_taken_once(tmp_path):
    db = f"sqlite:///{tmp_path / 'u.sqlite'}"
    run("users", "add", "clinician", "--no-password", "--db", db)
    again = run("users", "add", "clinician", "--no-password", "--db", db, check=False)
    assert again.returncode == 2 and "already a user called 'clinician'" in again.stderr


def test_commands_read_the_database_from_the_environment(tmp_path):
    db = f"sqlite:///{tmp_path / 'env.sqlite'}"
    run("users", "add", "clinician", "--no-password", env={"PREFPOLICY_DB": db})
    assert "clinician" in run("users", "list", "--db", db).stdout


@pytest.mark.parametrize("workers", ["1", "2"])
def test_serve_on_a_taken_port_fails_before_making_a_sign_in_link(tmp_path, workers):
    import socket

    from prefpolicy.store import Database

    db = f"sqlite:///{tmp_path / 'taken.sqlite'}"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        proc = run("serve", "--port", port, "--workers", workers, "--db", db, check=False)
    assert proc.returncode == 2
    assert f"cannot listen on 127.0.0.1:{port}" in proc.stderr and "signin=" not in proc.stderr
    database = Database(db)
    try:  # no link was made
        with database.engine.connect() as connection:
            assert connection.exec_driver_sql(
                "SELECT count(*) FROM tokens WHERE kind = 'link'").scalar() == 0
    finally:
        database.dispose()


def test_a_restart_while_local_is_signed_in_prints_no_new_link_and_users_link_gives_one(
        tmp_path, capsys):
    from fastapi.testclient import TestClient

    from prefpolicy.api import Settings, create_app
    from prefpolicy.cli.main import _announce_first_start

    db = f"sqlite:///{tmp_path / 'local.sqlite'}"
    run("db", "upgrade", "--db", db)
    _announce_first_start(db, "127.0.0.1", 8000, None)
    first = capsys.readouterr().err
    assert "No one can sign in yet" in first
    link = first.split("?signin=")[1].split()[0]
    with TestClient(create_app(Settings(database_url=db))) as browser:
        assert browser.post("/api/auth/link", json={"token": link}).status_code == 200
        _announce_first_start(db, "127.0.0.1", 8000, None)  # the server restarts
        again = capsys.readouterr().err
        assert "signin=" not in again
        assert "'local' is signed in in a browser" in again and "prefpolicy users link" in again
        printed = run("users", "link", "--url", "http://127.0.0.1:9000/", "--db", db)
        url = printed.stdout.strip().splitlines()[-1]
        assert url.startswith("http://127.0.0.1:9000/?signin=ppl_")
    with TestClient(create_app(Settings(database_url=db))) as other_browser:
        signed_in = other_browser.post("/api/auth/link", json={"token": url.split("=")[1]})
        assert signed_in.json() == {"name": "local", "via": "cookie"}
    refused = run("users", "link", "nobody", "--db", db, check=False)
    assert refused.returncode != 0 and "no user called 'nobody'" in refused.stderr
