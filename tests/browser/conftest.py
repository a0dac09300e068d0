"""Browser tests: the app on a real uvicorn server, driven in Debian's headless Chromium.

The server runs in a thread of the test process on a temporary SQLite file,
with the app built as ``create_app(settings)`` plus ``mount_frontend(app)``.
Every page is offline: a request to any host but the test server is aborted
and recorded, and a test fails if one was attempted, or if the page logged
an error or a warning.

The server has one user, ``live_server.user``: the ``page`` fixture is signed
in as that user before the test starts, and ``live_server.client()`` calls the
API with that user's token. ``signed_out_page`` is a page nobody signed in.
"""

from __future__ import annotations

import re
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest

from prefpolicy.api import Settings, create_app
from prefpolicy.api.frontend import mount_frontend
from prefpolicy.service.accounts import SignInPolicy
from prefpolicy.service.jobs import Jobs

# Debian's chromium package; Playwright's own browser download is not available here.
CHROMIUM = Path(shutil.which("chromium") or "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 1440, "height": 900}


@dataclass
class LiveServer:
    url: str
    netloc: str
    app: Any
    user: str
    password: str
    token: str  # the user's API token
    jobs_run: list = field(default_factory=list)  # the jobs its job worker ran, in order

    def client(self, token: str | None = None) -> httpx.Client:
        """An API client of ``user`` (or of the owner of ``token``)."""
        return httpx.Client(base_url=self.url, timeout=30,
                            headers={"Authorization": f"Bearer {token or self.token}"})

    def add_user(self, name: str, password: str | None = None) -> str:
        """A new user (with the password, if given); returns the user's API token."""
        return self.app.state.accounts.add_user(name, password)

    def sign_in(self, context, name: str | None = None, password: str | None = None) -> None:
        """Sign a browser context in (its pages share the cookie with its request context)."""
        response = context.request.post(f"{self.url}/api/auth/login",
                                        data={"name": name or self.user,
                                              "password": password or self.password})
        assert response.ok, response.text()


@pytest.fixture(scope="session")
def live_server(tmp_path_factory):
    import uvicorn

    workdir = tmp_path_factory.mktemp("browser-server")
    # Every test signs in from 127.0.0.1 on this one server: the per-address limit of
    # failed sign-ins (tests/api/test_api_security.py) would otherwise count the wrong
    # passwords of every test before, and of every repetition of the suite.
    sign_in = SignInPolicy(max_failures_per_client=10_000)
    app = create_app(Settings(database_url=f"sqlite:///{workdir / 'app.sqlite'}",
                              sign_in=sign_in))
    mount_frontend(app)  # a no-op once create_app mounts the app itself
    # Port 0: the kernel picks a free port, read back once the server listens.
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            pytest.fail("the test server did not start")
        time.sleep(0.02)
    host, port = server.servers[0].sockets[0].getsockname()[:2]
    user, password = "clinician", "ward-3-night-shift"
    token = app.state.accounts.add_user(user, password)
    live = LiveServer(url=f"http://{host}:{port}", netloc=f"{host}:{port}", app=app,
                      user=user, password=password, token=token)
    # A job worker beside the server, as `prefpolicy serve` starts a job process: a
    # replay or an import too long for a request runs here.
    runner, stop = Jobs(app.state.service), threading.Event()

    def work() -> None:
        while not stop.is_set():
            if runner.run_next("browser-tests:1"):
                live.jobs_run.append(1)
            else:
                time.sleep(0.1)

    worker = threading.Thread(target=work, name="job worker", daemon=True)
    worker.start()
    yield live
    stop.set()
    worker.join(timeout=60)
    server.should_exit = True
    thread.join(timeout=10)


@pytest.fixture(scope="session")
def browser():
    if not CHROMIUM.exists():
        pytest.skip(f"browser tests need Debian's chromium at {CHROMIUM} "
                    "(apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="browser tests need Playwright for Python")
    with sync_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS,
                                              headless=True)
        yield launched
        launched.close()


@dataclass
class Watch:
    """What a page did that it should not: console errors and warnings, page errors,
    requests to other hosts."""

    console: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    external: list[str] = field(default_factory=list)
    allowed: list[re.Pattern] = field(default_factory=list)

    def allow(self, pattern: str) -> None:
        """Tolerate console messages matching ``pattern`` (the browser's own log line for an
        HTTP error response a test provokes on purpose)."""
        self.allowed.append(re.compile(pattern))

    def problems(self) -> list[str]:
        console = [m for m in self.console if not any(p.search(m) for p in self.allowed)]
        return ([f"console: {m}" for m in console] + [f"page error: {e}" for e in self.errors]
                + [f"external request: {u}" for u in self.external])


def _page(browser, live_server, *, signed_in: bool):
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True,
                                  base_url=live_server.url, locale="en-GB",
                                  timezone_id="Europe/Paris")
    watch = Watch()

    def offline(route, request):
        parts = urlsplit(request.url)
        if parts.scheme in ("http", "https", "ws", "wss") and parts.netloc != live_server.netloc:
            watch.external.append(request.url)
            route.abort()
        else:
            route.continue_()

    context.route("**/*", offline)
    if signed_in:
        live_server.sign_in(context)
    page = context.new_page()
    page.set_default_timeout(10_000)
    # A page's load (the app's scripts, plotly's among them, on a server that shares the
    # test process) can take longer while the other test worker loads the machine.
    page.set_default_navigation_timeout(30_000)
    page.on("console", lambda m: watch.console.append(f"[{m.type}] {m.text}")
            if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: watch.errors.append(str(e)))
    page.watch = watch
    yield page
    context.close()
    assert not watch.problems(), "\n".join(watch.problems())


@pytest.fixture
def page(browser, live_server):
    """A page whose browser is signed in as ``live_server.user``."""
    yield from _page(browser, live_server, signed_in=True)


@pytest.fixture
def signed_out_page(browser, live_server):
    """A page of a browser nobody signed in."""
    yield from _page(browser, live_server, signed_in=False)


# The layouts a view is checked at: a wide screen, and a narrow window.
WIDTHS = [1400, 800]


@pytest.fixture(params=WIDTHS, ids=lambda w: f"{w}px")
def wide(request, page):
    """``page`` at each of WIDTHS (``page.width`` says which)."""
    page.set_viewport_size({"width": request.param, "height": 900})
    page.width = request.param
    return page
