"""Bad messages and a logout on the live WebSocket (TestClient, a live simulator session in its
own process, real SQLite built by the migrations): a binary frame, deeply nested JSON or an
overlong message is answered in words and the socket goes on; a logout ends an open live
view within a few seconds."""

from __future__ import annotations

import json
import time

import pytest
from starlette.websockets import WebSocketDisconnect

from tests.helpers.api import admin_header, simulator_session


def _until(ws, kind: str, limit: int = 2000) -> dict:
    """The next message of ``kind`` (live angles and status stream in between)."""
    for _ in range(limit):
        msg = json.loads(ws.receive_text())
        if msg["type"] == kind:
            return msg
    raise AssertionError(f"no {kind} message")


def test_bad_messages_are_answered_in_words_and_the_socket_goes_on(client):
    c = client
    h = admin_header(c)
    sid = simulator_session(c, h)
    tok = h["Authorization"].split()[1]
    try:
        with c.websocket_connect(f"/api/sessions/{sid}/live?token={tok}") as ws:
            ws.send_bytes(b"\x00\x01binary")
            assert "not binary" in _until(ws, "error")["detail"]
            ws.send_text("[" * 2000 + "]" * 2000)  # json.loads: RecursionError
            assert "nested too deeply" in _until(ws, "error")["detail"]
            ws.send_text(json.dumps({"type": "ping", "pad": "x" * 10_000}))
            assert "too long" in _until(ws, "error")["detail"]
            ws.send_text(json.dumps({"type": "ping"}))
            _until(ws, "pong")  # still serving
    finally:
        c.post(f"/api/sessions/{sid}/close", headers=h)


def test_a_logout_ends_an_open_live_view(client):
    c = client
    h = admin_header(c)
    sid = simulator_session(c, h)
    tok = h["Authorization"].split()[1]
    try:
        with c.websocket_connect(f"/api/sessions/{sid}/live?token={tok}") as ws:
            _until(ws, "state")
            assert c.post("/api/auth/logout", headers=h).status_code == 200
            t0 = time.monotonic()
            with pytest.raises(WebSocketDisconnect) as info:
                for _ in range(100_000):
                    ws.receive_text()
            assert info.value.code == 4401
            assert time.monotonic() - t0 < 8.0
    finally:
        h2 = admin_header(c)
        c.post(f"/api/sessions/{sid}/close", headers=h2)
