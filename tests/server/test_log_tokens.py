"""Tokens never reach a log: a real ``gaitdash serve`` writing its
log at the level a clinic runs it (info) and at uvicorn's most talkative (trace), a
``?token=`` WebSocket and an HTTP request with the token in its query and its header. The
log has the lines (the WebSocket "[accepted]" line, the request's ASGI scope at trace) but
never the token, the session cookie or the bearer credential."""

from __future__ import annotations

import asyncio
import json
import logging

import httpx
import pytest
import websockets
from gaitdash.services.logredact import REDACTED, RedactSecrets, redact
from gaitdash.testing.procs import Server

from tests.helpers.asynchelp import run_async


def _login(c: httpx.Client) -> tuple[str, str]:
    """A new admin's access token and the session cookie's value."""
    r = c.post("/api/auth/setup", json={"username": "admin", "password": "long password"})
    assert r.status_code == 201, r.text
    r = c.post("/api/auth/token", data={"username": "admin", "password": "long password"})
    assert r.status_code == 200, r.text
    return r.json()["access_token"], r.cookies.get("gaitdash_session") or ""


async def _websocket(url: str) -> None:
    async with websockets.connect(url) as ws:
        await ws.send(json.dumps({"type": "ping"}))
        while json.loads(await asyncio.wait_for(ws.recv(), 10))["type"] != "pong":
            pass


@pytest.mark.parametrize("level", ["info", "trace"])
def test_no_token_in_the_server_log(tmp_path, level):
    log_path = tmp_path / "server.log"
    server = Server(tmp_path / "data", "--log-level", level, log_path=log_path).start()
    try:
        c = httpx.Client(base_url=server.url, timeout=30)
        token, cookie = _login(c)
        pid = c.post(
            "/api/patients", json={"name": "Walker"}, headers={"Authorization": f"Bearer {token}"}
        ).json()["id"]
        sid = c.post(
            f"/api/patients/{pid}/sessions",
            json={"device": {"driver": "simulator", "seed": 1}},
            headers={"Authorization": f"Bearer {token}"},
        ).json()["id"]
        # the token in an HTTP query (and a header), and in the WebSocket's query
        r = httpx.get(f"{server.url}/api/auth/me", params={"token": token}, timeout=30)
        assert r.status_code in (200, 401), r.text
        run_async(_websocket(f"ws://127.0.0.1:{server.port}/api/sessions/{sid}/live?token={token}"))
        assert (
            c.post(
                f"/api/sessions/{sid}/close", headers={"Authorization": f"Bearer {token}"}
            ).status_code
            == 200
        )
    finally:
        server.stop()
    log = log_path.read_text()
    # the lines are there: the test reads the log uvicorn writes
    accepted = [ln for ln in log.splitlines() if "[accepted]" in ln]
    assert accepted, log[-3000:]
    assert all(f"token={REDACTED}" in ln for ln in accepted), accepted
    if level == "trace":
        assert "query_string" in log, log[-3000:]
    # and the secrets are not
    assert token not in log
    signature = token.rsplit(".", 1)[-1]  # not even its signature alone
    assert signature not in log
    if cookie:
        assert cookie not in log


def test_redact_covers_every_form_a_secret_takes():
    secret = "eyJ1Ijo1fQ.AbC-d_e"
    lines = [
        f'127.0.0.1:5 - "WebSocket /api/sessions/1/live?token={secret}" [accepted]',
        f"GET /api/x?a=1&token={secret}&b=2 HTTP/1.1",
        f"scope={{'query_string': b'token={secret}'}}",
        f"< Authorization: Bearer {secret}",
        f"< Cookie: other=1; gaitdash_session={secret}; x=2",
        f"/api/x?access_token={secret}",
        f"/api/x?token%3D{secret}",
    ]
    for line in lines:
        clean = redact(line)
        assert secret not in clean and REDACTED in clean, clean
    assert redact("a=1&b=2 nothing secret") == "a=1&b=2 nothing secret"


def test_filter_rewrites_the_record_with_its_arguments():
    record = logging.LogRecord(
        "uvicorn.error",
        logging.INFO,
        __file__,
        1,
        '%s - "WebSocket %s" [accepted]',
        ("127.0.0.1:9", "/live?token=abc.def"),
        None,
    )
    record.color_message = '%s - "WebSocket %s" [accepted]'
    assert RedactSecrets().filter(record) is True  # redacted, never dropped
    assert record.getMessage() == f'127.0.0.1:9 - "WebSocket /live?token={REDACTED}" [accepted]'
    assert not hasattr(record, "color_message")


def test_the_app_factory_installs_the_filter_however_uvicorn_was_started(tmp_path):
    """``uvicorn --factory gaitdash...`` configures its own logging: the app puts the filter
    on uvicorn's loggers itself, so their records are redacted before any handler."""
    from gaitdash.api.app import create_app
    from gaitdash.config import Settings

    for name in ("uvicorn.error", "uvicorn.access", "uvicorn.asgi"):
        for f in list(logging.getLogger(name).filters):
            logging.getLogger(name).removeFilter(f)
    create_app(Settings(data_dir=tmp_path, session_processes=False))
    seen: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            seen.append(record.getMessage())

    logger = logging.getLogger("uvicorn.error")
    handler = Keep()
    logger.addHandler(handler)
    level = logger.level
    logger.setLevel(logging.INFO)
    try:
        logger.info('%s - "WebSocket %s" [accepted]', "127.0.0.1:1", "/live?token=abc.def")
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    assert seen == [f'127.0.0.1:1 - "WebSocket /live?token={REDACTED}" [accepted]']
