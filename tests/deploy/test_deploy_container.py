"""The Dockerfile and docker-compose.yml agree with the CLI, the app and each other.

No container engine runs here, so what is checked is what can be without one:
the files parse, every command they run is one the CLI accepts with the
values they expect, and the port, volume and health path line up.
"""

import json
import re
import shlex
import tomllib
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import typer
import yaml
from sqlalchemy.engine import make_url
from typer.testing import CliRunner

from factories import make_client
from prefpolicy.cli.main import app as cli_app

ROOT = Path(__file__).resolve().parents[2]
PORT = 8000
SQLITE_URL = "sqlite:////data/prefpolicy.sqlite"


def dockerfile() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) in order, continuation lines joined, comments dropped."""
    text = (ROOT / "Dockerfile").read_text()
    joined = re.sub(r"\\\n", " ", text)
    out = []
    for line in joined.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def instruction(name: str) -> list[str]:
    return [rest for word, rest in dockerfile() if word == name]


def exec_form(rest: str) -> list[str]:
    value = json.loads(rest)
    assert isinstance(value, list) and all(isinstance(v, str) for v in value), rest
    return value


def compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def interpolate(value: str, env: dict | None = None) -> str:
    """Compose's ${NAME:-default} substitution, with an empty environment by default."""
    env = env or {}
    return re.sub(r"\$\{(\w+):-([^}]*)\}", lambda m: env.get(m[1], m[2]), value)


def serve_params(args: list[str]) -> dict:
    """The options ``prefpolicy serve`` parses from ``args``, without running it."""
    assert args[0] == "serve", args
    command = typer.main.get_command(cli_app).commands["serve"]
    return command.make_context("serve", list(args[1:])).params


def test_the_image_runs_the_cli_entry_point():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    (entrypoint,) = instruction("ENTRYPOINT")
    assert exec_form(entrypoint) == ["prefpolicy"] and "prefpolicy" in scripts


def test_the_image_serves_sqlite_on_the_volume_and_the_exposed_port():
    (cmd,) = instruction("CMD")
    params = serve_params(exec_form(cmd))
    assert params["host"] == "0.0.0.0" and params["port"] == PORT
    assert params["db"] == SQLITE_URL
    database = Path(make_url(params["db"]).database)
    volumes = [v for rest in instruction("VOLUME") for v in exec_form(rest)]
    assert any(database.is_relative_to(v) for v in volumes), (database, volumes)
    assert instruction("EXPOSE") == [str(PORT)]


def test_the_image_base_user_and_install():
    steps = dockerfile()
    assert steps[0] == ("FROM", "python:3.11-slim")
    users = instruction("USER")  # the last one is who the server runs as
    assert users and users[-1] not in ("root", "0")
    assert any(f"chown {users[-1]}" in rest and "/data" in rest for rest in instruction("RUN"))
    installs = [rest for rest in instruction("RUN") if "pip install" in rest]
    assert len(installs) == 1
    extras = set(re.findall(r"\.\[([\w,-]+)\]", installs[0])[0].split(","))
    optional = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert extras == {"postgres"} and extras <= set(optional)
    assert any(d.startswith("psycopg[binary]") for d in optional["postgres"])
    assert "-e" in shlex.split(installs[0])  # migrations/ and frontend/ sit beside the package
    copied = {source for rest in instruction("COPY") for source in shlex.split(rest)[:-1]}
    assert {"backend", "migrations", "frontend", "pyproject.toml"} <= copied


def test_the_build_context_keeps_what_the_image_copies():
    ignored = {line.strip() for line in (ROOT / ".dockerignore").read_text().splitlines()
               if line.strip() and not line.startswith("#")}
    assert {".venv", ".git", "data"} <= ignored
    assert not ignored & {"backend", "migrations", "frontend", "pyproject.toml", "README.md"}


def test_compose_services_profiles_ports_and_volumes():
    doc = compose()
    services = doc["services"]
    assert set(services) == {"app", "postgres", "app-postgres"}
    assert "profiles" not in services["app"]
    assert services["postgres"]["profiles"] == services["app-postgres"]["profiles"] == ["postgres"]
    assert services["app"]["ports"] == [f"127.0.0.1:8000:{PORT}"]
    assert services["app-postgres"]["ports"] == [f"127.0.0.1:8001:{PORT}"]
    assert services["app"]["volumes"] == ["data:/data"]
    assert services["postgres"]["volumes"] == ["pgdata:/var/lib/postgresql/data"]
    assert set(doc["volumes"]) == {"data", "pgdata"}
    for name in ("app", "app-postgres"):
        assert services[name]["build"] == "."


def test_compose_app_uses_the_image_command():
    # No command of its own: the image's CMD (SQLite on the volume) is what runs.
    assert "command" not in compose()["services"]["app"]


@pytest.mark.parametrize("env", [{}, {"POSTGRES_PASSWORD": "s3cret"}])
def test_compose_postgres_app_points_at_the_postgres_service(env):
    services = compose()["services"]
    app, db = services["app-postgres"], services["postgres"]
    params = serve_params([interpolate(arg, env) for arg in app["command"]])
    assert params["host"] == "0.0.0.0" and params["port"] == PORT and params["workers"] == 2
    # No --db: serve, like `prefpolicy users add` in the container, reads PREFPOLICY_DB.
    assert params["db"] is None
    url = make_url(interpolate(app["environment"]["PREFPOLICY_DB"], env))
    settings = {k: interpolate(v, env) for k, v in db["environment"].items()}
    assert url.drivername == "postgresql+psycopg"
    assert (url.host, url.port) == ("postgres", 5432)
    assert url.username == settings["POSTGRES_USER"]
    assert url.password == settings["POSTGRES_PASSWORD"] == env.get("POSTGRES_PASSWORD",
                                                                    "prefpolicy")
    assert url.database == settings["POSTGRES_DB"]
    assert app["depends_on"] == {"postgres": {"condition": "service_healthy"}}
    assert "pg_isready" in " ".join(db["healthcheck"]["test"])


def test_serve_help_lists_the_options_the_files_use():
    result = CliRunner().invoke(cli_app, ["serve", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    for option in ("--host", "--port", "--db", "--workers"):
        assert option in result.output


def test_serve_refuses_what_the_files_must_not_pass():
    # Refused while parsing, before any server or database is touched.
    for args, named in ((["--port", "70000"], "65535"), (["--listen", "0.0.0.0"], "--listen")):
        result = CliRunner().invoke(cli_app, ["serve", *args], env={"COLUMNS": "200"})
        assert result.exit_code == 2 and named in result.output, result.output


def test_the_image_health_check_asks_the_app_on_its_port(tmp_path):
    (health,) = instruction("HEALTHCHECK")
    (url,) = re.findall(r"http://[^'\"\s]+", health)
    parsed = urlsplit(url)
    assert (parsed.hostname, parsed.port) == ("127.0.0.1", PORT)
    with make_client(tmp_path) as client:
        response = client.get(parsed.path)
    assert response.status_code == 200 and response.json()["status"] == "ok"


def test_the_first_start_link_names_the_published_port():
    services = compose()["services"]
    for name in ("app", "app-postgres"):
        public = urlsplit(services[name]["environment"]["PREFPOLICY_PUBLIC_URL"])
        (published,) = services[name]["ports"]
        host, port, _container = published.split(":")
        assert (public.hostname, str(public.port)) == (host, port)


def test_every_command_in_the_image_uses_the_served_database():
    (env,) = [rest for rest in instruction("ENV") if "PREFPOLICY_DB" in rest]
    (cmd,) = instruction("CMD")
    assert env.split("=", 1)[1].strip() == serve_params(exec_form(cmd))["db"]


def test_the_image_compiles_the_rollout_once_for_the_user_it_runs_as():
    # numba reads its cache only where it may write: the user of the server owns it.
    env = " ".join(instruction("ENV"))
    assert "NUMBA_CACHE_DIR=/app/.numba-cache" in env
    runs = instruction("RUN")
    install = next(i for i, rest in enumerate(runs) if "pip install" in rest)
    (warm,) = [i for i, rest in enumerate(runs) if "from prefpolicy.core.sim.compiled import main; main()" in rest]
    assert warm > install
    user = instruction("USER")[-1]
    assert f"chown -R {user}:{user} /app/.numba-cache" in runs[warm]
