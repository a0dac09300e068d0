"""The FastAPI application: ``create_app(settings)`` builds one, isolated by its settings."""

from __future__ import annotations

import gc
import logging
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from .. import __version__
from ..service.accounts import Accounts, RateLimited, Unauthorized
from ..service.errors import Conflict, Forbidden, Invalid, NotFound, ServiceError, TooLarge
from ..service.exchange import (
    MAX_IMPORT_ANSWERS,
    MAX_IMPORT_POLICIES,
    MAX_IMPORT_VALUES,
    import_size_error,
)
from ..service.jobs import Jobs
from ..service.sessions import Service
from ..store import Database, upgrade
from .auth import AuthGate, CrossOriginGuard
from .docs import offline_app
from .etags import ETags
from .frontend import mount_frontend
from .limits import MAX_DEPTH, MAX_VALUES, BodyLimits
from .pages import DEFAULT_LIMIT, MAX_LIMIT, via_alias
from .paths import ALIAS, API, everywhere
from .problems import problem
from .routes import auth, exchange, health, jobs, members, policies, queries, sessions, tokens
from .routes.errors import errors
from .schemas import MAX_RANKED, TOO_LARGE, WHOLE_BODY
from .settings import Settings

DESCRIPTION = """
Teach a treatment policy from an expert's preferences: create a session, fetch
its open query, answer it with a ranking of the shown policies, repeat.

**Versions**: every route is under `/api/v1`, as documented here. `/api` is an
alias of it for the scripts written before the version: the same routes with the same
handlers (`/api/sessions` is `/api/v1/sessions`), left out of this schema so that it
lists each operation once. The addresses the API gives out (`Location`) are under
`/api/v1`. The one difference is the lists (`GET /sessions`, `GET /tokens`): under
`/api/v1` a page `{{"items": [...], "next": URL or null}}`; under the alias a JSON array
as before, the whole list unless `limit` or `cursor` is given, the next page in the
`Link` header.

**Pages**: the lists (sessions, tokens, a session's history) take `limit` (1 to
{max_limit}, default {default_limit}) and `cursor` (the opaque position a `next` link
carries), and say where the next page is: `next` in the body (a URL, or null on the
last page) and `Link: <URL>; rel="next"`. A cursor stays right while things are added:
it names the last item given, not a count.

**Authentication**: send an API token as `Authorization: Bearer TOKEN`
(`prefpolicy users add NAME` prints one; `POST /api/v1/tokens` makes more), or
sign a browser in with `POST /api/v1/auth/login`, which sets an HttpOnly cookie.
Every route but `/api/v1/health`, `/api/v1/auth/login` and `/api/v1/auth/link` needs
one.

**Errors** have a JSON body whose `detail` names the problem, and change nothing:

- **401** no credentials, or a token that is revoked or a sign-in that has expired;
  wrong user name or password.
- **403** a write that a browser says comes from another site; what the user's role
  on a session does not allow: an observer's answer, undo or auto run, an expert's
  undo of another's answer, a member's delete, replay or change of the panel (the
  problem's `type` and `detail` say which).
- **404** no such session, or no such policy in it; a session the user neither owns
  nor is a member of is 404 too, as if it did not exist.
- **409** the request does not fit the session's state: a *different* answer
  to an already answered query, a query id that is not open, undo with no answer.
- **413** a request body over the size limit ({body} bytes; {imports} bytes for
  import), refused before it is parsed; an import over a limit of its size, which
  the message names: more than {import_values} values, {answers} answers or
  {policies} policies (all counted from the raw text, before it is parsed), more
  ids in its rankings or a re-run longer than one request may take.
- **415** a request body that is not `application/json`.
- **422** an invalid request: a malformed body; a body nested more than {depth}
  levels deep or (but an import) holding more than {values} values, refused before it
  is parsed; a ranking that does not order exactly the shown policies (an unknown
  id, an id twice, a shown policy left out) or carries more than {ranked} ids; bad
  learner settings; an export that does not reproduce.
- **429** too many failed sign-ins for a user name or from an address; the
  `Retry-After` header says when to try again.

Answers are idempotent per query id: the same answer again returns the same response.
"""

STATUS = {Unauthorized: 401, Forbidden: 403, NotFound: 404, Conflict: 409, TooLarge: 413,
          Invalid: 422, RateLimited: 429}
logger = logging.getLogger("prefpolicy.api")


def create_app(settings: Settings | None = None) -> FastAPI:
    """An app on the database of ``settings`` (migrated to head unless told otherwise)."""
    settings = settings or Settings()
    db = Database(settings.database_url)
    if settings.migrate:
        upgrade(settings.database_url, engine=db.engine)

    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        # What the server starts with (modules, routes, the app: hundreds of
        # thousands of objects) lives as long as it does.  Frozen, it leaves
        # the collector's full sweeps, which otherwise walked all of it every
        # few requests: 80-90 ms added to one answer in four in pair mode.
        gc.freeze()
        yield
        db.dispose()

    description = DESCRIPTION.format(
        max_limit=MAX_LIMIT, default_limit=DEFAULT_LIMIT, body=settings.max_body_bytes,
        imports=settings.max_import_bytes, ranked=MAX_RANKED, depth=MAX_DEPTH,
        values=f"{MAX_VALUES:,}", import_values=f"{MAX_IMPORT_VALUES:,}",
        answers=MAX_IMPORT_ANSWERS, policies=MAX_IMPORT_POLICIES)
    # /docs and /redoc from files shipped in the package, not a CDN (api/docs.py).
    # Each operation's operationId is its function's name (create_session, open_query,
    # answer, …): what a generated client calls it.
    app = offline_app(title="prefpolicy", version=__version__, description=description,
                      lifespan=lifespan, generate_unique_id_function=lambda route: route.name)
    app.state.settings = settings
    app.state.service = service = Service(db)
    app.state.jobs = Jobs(service)
    app.state.accounts = accounts = Accounts(db, settings.sign_in)
    # Every route under /api/v1, then under /api, its alias (api/paths.py): the same
    # handlers, out of the schema (each operation listed once, its operationId unique),
    # and marked as the alias's for the lists, whose pages keep their shape before.
    for prefix, documented in ((API, True), (ALIAS, False)):
        marks = [] if documented else [Depends(via_alias)]
        app.include_router(health.router, prefix=prefix, include_in_schema=documented)
        app.include_router(auth.router, prefix=prefix, include_in_schema=documented)
        for router in (sessions.router, exchange.router, queries.router, policies.router,
                       members.router, jobs.router, tokens.router):
            app.include_router(router, prefix=prefix, include_in_schema=documented,
                               dependencies=marks, responses=errors(401, 422))
    mount_frontend(app)
    # The last added runs first: cross-site check, then credentials, then ETags, then body
    # limits.
    imports = [("POST", path) for path in everywhere("/sessions/import")]
    app.add_middleware(BodyLimits, default=settings.max_body_bytes,
                       overrides=dict.fromkeys(imports, settings.max_import_bytes),
                       values=dict.fromkeys(imports, MAX_IMPORT_VALUES),
                       prechecks=dict.fromkeys(imports, import_size_error))
    app.add_middleware(ETags)
    app.add_middleware(AuthGate, accounts=accounts)
    app.add_middleware(CrossOriginGuard, trusted_origins=settings.trusted_origins)
    app.add_exception_handler(ServiceError, _service_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _unexpected)
    return app


def app_from_env() -> FastAPI:
    """Factory for server worker processes: settings from the environment."""
    return create_app(Settings.from_env())


def _status(exc: ServiceError) -> int:
    """The status of a refusal: its class's, or the nearest base class's that has one."""
    return next((STATUS[kind] for kind in type(exc).__mro__ if kind in STATUS), 400)


def _service_error(_request: Request, exc: ServiceError) -> JSONResponse:
    headers = {}
    if isinstance(exc, RateLimited):
        headers["Retry-After"] = str(exc.retry_after)
    elif isinstance(exc, Unauthorized):
        headers["WWW-Authenticate"] = "Bearer"
    return problem(_status(exc), str(exc), exc.problem, headers, **exc.facts)


def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
    problems = [{"loc": [str(p) for p in e["loc"]], "msg": e["msg"], "type": e["type"]}
                for e in exc.errors()]
    whole = (WHOLE_BODY, TOO_LARGE)
    detail = "; ".join(p["msg"] if p["type"] in whole else f"{_where(p['loc'])}: {p['msg']}"
                       for p in problems)
    status = 413 if any(p["type"] == TOO_LARGE for p in problems) else 422
    # A body that does not fit its schema, or (nothing wrong in the body) a path, query
    # or header parameter out of its range: a page's limit, a policy's id.
    in_body = any(p["loc"][:1] == ["body"] for p in problems)
    kind = "too-large" if status == 413 else "invalid-body" if in_body else "invalid-parameter"
    return problem(status, detail, kind, errors=problems)


async def _http_error(request: Request, exc: StarletteHTTPException):
    if exc.status_code == 400:
        # FastAPI's answer to a body it cannot decode (not UTF-8, say): invalid input, as
        # for any other malformed body.
        return problem(422, f"the request body cannot be read as JSON: {exc.detail}",
                       "invalid-body")
    response = await http_exception_handler(request, exc)
    if exc.status_code < 400:  # a 304, say: no body to explain
        return response
    return problem(exc.status_code, str(exc.detail), headers=dict(exc.headers or {}))


def _unexpected(_request: Request, exc: Exception) -> JSONResponse:
    # Clients always get JSON; the traceback goes to the server log, not to them.
    logger.error("unhandled error", exc_info=exc)
    return problem(500, "internal server error")


def _where(loc: list[str]) -> str:
    # ("body", "ranking", "0") reads better as "ranking.0"; "body" alone is the whole body.
    parts = loc[1:] if loc[:1] == ["body"] and len(loc) > 1 else loc
    return ".".join(parts)
