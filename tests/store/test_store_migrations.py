"""The Alembic migrations build exactly the models' schema, from any working directory."""

import subprocess
import sys
from datetime import UTC, datetime

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect

from factories import db_url
from prefpolicy.store import Database, upgrade
from prefpolicy.store.models import Base


def test_migrations_match_the_models(tmp_path):
    url = db_url(tmp_path)
    upgrade(url)
    db = Database(url)
    with db.engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        assert compare_metadata(context, Base.metadata) == []
    db.dispose()


def test_upgrade_twice_is_harmless(tmp_path):
    url = db_url(tmp_path)
    upgrade(url)
    upgrade(url)
    db = Database(url)
    assert set(inspect(db.engine).get_table_names()) == \
        {"alembic_version", "users", "sessions", "answers", "policies", "snapshots",
         "tokens", "login_failures", "jobs", "idempotency_keys", "session_members"}
    db.dispose()


def test_db_upgrade_command_from_another_directory(tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    target = tmp_path / "nested" / "folder" / "x.sqlite"
    proc = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "db", "upgrade",
                           "--db", f"sqlite:///{target}"], cwd=work, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert "newest schema" in proc.stderr
    db = Database(f"sqlite:///{target}")
    assert "answers" in inspect(db.engine).get_table_names()
    db.dispose()


def test_db_upgrade_reports_a_bad_url(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "db", "upgrade",
                           "--db", "nosuchdialect://x"], cwd=tmp_path, capture_output=True,
                          text=True)
    assert proc.returncode == 2 and "nosuchdialect" in proc.stderr


def test_a_database_from_before_accounts_keeps_its_sessions(tmp_path):
    """0001 → 0002: the placeholder user keeps its sessions and can sign in by link."""
    from datetime import UTC, datetime

    from fastapi.testclient import TestClient
    from sqlalchemy import text

    from prefpolicy.api import Settings, create_app

    url = db_url(tmp_path)
    upgrade(url, "0001")
    db = Database(url)
    now = datetime(2026, 1, 1, tzinfo=UTC).replace(tzinfo=None)
    with db.engine.begin() as connection:
        connection.execute(text("INSERT INTO users (id, name, created_at) "
                                "VALUES (1, 'local', :now)"), {"now": now})
        connection.execute(text(
            "INSERT INTO sessions (id, owner_id, name, config, expert, seed, created_at) "
            "VALUES ('old', 1, 'before accounts', '{}', '{\"kind\": \"human\"}', 3, :now)"),
            {"now": now})
    db.dispose()
    upgrade(url)
    app = create_app(Settings(database_url=url))
    accounts = app.state.accounts
    link = accounts.first_start_link()
    assert link is not None  # the placeholder has neither password nor token
    with TestClient(app) as browser:
        assert browser.post("/api/auth/link", json={"token": link}).json()["name"] == "local"
        assert [u["name"] for u in accounts.users()] == ["local"]
        assert accounts.users()[0]["sessions"] == 1


def test_downgrading_accounts_keeps_the_sessions(tmp_path):
    from sqlalchemy import text

    from prefpolicy.store.migrate import alembic_config

    url = db_url(tmp_path)
    upgrade(url)
    db = Database(url)
    with db.engine.begin() as connection:
        connection.execute(text("INSERT INTO users (id, name, created_at, password_hash) "
                                "VALUES (1, 'local', '2026-01-01', NULL)"))
        connection.execute(text(
            "INSERT INTO sessions (id, owner_id, name, config, expert, seed, created_at) "
            "VALUES ('kept', 1, 'x', '{}', '{}', 3, '2026-01-01')"))
    db.dispose()
    from alembic import command

    command.downgrade(alembic_config(url), "0001")
    upgrade(url)
    db = Database(url)
    with db.engine.connect() as connection:
        assert connection.execute(text("SELECT id FROM sessions")).scalars().all() == ["kept"]
        assert connection.execute(text("PRAGMA foreign_key_check")).all() == []
    db.dispose()


def test_panels_upgrade_and_downgrade_keep_the_answers(tmp_path):
    """0006 → 0007: the answers stored before keep their rows, who answered unknown (null:
    read as the owner's); the panel's table refuses a role it does not know and goes with
    its session; back to 0006, the answers are still there, without the column."""
    from alembic import command
    from sqlalchemy import text
    from sqlalchemy.exc import IntegrityError

    from prefpolicy.store.migrate import alembic_config

    url = db_url(tmp_path)
    upgrade(url, "0006")
    db = Database(url)
    with db.engine.begin() as connection:
        connection.execute(text("INSERT INTO users (id, name, created_at) VALUES "
                                "(1, 'owner', '2026-01-01'), (2, 'clinician', '2026-01-01')"))
        connection.execute(text(
            "INSERT INTO sessions (id, owner_id, name, config, expert, seed, created_at) "
            "VALUES ('s', 1, 'x', '{}', '{}', 3, '2026-01-01')"))
        connection.execute(text(
            "INSERT INTO answers (session_id, seq, query_id, shown, ranking, source, "
            "created_at) VALUES ('s', 0, 0, '[1, 0]', '[[1], [0]]', 'human', '2026-01-01')"))
    db.dispose()
    upgrade(url)
    db = Database(url)
    with db.read() as repo:
        row = repo.session("owner", "s")
        assert row is not None and repo.answerers("s", 1) == [None]
        assert repo.session("clinician", "s") is None
    with db.write() as repo:
        repo.add_member("s", 2, "observer", datetime(2026, 1, 2, tzinfo=UTC))
    with db.read() as repo:
        assert repo.session_role("clinician", "s")[1] == "observer"
        assert [s.id for s, _ in repo.sessions("clinician")] == []  # it has no snapshot
    with pytest.raises(IntegrityError), db.engine.begin() as connection:
        connection.execute(text("INSERT INTO session_members (session_id, user_id, role, "
                                "added_at) VALUES ('s', 1, 'boss', '2026-01-01')"))
    with pytest.raises(IntegrityError), db.engine.begin() as connection:
        connection.execute(text("INSERT INTO session_members (session_id, user_id, role, "
                                "added_at) VALUES ('s', 2, 'expert', '2026-01-01')"))
    db.dispose()
    command.downgrade(alembic_config(url), "0006")
    db = Database(url)
    with db.engine.connect() as connection:
        assert "session_members" not in inspect(db.engine).get_table_names()
        assert "answered_by" not in {c["name"] for c in inspect(db.engine).get_columns("answers")}
        assert connection.execute(text("SELECT ranking FROM answers")).scalars().all() == \
            ["[[1], [0]]"]
        assert connection.execute(text("PRAGMA foreign_key_check")).all() == []
    db.dispose()
    upgrade(url)
    db = Database(url)
    with db.write() as repo:
        repo.add_member("s", 2, "expert", datetime(2026, 1, 3, tzinfo=UTC))
        repo.delete_session("s")
    with db.engine.connect() as connection:
        assert connection.execute(text("SELECT count(*) FROM session_members")).scalar() == 0
    db.dispose()
