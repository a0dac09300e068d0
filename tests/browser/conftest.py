"""Browser tests: the app on a real uvicorn server, driven in Debian's headless Chromium.

The server runs in a thread of the test process on a temporary SQLite file,
with the app built as ``create_app(settings)`` plus ``mount_frontend(app)``.
Every page is offline: a request to any host but the test server is aborted
and recorded, and a test fails if one was attempted, or if the page logged
an error or a warning.
"""

from __future__ import annotations

import re
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import pytest

from prefpolicy.api import Settings, create_app
from prefpolicy.api.frontend import mount_frontend

# Debian's chromium package; Playwright's own browser download is not available here.
CHROMIUM = Path(shutil.which("chromium") or "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 1440, "height": 900}


@dataclass
class LiveServer:
    url: str
    netloc: str


@pytest.fixture(scope="session")
def live_server(tmp_path_factory):
    import uvicorn

    workdir = tmp_path_factory.mktemp("browser-server")
    app = create_app(Settings(database_url=f"sqlite:///{workdir / 'app.sqlite'}"))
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
    yield LiveServer(url=f"http://{host}:{port}", netloc=f"{host}:{port}")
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


@pytest.fixture
def page(browser, live_server):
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
    page = context.new_page()
    page.set_default_timeout(10_000)
    page.on("console", lambda m: watch.console.append(f"[{m.type}] {m.text}")
            if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: watch.errors.append(str(e)))
    page.watch = watch
    yield page
    context.close()
    assert not watch.problems(), "\n".join(watch.problems())

