"""The FastAPI application: ``create_app(settings)`` builds one, isolated by its settings."""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from .. import __version__
from ..service import Conflict, Invalid, NotFound, Service, ServiceError
from ..store import Database, upgrade
from .frontend import mount_frontend
from .limits import BodyLimits
from .routes import exchange, health, policies, queries, sessions
from .settings import Settings

DESCRIPTION = """
Teach a treatment policy from an expert's preferences: create a session, fetch
its open query, answer it with a ranking of the shown policies, repeat.

**Errors** have a JSON body whose `detail` names the problem, and change nothing:

- **404** no such session, or no such policy in it.
- **409** the request does not fit the session's state: a *different* answer
  to an already answered query, a query id that is not open, undo with no answer.
- **413** a request body over the size limit ({body} bytes; {imports} bytes for
  import), refused before it is parsed.
- **415** a request body that is not `application/json`.
- **422** an invalid request: a malformed body; a ranking that does not order
  exactly the shown policies (an unknown id, an id twice, a shown policy left
  out); bad learner settings; an export that does not reproduce.

Answers are idempotent per query id: the same answer again returns the same response.
"""

STATUS = {NotFound: 404, Conflict: 409, Invalid: 422}
logger = logging.getLogger("prefpolicy.api")


def create_app(settings: Settings | None = None) -> FastAPI:
    """An app on the database of ``settings`` (migrated to head unless told otherwise)."""
    settings = settings or Settings()
    db = Database(settings.database_url)
    if settings.migrate:
        upgrade(settings.database_url, engine=db.engine)

    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        yield
        db.dispose()

    description = DESCRIPTION.format(body=settings.max_body_bytes,
                                     imports=settings.max_import_bytes)
    app = FastAPI(title="prefpolicy", version=__version__, description=description,
                  lifespan=lifespan)
    app.state.settings = settings
    app.state.service = Service(db)
    for router in (health.router, sessions.router, exchange.router, queries.router,
                   policies.router):
        app.include_router(router)
    mount_frontend(app)
    app.add_middleware(BodyLimits, default=settings.max_body_bytes,
                       overrides={("POST", "/api/sessions/import"): settings.max_import_bytes})
    app.add_exception_handler(ServiceError, _service_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(Exception, _unexpected)
    return app


def app_from_env() -> FastAPI:
    """Factory for server worker processes: settings from the environment."""
    return create_app(Settings.from_env())


def _service_error(_request: Request, exc: ServiceError) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=STATUS.get(type(exc), 400))


def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
    problems = [{"loc": [str(p) for p in e["loc"]], "msg": e["msg"], "type": e["type"]}
                for e in exc.errors()]
    detail = "; ".join(f"{_where(p['loc'])}: {p['msg']}" for p in problems)
    return JSONResponse({"detail": detail, "errors": problems}, status_code=422)


def _unexpected(_request: Request, exc: Exception) -> JSONResponse:
    # Clients always get JSON; the traceback goes to the server log, not to them.
    logger.error("unhandled error", exc_info=exc)
    return JSONResponse({"detail": "internal server error"}, status_code=500)


def _where(loc: list[str]) -> str:
    # ("body", "ranking", "0") reads better as "ranking.0"; "body" alone is the whole body.
    parts = loc[1:] if loc[:1] == ["body"] and len(loc) > 1 else loc
    return ".".join(parts)
