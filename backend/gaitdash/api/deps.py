"""Shared dependencies: the app state, the current user, roles, CSRF and audit.

Routes declare them in FastAPI's ``Annotated`` style with the aliases defined here
(``user: LoggedInUser``, ``admin: AdminUser``, ``alignment: AlignmentQuery = "published"``)
rather than ``= Depends(...)`` / ``= Query(...)`` defaults."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Query, Request
from fastapi.requests import HTTPConnection

from ..services.errors import Forbidden, Unauthorized
from ..storage.db import unit_of_work
from ..storage.repositories import AuditRepo, UserRepo
from ..storage.roles import ADMIN

COOKIE = "gaitdash_session"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


@dataclass(frozen=True)
class CurrentUser:
    id: int
    username: str
    role: str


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
    try:
        uid = int(payload["uid"])
        generation = int(payload.get("gen", 0))
    except (KeyError, TypeError, ValueError):
        raise Unauthorized("invalid credentials: please log in again") from None
    with unit_of_work(st.read_factory) as s:
        user = UserRepo(s).get(uid) if 0 < uid < 2**62 else None
        if user is None or not user.active:
            raise Unauthorized("this account no longer exists or is disabled")
        if generation != (user.token_version or 0):
            # logout (or a password change) moved the account's token version on
            raise Unauthorized("this session has ended (logged out): please log in again")
        return CurrentUser(user.id, user.username, user.role)


def current_user(request: Request) -> CurrentUser:
    """The user ``RequireLogin`` already authenticated, else authenticate now."""
    from .middleware import USER_SCOPE_KEY

    known = request.scope.get(USER_SCOPE_KEY)
    if isinstance(known, CurrentUser):
        return known
    token, via_cookie = token_from(request)
    return authenticate(request, token, via_cookie, request.method)


#: the logged-in user (401 when there is none), as a route parameter: ``user: LoggedInUser``
LoggedInUser = Annotated[CurrentUser, Depends(current_user)]


def websocket_origin_ok(ws: HTTPConnection, via_cookie: bool) -> bool:
    """Whether a WebSocket's ``Origin`` may use the session: a browser page must come from
    this server (same host:port as the ``Host`` it connected to) or a configured allowed
    origin. With the cookie an Origin is required (a browser always sends one); a script
    with ``?token=`` may leave it out."""
    origin = ws.headers.get("origin")
    if origin is None:
        return not via_cookie
    allowed = set(ws.app.state.gaitdash.settings.allowed_origins)
    host = ws.headers.get("host", "")
    own = {f"http://{host}", f"https://{host}"}
    return origin.rstrip("/") in own | {o.rstrip("/") for o in allowed}


def require_admin(user: LoggedInUser) -> CurrentUser:
    if user.role != ADMIN:
        raise Forbidden("only an administrator may do that")
    return user


#: the logged-in user, who must be an administrator (403 otherwise): ``admin: AdminUser``
AdminUser = Annotated[CurrentUser, Depends(require_admin)]

#: the ``alignment`` query parameter of the analysis and report routes (default "published")
AlignmentQuery = Annotated[str, Query(description="published | offset")]


def audit(
    request: Request,
    user: CurrentUser | None,
    action: str,
    entity: str | None = None,
    entity_id=None,
    detail: dict | None = None,
) -> None:
    """Append one audit entry in its own short unit of work."""
    st = request.app.state.gaitdash
    client = request.client.host if request.client else None
    with unit_of_work(st.factory) as s:
        AuditRepo(s).append(
            action,
            user_id=user.id if user else None,
            username=user.username if user else None,
            entity=entity,
            entity_id=entity_id,
            detail=detail or {},
            client_addr=client,
        )
