import pytest


def pytest_configure(config):
    # Starlette's TestClient warns that it would prefer another HTTP client;
    # httpx is what the project uses for its own scripts and tests.
    config.addinivalue_line("filterwarnings",
                            "ignore:Using `httpx` with `starlette.testclient`")


@pytest.fixture
def client(tmp_path):
    from factories import make_client

    with make_client(tmp_path) as test_client:
        yield test_client


@pytest.fixture(scope="session")
def postgres():
    """A throwaway PostgreSQL server for the whole run, or a skip that says why there is none."""
    pytest.importorskip("psycopg", reason="psycopg is not installed: pip install -e '.[postgres]'")
    from pg_cluster import PostgresCluster, Unavailable

    try:
        cluster = PostgresCluster()
    except Unavailable as exc:
        pytest.skip(f"no PostgreSQL server: {exc}")
    yield cluster
    cluster.stop()


@pytest.fixture
def pg_url(postgres):
    """A new, empty database on the throwaway server."""
    import uuid

    return postgres.create_database(f"test_{uuid.uuid4().hex[:12]}")
