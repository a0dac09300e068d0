"""Alembic environment: runs migrations online against the configured URL.

The database is the connection or URL ``prefpolicy.store.upgrade`` passes in
(``config.attributes``); for the alembic command line, the PREFPOLICY_DB
environment variable or alembic.ini's ``sqlalchemy.url``.
"""

import os
from logging.config import fileConfig

from alembic import context

from prefpolicy.store.engine import make_engine, writer
from prefpolicy.store.models import Base

config = context.config
if config.config_file_name is not None:
    fileConfig(config.config_file_name)
url = (config.attributes.get("url") or os.environ.get("PREFPOLICY_DB")
       or config.get_main_option("sqlalchemy.url"))


def run_migrations(connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=Base.metadata,
        # SQLite cannot ALTER most things: batch mode rebuilds the table.
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    given = config.attributes.get("connection")
    if given is not None:
        run_migrations(given)
        return
    engine = make_engine(url)
    try:
        with writer(engine).connect() as connection:
            run_migrations(connection)
    finally:
        engine.dispose()


if context.is_offline_mode():
    raise SystemExit("offline (--sql) migrations are not supported; run them against a database")
run_migrations_online()
