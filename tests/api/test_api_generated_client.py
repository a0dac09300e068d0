"""A client generated from the schema has a clean method for every operation: each
operationId is a unique Python identifier under a tag, and openapi-python-client, where
it is installed, generates every operation without a warning.

openapi-python-client is not in the test extras: it pins httpx below 0.29 and typer below
0.28, older than the project's.  ``make test`` installs it in a virtualenv of its own
(``.venv/generator``) and points ``OPENAPI_PYTHON_CLIENT`` at it; without it (a bare
``pytest``), that test is skipped.
"""

from __future__ import annotations

import json
import keyword
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from factories import make_client

GENERATOR = os.environ.get("OPENAPI_PYTHON_CLIENT") or shutil.which("openapi-python-client")
GENERATOR = str(Path(GENERATOR).resolve()) if GENERATOR else None


def _schema(tmp_path) -> dict:
    with make_client(tmp_path) as client:
        return client.get("/openapi.json").json()


def _operations(schema: dict) -> list[tuple[str, str, dict]]:
    return [(method, path, op) for path, methods in schema["paths"].items()
            for method, op in methods.items()]


def test_every_operation_is_a_clean_unique_method_name_under_a_tag(tmp_path):
    operations = _operations(_schema(tmp_path))
    ids = [op["operationId"] for _, _, op in operations]
    assert len(ids) == len(set(ids)) >= 25, sorted(ids)
    for method, path, op in operations:
        name = op["operationId"]
        assert name.isidentifier() and not keyword.iskeyword(name), (method, path, name)
        assert op.get("tags"), (method, path)
        assert path.startswith("/api/v1/"), path  # the alias is not listed twice


@pytest.mark.skipif(GENERATOR is None, reason="openapi-python-client is not installed (set "
                                              "OPENAPI_PYTHON_CLIENT to its executable)")
def test_openapi_python_client_generates_every_operation_without_a_warning(tmp_path):
    schema = _schema(tmp_path)
    document = tmp_path / "openapi.json"
    document.write_text(json.dumps(schema))
    out = tmp_path / "generated"
    out.mkdir()
    # Its formatting step runs the ruff beside it.
    env = {**os.environ, "PATH": os.pathsep.join([str(Path(GENERATOR).parent),
                                                  os.environ.get("PATH", "")])}
    run = subprocess.run([GENERATOR, "generate", "--path", str(document), "--meta", "none"],
                         cwd=out, env=env, capture_output=True, text=True, timeout=300)
    said = run.stdout + run.stderr
    assert run.returncode == 0, said
    assert "warning" not in said.lower() and "error" not in said.lower(), said
    (package,) = [p for p in out.iterdir() if p.is_dir()]
    generated = {p.stem for p in (package / "api").rglob("*.py") if p.stem != "__init__"}
    assert generated == {op["operationId"] for _, _, op in _operations(schema)}
