"""Serving the browser app: index, own files, the vendored plotly.js, their headers."""

import pytest
from fastapi.testclient import TestClient

from factories import db_url
from prefpolicy.api import Settings, create_app
from prefpolicy.api.frontend import FRONTEND_DIR, PLOTLY_FILE, mount_frontend, plotlyjs_version


@pytest.fixture
def web(tmp_path):
    app = create_app(Settings(database_url=db_url(tmp_path)))
    mount_frontend(app)
    mount_frontend(app)  # twice is once
    with TestClient(app) as client:
        yield client


def test_index_names_the_vendored_plotly_and_allows_no_other_host(web):
    response = web.get("/")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    assert response.headers["cache-control"] == "no-cache"
    csp = response.headers["content-security-policy"]
    assert "script-src 'self'" in csp and "connect-src 'self'" in csp
    page = response.text
    assert f'src="/static/vendor/plotly-{plotlyjs_version()}.min.js"' in page
    assert "{{" not in page and "http://" not in page and "https://" not in page
    assert '<script type="module" src="/static/js/app.js">' in page


def test_the_plotly_version_is_plotly_js_not_the_python_package():
    from plotly.offline import get_plotlyjs_version

    version = plotlyjs_version()
    assert f"plotly.js v{version}" in PLOTLY_FILE.read_text(encoding="utf-8")[:200]
    assert version == get_plotlyjs_version()


def test_modules_are_javascript_and_always_revalidated(web):
    response = web.get("/static/js/app.js")
    assert response.status_code == 200
    assert response.headers["content-type"] == "text/javascript; charset=utf-8"
    assert response.headers["cache-control"] == "no-cache"
    assert response.headers["x-content-type-options"] == "nosniff"
    again = web.get("/static/js/app.js", headers={"If-None-Match": response.headers["etag"]})
    assert again.status_code == 304 and again.headers["cache-control"] == "no-cache"
    assert web.get("/static/css/app.css").headers["content-type"] == "text/css; charset=utf-8"
    assert web.get("/static/img/icon.svg").headers["content-type"].startswith("image/svg+xml")


def test_every_module_the_app_imports_is_served(web):
    for path in sorted((FRONTEND_DIR / "js").rglob("*.js")):
        relative = path.relative_to(FRONTEND_DIR).as_posix()
        assert web.get(f"/static/{relative}").status_code == 200, relative


def test_vendored_plotly_is_cached_for_good_and_gzipped(web):
    url = f"/static/vendor/plotly-{plotlyjs_version()}.min.js"
    plain = web.get(url, headers={"Accept-Encoding": "identity"})
    assert plain.status_code == 200 and plain.content == PLOTLY_FILE.read_bytes()
    assert plain.headers["content-type"] == "text/javascript; charset=utf-8"
    assert plain.headers["cache-control"] == "public, max-age=31536000, immutable"
    raw = web.get(url, headers={"Accept-Encoding": "gzip"})
    assert raw.headers["content-encoding"] == "gzip" and raw.headers["vary"] == "Accept-Encoding"
    assert raw.content == PLOTLY_FILE.read_bytes()  # decoded by the client
    assert int(raw.headers["content-length"]) < len(plain.content) / 2
    revalidated = web.get(url, headers={"Accept-Encoding": "gzip",
                                        "If-None-Match": raw.headers["etag"]})
    assert revalidated.status_code == 304


@pytest.mark.parametrize("path", ["/static/index.html", "/static/README.md", "/static/js/nope.js",
                                  "/static/../pyproject.toml", "/static/js/../../pyproject.toml",
                                  "/static/vendor/plotly-0.0.1.min.js"])
def test_only_the_app_files_are_served(web, path):
    assert web.get(path).status_code == 404


def test_the_api_and_its_docs_are_unchanged(web):
    assert web.get("/api/health").json()["status"] == "ok"
    assert web.get("/docs").status_code == 200
    paths = web.get("/openapi.json").json()["paths"]
    assert all(path.startswith("/api/") for path in paths)
