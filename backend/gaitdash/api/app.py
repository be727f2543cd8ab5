"""``create_app(settings)``: the FastAPI application with a lifespan that opens the database
(migrations applied), marks interrupted trials, and closes every live device on shutdown."""

from __future__ import annotations

import asyncio
import logging
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from .. import __version__
from ..config import Settings
from ..services import audit, logredact
from ..services import auth as auth_service
from ..services.security import LoginLimiter, TokenSigner
from ..services.startup import open_database, prepare_database
from ..services.trial_writer import drain_writers
from . import errors

log = logging.getLogger(__name__)


def frontend_dir() -> Path | None:
    """The UI folder (``index.html``, ``css/``, ``js/``): the package data ``gaitdash.frontend``
    (the repository's ``frontend/``, in an editable install and in a wheel alike), or None
    when it is not installed."""
    try:
        root = Path(str(resources.files("gaitdash.frontend")))
    except ModuleNotFoundError:
        return None
    return root if (root / "index.html").is_file() else None


FRONTEND = frontend_dir()


@dataclass
class AppState:
    settings: Settings
    engine: object
    factory: object
    read_factory: object
    signer: TokenSigner
    limiter: LoginLimiter
    sessions: dict = field(default_factory=dict)  #: session id -> SessionEngine
    opening: int = 0  #: sessions being opened (counted against ``max_live_sessions``)
    #: the first-run set-up's one-time code (None once an account exists)
    setup_code: str | None = None


def _announce_setup(st: AppState) -> None:
    """With no account yet, make the first-run set-up's one-time code and print it."""
    if auth_service.needs_setup(st.read_factory):
        st.setup_code = auth_service.new_setup_code()
        log.warning(
            "no account yet: create the first administrator on this computer, or from "
            "another one with the set-up code %s",
            st.setup_code,
        )


async def _shut_down(st: AppState, db) -> None:
    """Close every live session (each stores its trial), wait for the trial writers, write
    the audit entries of reads still pending, close the database."""
    live_sessions = list(st.sessions.values())
    closed = await asyncio.gather(
        *(eng.close() for eng in live_sessions), return_exceptions=True
    )  # all at once: each stores its trial in its own process
    for eng, result in zip(live_sessions, closed, strict=True):
        if isinstance(result, BaseException):
            log.error("closing session %s: %s", eng.session_id, result)
    if not await drain_writers(timeout_s=10.0):
        log.error(
            "some trials could not be stored before shutdown; their samples are "
            "in %s and are merged at the next start (if the disk allowed it)",
            st.settings.spill_dir,
        )
    unwritten = await asyncio.to_thread(audit.flush_pending, db.factory)
    if unwritten:
        log.error(
            "%d audit entries of reads could not be written before shutdown (the "
            "database could not be written): they are lost",
            unwritten,
        )
    db.close()


def create_app(settings: Settings | None = None, *, prepared: bool = False) -> FastAPI:
    """The app; ``prepared=True`` when the caller already ran ``prepare_database``."""
    settings = settings or Settings()
    # tokens never reach a log, however uvicorn was started
    logredact.install()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        logredact.install()  # after uvicorn configured its loggers and handlers
        interrupted = [] if prepared else prepare_database(settings)
        if interrupted:
            log.warning("trials interrupted by a previous shutdown: %s", interrupted)
        from ..services.security import dummy_password_hash

        dummy_password_hash()  # computed once now, so that no login pays for it
        log.info("at most %d live sessions (max_live_sessions)", settings.live_session_cap)
        db = open_database(settings.resolved_database_url)
        app.state.gaitdash = AppState(
            settings=settings,
            engine=db.engine,
            factory=db.factory,
            read_factory=db.read_factory,
            signer=TokenSigner(settings.resolved_secret_key(), settings.token_ttl_s),
            limiter=LoginLimiter(settings.login_attempts_per_minute),
        )
        _announce_setup(app.state.gaitdash)
        try:
            yield
        finally:
            await _shut_down(app.state.gaitdash, db)

    app = FastAPI(
        title="gaitdash",
        version=__version__,
        lifespan=lifespan,
        description="Clinical gait analysis from IMUs: sessions, live angles, trials.",
    )
    errors.install(app)

    # pure ASGI, outermost first: proxy headers, security headers, login, body size. Both
    # checks run before any route reads (or spools) a body.
    from .middleware import (
        UPLOAD_PATH,
        BodyLimit,
        KnownHost,
        ProxyHeaders,
        RequireLogin,
        SecurityHeaders,
        known_host_names,
    )

    def body_limit(path: str) -> int:
        if UPLOAD_PATH.match(path):
            return settings.max_body_bytes
        return settings.max_json_body_bytes

    app.add_middleware(BodyLimit, limit_for=body_limit)
    app.add_middleware(RequireLogin)
    app.add_middleware(SecurityHeaders)
    app.add_middleware(ProxyHeaders, trusted=settings.trusted_proxies)
    # outermost: an unknown host name is refused before anything else looks at the request
    app.add_middleware(KnownHost, names=known_host_names(settings.host, settings.allowed_hosts))

    from .routes import auth, health, parameters, patients, reports, session_pool, sessions, users

    for module in (health, parameters, auth, users, patients, sessions, session_pool, reports):
        app.include_router(module.router)

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    async def plotly_js():
        """plotly.js from the installed ``plotly`` package: no CDN, works offline."""
        try:
            import plotly
        except ImportError:
            return errors.error_response(404, "not_found", "the plotly package is not installed")
        path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
        return FileResponse(
            path, media_type="text/javascript", headers={"Cache-Control": "public, max-age=86400"}
        )

    if FRONTEND is not None:
        app.mount("/static", StaticFiles(directory=FRONTEND), name="static")
        index_html = FRONTEND / "index.html"

        @app.get("/", include_in_schema=False)
        async def index():
            return FileResponse(index_html)
    else:

        @app.get("/", include_in_schema=False)
        async def index_missing():
            return JSONResponse({"name": "gaitdash", "version": __version__, "api": "/docs"})

    return app
