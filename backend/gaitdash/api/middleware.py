"""Pure ASGI middleware that runs before any route reads a request body (size limits first).

- :class:`ProxyHeaders`: ``X-Forwarded-For`` / ``X-Forwarded-Proto`` are believed only from
  the addresses in ``Settings.trusted_proxies`` (default none); uvicorn's own handling is off.
- :class:`RequireLogin`: every ``/api/*`` HTTP request but the public ones needs a valid
  session (bearer token or cookie, with CSRF for cookie writes) *before* the route runs, so
  an unauthenticated request gets 401 without its body being read or spooled.
- :class:`BodyLimit`: counts the body's bytes as they arrive (chunked bodies included) and
  answers 413 as soon as the limit is passed; the rest of the body is never read.
- :class:`SecurityHeaders`: ``nosniff``, ``no-referrer``, ``no-store`` on every response.
- :class:`KnownHost`: a request whose ``Host`` names a host the server does not know is
  refused (a DNS-rebinding page reaches a local server under its own name).

Every refusal is the one error shape ``{"error", "detail"}``.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import re
from collections.abc import Callable, Iterable

import anyio.to_thread
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException
from starlette.requests import HTTPConnection
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ..services.errors import Forbidden, ServiceError, Unauthorized
from .deps import USER_SCOPE_KEY, authenticate, token_from

log = logging.getLogger(__name__)

#: /api routes that need no login (their bodies are still size-limited)
PUBLIC_API = ("/api/health", "/api/parameters")
PUBLIC_API_PREFIXES = ("/api/auth/",)
#: routes that take file uploads (the large limit); every other body gets the small one
UPLOAD_PATH = re.compile(r"^/api/sessions/[^/]+/trials/import$")


async def send_error(
    send: Send, status: int, kind: str, detail: str, headers: Iterable[tuple[str, str]] = ()
) -> None:
    body = json.dumps({"error": kind, "detail": detail}).encode()
    raw = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
        # the unread rest of the body makes the connection unusable: close it
        (b"connection", b"close"),
        *((k.encode("latin-1"), v.encode("latin-1")) for k, v in headers),
    ]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": body})


def _header(scope: Scope, name: bytes) -> str | None:
    for k, v in scope.get("headers", ()):
        if k == name:
            return v.decode("latin-1")
    return None


class BodyTooLarge(HTTPException):
    """Raised by the counting ``receive`` once the body passes the limit."""

    def __init__(self, limit: int):
        super().__init__(413, f"the request body is larger than {limit} bytes")
        self.limit = limit


class BodyLimit:
    """A streaming size limit on every request body (Content-Length or chunked)."""

    def __init__(self, app: ASGIApp, limit_for: Callable[[str], int]):
        self.app = app
        self.limit_for = limit_for

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limit_for(scope["path"])
        detail = f"the request body is larger than {limit} bytes, the largest this server takes"
        declared = _header(scope, b"content-length")
        if declared is not None:
            if not declared.strip().isdigit():
                await send_error(send, 400, "invalid_input", "bad Content-Length header")
                return
            if int(declared) > limit:
                await send_error(send, 413, "too_large", detail)
                return
        received = 0
        exceeded = False
        started = False

        async def counting_receive() -> Message:
            nonlocal received, exceeded
            if exceeded:
                raise BodyTooLarge(limit)
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    exceeded = True
                    raise BodyTooLarge(limit)
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if exceeded:
                return  # the app's answer to the broken body is replaced by the 413
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counting_receive, guarded_send)
        except Exception:
            if not exceeded:
                raise
        if exceeded and not started:
            await send_error(send, 413, "too_large", detail)


class RequireLogin:
    """Authenticate ``/api/*`` HTTP requests (but the public routes) before the route runs."""

    def __init__(self, app: ASGIApp):
        self.app = app

    @staticmethod
    def is_public(path: str) -> bool:
        if not path.startswith("/api/"):
            return True
        return path in PUBLIC_API or path.startswith(PUBLIC_API_PREFIXES)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self.is_public(scope["path"]):
            await self.app(scope, receive, send)
            return
        conn = HTTPConnection(scope)
        token, via_cookie = token_from(conn)
        try:
            user = await anyio.to_thread.run_sync(
                authenticate, conn, token, via_cookie, scope["method"]
            )
        except Unauthorized as exc:
            await send_error(send, 401, "unauthorized", str(exc), [("WWW-Authenticate", "Bearer")])
            return
        except Forbidden as exc:
            await send_error(send, 403, "forbidden", str(exc))
            return
        except ServiceError as exc:
            await send_error(send, 400, "error", str(exc))
            return
        except OperationalError as exc:
            log.error("database refused the login check: %s", exc.orig)
            await send_error(
                send,
                503,
                "storage_unavailable",
                "the database is not answering; try again in a moment",
                [("Retry-After", "2")],
            )
            return
        scope[USER_SCOPE_KEY] = user
        await self.app(scope, receive, send)


def _networks(entries: Iterable[str]) -> list:
    out = []
    for entry in entries:
        try:
            out.append(ipaddress.ip_network(entry.strip(), strict=False))
        except ValueError:
            raise ValueError(f"trusted_proxies: {entry!r} is not an IP address or network") from (
                None
            )
    return out


class ProxyHeaders:
    """Believe ``X-Forwarded-For``/``-Proto`` only from a configured proxy.

    From a trusted peer, the client address is the right-most ``X-Forwarded-For`` entry that
    is not itself a trusted proxy, and the scheme is ``X-Forwarded-Proto``; from anyone else
    both headers are ignored (the address is the TCP peer's)."""

    def __init__(self, app: ASGIApp, trusted: Iterable[str]):
        self.app = app
        self.trusted = _networks(trusted)

    def _is_trusted(self, host: str | None) -> bool:
        if not host or not self.trusted:
            return False
        try:
            addr = ipaddress.ip_address(host)
        except ValueError:
            return False
        return any(addr in net for net in self.trusted)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket") and self.trusted:
            client = scope.get("client")
            if client and self._is_trusted(client[0]):
                forwarded = _header(scope, b"x-forwarded-for")
                if forwarded:
                    hops = [h.strip() for h in forwarded.split(",") if h.strip()]
                    for hop in reversed(hops):
                        if not self._is_trusted(hop):
                            scope["client"] = (hop[:64], 0)
                            break
                proto = (_header(scope, b"x-forwarded-proto") or "").strip().lower()
                if proto in ("http", "https"):
                    ws = scope["type"] == "websocket"
                    scope["scheme"] = {"http": "ws", "https": "wss"}[proto] if ws else proto
        await self.app(scope, receive, send)


class SecurityHeaders:
    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                have = {k.lower() for k, _ in headers}
                for k, v in (
                    (b"x-content-type-options", b"nosniff"),
                    (b"referrer-policy", b"no-referrer"),
                    (b"cache-control", b"no-store"),
                ):
                    if k not in have:
                        headers.append((k, v))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, with_headers)


#: bind addresses that mean "every address of this machine"
WILDCARD_HOSTS = ("", "0.0.0.0", "::", "[::]")


def known_host_names(host: str, allowed: Iterable[str]) -> set[str]:
    """The host names a server listening on ``host`` answers to: ``localhost``, ``host``
    itself, ``allowed``, and this machine's names when it listens on every address."""
    import socket

    names = {"localhost", *(a.strip().lower().rstrip(".") for a in allowed)}
    if host in WILDCARD_HOSTS:
        names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
    else:
        names.add(host.strip("[]").lower().rstrip("."))
    return names


def host_ok(header: str, names: set[str]) -> bool:
    """Whether a ``Host`` header (``name``, ``name:port``, ``[v6]:port``, an address) is an
    address (it cannot be a rebinding name) or one of ``names``."""
    h = header.strip().lower()
    if h.startswith("["):
        h = h[1 : h.find("]")] if "]" in h else h[1:]
    elif h.count(":") == 1:
        h = h.rsplit(":", 1)[0]
    h = h.rstrip(".")
    try:
        ipaddress.ip_address(h)
        return True
    except ValueError:
        return h in names


class KnownHost:
    """Refuse (400, or close a WebSocket with 1008) a request whose ``Host`` is a name the
    server does not know: a page of another site whose name was made to point at this
    machine (DNS rebinding) would otherwise reach the local server as its own origin."""

    def __init__(self, app: ASGIApp, names: set[str]):
        self.app = app
        self.names = names

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket"):
            host = _header(scope, b"host")
            if host is not None and not host_ok(host, self.names):
                log.warning("refused a request for the unknown host name %r", host[:80])
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008})
                    return
                await send_error(
                    send,
                    400,
                    "unknown_host",
                    "this server does not answer to that host name: open it by its own "
                    "address, or add the name to GAITDASH_ALLOWED_HOSTS",
                )
                return
        await self.app(scope, receive, send)
