"""One real ``prefpolicy serve`` (uvicorn, a SQLite file) for the client's tests, and a
user of its own for each test."""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import pytest

import prefpolicy
from client_support import SMALL
from factories import Server, db_url
from prefpolicy.bench.serve_process import api_token

# The server runs the package these tests import, wherever the run found it.
_SOURCE = str(Path(prefpolicy.__file__).resolve().parents[1])


class Running:
    """The server, its database's URL and a way to add users."""

    def __init__(self, server: Server, db: str):
        self.server, self.db, self.url = server, db, server.url

    def new_token(self, name: str | None = None) -> str:
        """An API token of a new user (``name``, or a fresh one)."""
        return api_token(self.db, name or f"user-{uuid.uuid4().hex[:10]}")


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("client-server")
    db = db_url(workdir, "client.sqlite")
    before = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [_SOURCE, before]))
    try:
        running = Server(db, workdir)
    finally:
        if before is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = before
    yield Running(running, db)
    running.stop()


@pytest.fixture
def token(server) -> str:
    return server.new_token()


@pytest.fixture
def pp(server, token):
    from prefpolicy.client import Client

    with Client(server.url, token) as client:
        yield client


@pytest.fixture(scope="session")
def pager(server):
    """A user with 120 sessions (their ids newest first), made once for the paging tests."""
    import httpx

    token = server.new_token("pager")
    made = []
    with httpx.Client(base_url=server.url, timeout=60,
                      headers={"Authorization": f"Bearer {token}"}) as http:
        for k in range(120):
            response = http.post("/api/v1/sessions", json={"name": f"page {k}", **SMALL})
            assert response.status_code == 201, response.text
            made.append(response.json()["id"])
    return token, made[::-1]
