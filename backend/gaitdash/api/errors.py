"""One error shape for every failure: ``{"error": <kind>, "detail": <sentence>}``."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..errors import GaitdashError
from ..services.trial_writer import describe_storage_error

log = logging.getLogger(__name__)


def error_response(
    status: int, kind: str, detail: str, headers: dict | None = None
) -> JSONResponse:
    return JSONResponse({"error": kind, "detail": detail}, status_code=status, headers=headers)


def _validation_detail(exc: RequestValidationError) -> str:
    parts = []
    for e in exc.errors()[:5]:
        where = ".".join(str(x) for x in e.get("loc", ()) if x not in ("body", "query", "path"))
        msg = e.get("msg", "invalid")
        if e.get("type") == "extra_forbidden":
            msg = "unknown field"
        elif e.get("type") == "json_invalid":
            msg = "the request body is not valid JSON"
        parts.append(f"{where}: {msg}" if where else msg)
    return "; ".join(parts) or "invalid request"


def install(app: FastAPI) -> None:
    """Register the handlers that turn every exception into the one error shape."""

    @app.exception_handler(GaitdashError)
    async def gaitdash_error(request: Request, exc: GaitdashError):
        """Every error of every layer: its class says the status, the kind and whether the
        message is for the user (see :mod:`gaitdash.errors`)."""
        if not exc.public:
            log.error("%s on %s %s: %s", type(exc).__name__, request.method, request.url.path, exc)
            return error_response(
                exc.status, exc.kind, "the database could not do that; it has been logged"
            )
        headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else None
        return error_response(exc.status, exc.kind, str(exc), headers)

    @app.exception_handler(OperationalError)
    async def database_unavailable(request: Request, exc: OperationalError):
        log.error("database refused %s %s: %s", request.method, request.url.path, exc.orig)
        return error_response(
            503,
            "storage_unavailable",
            f"{describe_storage_error(exc)}; nothing was changed. Try again in a moment; "
            "recordings in progress are kept.",
            {"Retry-After": "2"},
        )

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError):
        return error_response(422, "validation_error", _validation_detail(exc))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException):
        kind = {404: "not_found", 405: "method_not_allowed", 413: "too_large"}.get(
            exc.status_code, "error"
        )
        detail = exc.detail if isinstance(exc.detail, str) else "request failed"
        return error_response(exc.status_code, kind, detail)

    @app.exception_handler(OverflowError)
    async def number_too_large(request: Request, exc: OverflowError):
        # e.g. an id or offset beyond SQLite's 64-bit integers
        return error_response(
            422, "validation_error", "a number in the request is too large (ids and offsets)"
        )

    @app.exception_handler(Exception)
    async def unexpected(request: Request, exc: Exception):
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return error_response(
            500, "internal_error", "something went wrong on the server; the error has been logged"
        )
