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
