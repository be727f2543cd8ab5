"""Shared dependencies: the app state, the current user, roles, CSRF and the client address.

Routes declare them in FastAPI's ``Annotated`` style with the aliases defined here
(``user: LoggedInUser``, ``admin: AdminUser``, ``alignment: AlignmentQuery = "published"``)
rather than ``= Depends(...)`` / ``= Query(...)`` defaults."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Query, Request
from fastapi.requests import HTTPConnection

from ..services.auth import CurrentUser, account_for
from ..services.errors import Forbidden, Unauthorized
from ..storage.roles import ADMIN

__all__ = [
    "COOKIE",
    "AdminUser",
    "AlignmentQuery",
    "CurrentUser",
    "LoggedInUser",
    "authenticate",
    "client_of",
    "current_user",
    "origin_ok",
    "same_origin",
    "state",
    "token_from",
    "websocket_origin_ok",
]

COOKIE = "gaitdash_session"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
#: where ``middleware.RequireLogin`` leaves the authenticated user for ``current_user``
USER_SCOPE_KEY = "gaitdash.user"


def state(request: Request):
    return request.app.state.gaitdash


def token_from(request: HTTPConnection) -> tuple[str | None, bool]:
    """The session token (bearer header, cookie or ``?token=``) and whether it is the cookie."""
    auth = request.headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip(), False
    token = request.cookies.get(COOKIE) or request.query_params.get("token")
    return token, token is not None and COOKIE in request.cookies


def authenticate(
    request: HTTPConnection, token: str | None, via_cookie: bool, method: str
) -> CurrentUser:
    """The user a token belongs to; checks expiry, the account, and CSRF for cookie writes.

    ``request`` is an HTTP request or a WebSocket (the live view authenticates its socket)."""
    st = request.app.state.gaitdash
    if not token:
        raise Unauthorized("please log in")
    payload = st.signer.verify(token)
    if via_cookie and method not in SAFE_METHODS:
        if request.headers.get(CSRF_HEADER) != st.signer.csrf_for(token):
            raise Forbidden("missing or wrong CSRF token: reload the page and try again")
    return account_for(st.read_factory, payload)


def current_user(request: Request) -> CurrentUser:
    """The user ``RequireLogin`` already authenticated, else authenticate now."""
    known = request.scope.get(USER_SCOPE_KEY)
    if isinstance(known, CurrentUser):
        return known
    token, via_cookie = token_from(request)
    return authenticate(request, token, via_cookie, request.method)


#: the logged-in user (401 when there is none), as a route parameter: ``user: LoggedInUser``
LoggedInUser = Annotated[CurrentUser, Depends(current_user)]


def origin_ok(conn: HTTPConnection, *, required: bool) -> bool:
    """Whether a request's ``Origin`` is this server's (same host:port as the ``Host`` it
    came to) or a configured allowed origin. Without an ``Origin`` it passes unless
    ``required``, or unless the browser's ``Sec-Fetch-Site`` says another site or another
    port of this one sent it."""
    origin = conn.headers.get("origin")
    if origin is None:
        if conn.headers.get("sec-fetch-site") in ("cross-site", "same-site"):
            return False
        return not required
    allowed = set(conn.app.state.gaitdash.settings.allowed_origins)
    host = conn.headers.get("host", "")
    own = {f"http://{host}", f"https://{host}"}
    return origin.rstrip("/") in own | {o.rstrip("/") for o in allowed}


def websocket_origin_ok(ws: HTTPConnection, via_cookie: bool) -> bool:
    """Whether a WebSocket's ``Origin`` may use the session: a browser page must come from
    this server or a configured allowed origin. With the cookie an Origin is required (a
    browser always sends one); a script with ``?token=`` may leave it out."""
    return origin_ok(ws, required=via_cookie)


def same_origin(request: Request) -> None:
    """Refuse a login or set-up posted by a page of another origin (403), before the login
    limiter counts it: such a page could otherwise spend every attempt of a user's name and
    lock the clinic's own users out. Scripts that send no ``Origin`` still log in."""
    if not origin_ok(request, required=False):
        raise Forbidden(
            "a page of another site or program may not log in here: "
            "open gaitdash's own page and log in there"
        )


def require_admin(user: LoggedInUser) -> CurrentUser:
    if user.role != ADMIN:
        raise Forbidden("only an administrator may do that")
    return user


#: the logged-in user, who must be an administrator (403 otherwise): ``admin: AdminUser``
AdminUser = Annotated[CurrentUser, Depends(require_admin)]

#: the ``alignment`` query parameter of the analysis and report routes (default "published")
AlignmentQuery = Annotated[str, Query(description="published | offset")]


def client_of(request: HTTPConnection) -> str | None:
    """The client's address as the server sees it (after ``ProxyHeaders``), for the audit."""
    return request.client.host if request.client else None
