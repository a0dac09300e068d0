"""examples/scripted_expert.py, run as a user runs it, against a real server: pair and
ranking modes, each rule, to done; a refusal is a message and exit status 1."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import prefpolicy
from factories import FAST
from prefpolicy.client import Client

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "scripted_expert.py"
SOURCE = str(Path(prefpolicy.__file__).resolve().parents[1])


def run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [SOURCE, os.environ.get("PYTHONPATH")]))}
    return subprocess.run([sys.executable, str(SCRIPT), *args], env=env, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("mode, rule", [("pair", "score"), ("ranking", "survival")])
def test_the_scripted_expert_teaches_a_session_to_done(server, token, mode, rule):
    done = run("--url", server.url, "--token", token, "--mode", mode, "--size", "3",
               "--rule", rule, "--answers", "4", "--seed", "2", "--keep",
               "--settings", json.dumps(FAST))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("session ") and f"{mode} mode" in lines[0]
    assert lines[-1].startswith("done after 4 answers (planned answers given)")
    assert sum(line.startswith("query ") for line in lines) == 4
    with Client(server.url, token) as pp:
        (kept,) = [s for s in pp.sessions.list() if s.id == lines[0].split()[1].rstrip(":")]
        assert kept.info.n_answers == 4 and kept.info.query_mode == mode
        assert {e.source for e in kept.history()} == {"script"}


def test_a_refusal_is_a_message_and_status_1(server, token):
    refused = run("--url", server.url, "--token", token, "--answers", "0")
    assert refused.returncode == 1 and "planned_answers" in refused.stderr
