"""The API's pages, ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc), from files shipped in
the package (fastapi-offline's), so that they work on a network with no way out, as the
browser app does: no page asks another host for anything (tests/browser).

Swagger UI is fastapi-offline's page as it is.  ReDoc's script asks Redocly's CDN for the
small logo of its "API docs by Redocly" line; it is served here with that address replaced
by an empty image.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html
from fastapi.responses import HTMLResponse, Response

# Where fastapi-offline serves its files (Swagger UI's, ReDoc's, a favicon).
ASSETS = "/docs-assets"
REDOC_SCRIPT = "/docs-assets-redoc.js"
_REDOC_LOGO = b"https://cdn.redoc.ly/redoc/logo-mini.svg"
_EMPTY_IMAGE = b"data:image/svg+xml,%3Csvg xmlns='http://www.w3.org/2000/svg'/%3E"


def offline_app(**kwargs) -> FastAPI:
    """``FastAPI(**kwargs)`` with /docs and /redoc served offline."""
    app = fastapi_offline.FastAPIOffline(redoc_url=None, static_url=ASSETS, **kwargs)

    @app.get("/redoc", include_in_schema=False)
    async def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_redoc_html(openapi_url=f"{root}{app.openapi_url}",
                              title=f"{app.title} - ReDoc",
                              redoc_js_url=f"{root}{REDOC_SCRIPT}", with_google_fonts=False,
                              redoc_favicon_url=f"{root}{ASSETS}/favicon.png")

    @app.get(REDOC_SCRIPT, include_in_schema=False)
    async def redoc_script() -> Response:
        return Response(_redoc_script(), media_type="text/javascript",
                        headers={"Cache-Control": "public, max-age=86400"})

    return app


@cache
def _redoc_script() -> bytes:
    script = (Path(fastapi_offline.__file__).parent / "static" / "redoc.standalone.js")
    return script.read_bytes().replace(_REDOC_LOGO, _EMPTY_IMAGE)
