"""A throwaway PostgreSQL server for the tests: Debian's binaries, a temporary folder, trust auth.

The server listens on a free loopback port and on a unix socket in its own
folder, and is run by an unprivileged OS user when the tests run as root
(PostgreSQL refuses to run as root).
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import subprocess
import tempfile
from pathlib import Path

from prefpolicy.bench.serve_process import free_port

SERVER_USER = "postgres"  # created by Debian's postgresql package


class Unavailable(RuntimeError):
    """No PostgreSQL server can be started here; the message says why."""


def find_bindir() -> Path:
    """The folder with initdb and pg_ctl: on PATH, else Debian's /usr/lib/postgresql/<v>/bin."""
    on_path = shutil.which("initdb")
    if on_path and shutil.which("pg_ctl"):
        return Path(on_path).parent
    def version(initdb: str) -> int:
        name = Path(initdb).parent.parent.name
        return int(name) if name.isdigit() else 0

    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=version)
    if not found:
        raise Unavailable("PostgreSQL server binaries (initdb, pg_ctl) not found; install "
                          "Debian's postgresql package (`make test-deps` does)")
    return Path(found[-1]).parent


class PostgresCluster:
    """initdb + pg_ctl start in a temporary folder; :meth:`stop` removes everything."""

    def __init__(self):
        self.bindir = find_bindir()
        self._user = None
        if os.geteuid() == 0:
            try:
                self._user = pwd.getpwnam(SERVER_USER)
            except KeyError:
                raise Unavailable(f"running as root and there is no unprivileged "
                                  f"{SERVER_USER!r} user to run the PostgreSQL server") from None
        # Not under pytest's own temporary folder: that one is private to the
        # user running the tests, and the server may run as another.
        self.root = Path(tempfile.mkdtemp(prefix="prefpolicy-pg-"))
        if self._user is not None:
            os.chown(self.root, self._user.pw_uid, self._user.pw_gid)
        self.data = self.root / "data"
        self.logfile = self.root / "server.log"
        self.port = free_port()
        self.started = False
        try:
            self._run("initdb", "-D", str(self.data), "-A", "trust", "-U", "postgres",
                      "-E", "UTF8", "--locale=C", "--no-sync")
            # Durability is not what these tests check: skip the fsyncs.
            options = (f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 "
                       "-c fsync=off -c synchronous_commit=off -c full_page_writes=off")
            self._run("pg_ctl", "-D", str(self.data), "-l", str(self.logfile), "-w",
                      "-t", "60", "-o", options, "start")
            self.started = True
        except BaseException:
            self.stop()
            raise

    def _run(self, tool: str, *args: str) -> None:
        command = [str(self.bindir / tool), *args]
        if self._user is not None:
            command = ["runuser", "-u", self._user.pw_name, "--", *command]
        proc = subprocess.run(command, cwd=self.root, capture_output=True, text=True,
                              timeout=120)
        if proc.returncode != 0:
            log = self.logfile.read_text() if self.logfile.exists() else ""
            raise Unavailable(f"{tool} failed ({proc.returncode}): {proc.stderr.strip()}\n{log}")

    def url(self, database: str = "postgres") -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def create_database(self, name: str) -> str:
        """A new empty database; its SQLAlchemy URL."""
        import psycopg

        with psycopg.connect(host="127.0.0.1", port=self.port, user="postgres",
                             dbname="postgres", autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def stop(self) -> None:
        if self.started:
            try:
                self._run("pg_ctl", "-D", str(self.data), "-m", "immediate", "-w", "stop")
            except Unavailable:
                pass
            self.started = False
        shutil.rmtree(self.root, ignore_errors=True)
