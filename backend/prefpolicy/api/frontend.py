"""The browser app (SPEC §7): ``frontend/`` and the vendored plotly.js, served by the API.

``mount_frontend(app)`` adds

* ``GET /`` — ``frontend/index.html``, with the URL of the vendored plotly.js filled in;
* ``GET /static/{js,css,img}/…`` — the app's own files, revalidated on every load
  (they carry no version in their names, and ES modules import each other by
  plain relative URLs, so a stale cached module must never be used);
* ``GET /static/vendor/plotly-<version>.min.js`` — the plotly.js bundled with the
  ``plotly`` Python package, cached for a year: its name changes with its version.

Nothing is fetched from a CDN: hospital networks are often offline.
"""

from __future__ import annotations

import gzip
import hashlib
import re
import threading
from email.utils import formatdate
from pathlib import Path

import plotly
from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, Response
from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import FileResponse
from starlette.staticfiles import NotModifiedResponse, StaticFiles
from starlette.types import Scope

import prefpolicy

# The project runs from an editable install of its checkout (``pip install -e .``,
# as ``make run`` and ``make test`` do), so the package's source file sits at
# <checkout>/backend/prefpolicy/__init__.py and the app is two levels above it.
FRONTEND_DIR = Path(prefpolicy.__file__).resolve().parents[2] / "frontend"
PLOTLY_FILE = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
PLOTLY_PLACEHOLDER = "{{ plotly_js }}"
SERVED_DIRS = ("js", "css", "img")
JS_TYPE = "text/javascript; charset=utf-8"
# Some systems' MIME tables map .js to text/plain or application/x-javascript;
# browsers refuse to run a module served as anything but a JavaScript type.
CONTENT_TYPES = {".js": JS_TYPE, ".mjs": JS_TYPE, ".css": "text/css; charset=utf-8",
                 ".svg": "image/svg+xml", ".png": "image/png", ".json": "application/json"}
REVALIDATE = "no-cache"
IMMUTABLE = "public, max-age=31536000, immutable"
# plotly draws with inline styles and renders heatmaps to data: images; all
# else, scripts above all, must come from this server.
CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
       "img-src 'self' data: blob:; font-src 'self'; connect-src 'self'; object-src 'none'; "
       "base-uri 'none'; form-action 'self'; frame-ancestors 'none'")


def plotlyjs_version(path: Path = PLOTLY_FILE) -> str:
    """The version of the bundled plotly.js (not the Python package's), from its banner."""
    with open(path, encoding="utf-8") as handle:
        head = handle.read(512)
    match = re.search(r"plotly\.js v(\d[\w.+-]*)", head)
    if match:
        return match.group(1)
    from plotly.offline import get_plotlyjs_version

    return get_plotlyjs_version()


def plotly_url() -> str:
    return f"/static/vendor/plotly-{plotlyjs_version()}.min.js"


class _Vendored:
    """A large file served with an ETag, and gzipped once per process when the client accepts it."""

    def __init__(self, path: Path):
        self.path = path
        self._lock = threading.Lock()
        self._gzipped: tuple[float, bytes, str] | None = None

    def etag(self) -> str:
        stat = self.path.stat()
        return f'"{stat.st_mtime_ns:x}-{stat.st_size:x}"'

    def gzipped(self) -> tuple[bytes, str]:
        mtime = self.path.stat().st_mtime
        with self._lock:
            if self._gzipped is None or self._gzipped[0] != mtime:
                body = gzip.compress(self.path.read_bytes(), compresslevel=6, mtime=0)
                tag = f'"{hashlib.sha256(body).hexdigest()[:16]}-gz"'
                self._gzipped = (mtime, body, tag)
            return self._gzipped[1], self._gzipped[2]


class _FrontendFiles(StaticFiles):
    """The app's own files: only its asset folders, always revalidated, exact content types."""

    def get_path(self, scope: Scope) -> str:
        path = super().get_path(scope)
        # index.html is served (filled in) at "/", and the folder's notes are not for browsers.
        parts = Path(path).parts
        if not parts or parts[0] not in SERVED_DIRS:
            raise HTTPException(status_code=404)
        return path

    def file_response(self, full_path, stat_result, scope: Scope, status_code: int = 200):
        response = FileResponse(full_path, status_code=status_code, stat_result=stat_result,
                                media_type=CONTENT_TYPES.get(Path(full_path).suffix.lower()))
        response.headers["Cache-Control"] = REVALIDATE
        response.headers["X-Content-Type-Options"] = "nosniff"
        if self.is_not_modified(response.headers, Headers(scope=scope)):
            return NotModifiedResponse(response.headers)
        return response


def mount_frontend(app: FastAPI) -> None:
    """Serve the browser app at ``/`` and its files under ``/static`` (idempotent)."""
    if getattr(app.state, "frontend_mounted", False):
        return
    app.state.frontend_mounted = True
    vendored = _Vendored(PLOTLY_FILE)
    vendor_url = plotly_url()

    def index() -> Response:
        page = FRONTEND_DIR / "index.html"
        if not page.is_file():
            return Response(f"the browser app is missing: no {page.name} in the frontend folder",
                            status_code=404, media_type="text/plain; charset=utf-8")
        html = page.read_text(encoding="utf-8").replace(PLOTLY_PLACEHOLDER, vendor_url)
        return HTMLResponse(html, headers={"Cache-Control": REVALIDATE,
                                           "Content-Security-Policy": CSP,
                                           "X-Content-Type-Options": "nosniff",
                                           "Referrer-Policy": "no-referrer"})

    def plotly_js(request: Request) -> Response:
        headers = {"Cache-Control": IMMUTABLE, "Vary": "Accept-Encoding",
                   "X-Content-Type-Options": "nosniff",
                   "Last-Modified": formatdate(PLOTLY_FILE.stat().st_mtime, usegmt=True)}
        wants_gzip = "gzip" in request.headers.get("accept-encoding", "").lower()
        etag = vendored.gzipped()[1] if wants_gzip else vendored.etag()
        if etag in [tag.strip().removeprefix("W/")
                    for tag in request.headers.get("if-none-match", "").split(",")]:
            return Response(status_code=304, headers={**headers, "ETag": etag})
        if wants_gzip:
            body, _ = vendored.gzipped()
            return Response(body, media_type=JS_TYPE,
                            headers={**headers, "ETag": etag, "Content-Encoding": "gzip"})
        return FileResponse(PLOTLY_FILE, media_type=JS_TYPE, headers={**headers, "ETag": etag})

    app.add_api_route("/", index, methods=["GET", "HEAD"], include_in_schema=False)
    app.add_api_route(vendor_url, plotly_js, methods=["GET", "HEAD"], include_in_schema=False)
    if FRONTEND_DIR.is_dir():
        app.mount("/static", _FrontendFiles(directory=FRONTEND_DIR), name="static")
