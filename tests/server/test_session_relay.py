"""``GET /api/sessions/{id}`` of a session in its own process shows what the in-process
engine shows: every field of
:meth:`~gaitdash.services.acquisition.SessionEngine.snapshot`, the live strides included,
with the values the WebSocket carries. A real ``gaitdash serve`` (sessions in their own
processes, the default) and a simulated walk."""

from __future__ import annotations

import asyncio
import json
import time

import httpx
import pytest
import websockets
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.testing.sessions import calibrate, login

from tests.helpers.asynchelp import run_async

SIM = {"driver": "simulator", "seed": 4, "noise_deg": 0.1, "walking_speed_m_s": 1.2}


def _in_process_fields() -> set[str]:
    """The fields the engine's own snapshot has (the shape the relay must keep)."""
    eng = SessionEngine(1, create_device("simulator"), store=None, loop=None)
    return set(eng.snapshot())


async def _last_status(url: str, seconds: float) -> dict:
    """The last status message with strides seen over ``seconds``."""
    last: dict = {}
    async with websockets.connect(url) as ws:
        t0 = time.time()
        while time.time() - t0 < seconds:
            try:
                msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=1))
            except TimeoutError:
                continue
            if msg["type"] == "status" and msg.get("strides"):
                last = msg
    return last


def _live(c, h, sid) -> dict:
    return c.get(f"/api/sessions/{sid}", headers=h).json()["live"]


def test_relayed_status_has_every_field_and_the_live_strides(server):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, tok = login(c)
    pid = c.post("/api/patients", json={"name": "Walker"}, headers=h).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": SIM}, headers=h).json()["id"]
    fields = _in_process_fields()
    assert "strides" in fields  # the field this test is about
    assert set(_live(c, h, sid)) == fields

    calibrate(c, sid, h)
    tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
    ws = run_async(
        _last_status(f"ws://127.0.0.1:{server.port}/api/sessions/{sid}/live?token={tok}", 12)
    )
    live = _live(c, h, sid)
    assert set(live) == fields
    assert live["state"] == "recording" and live["trial_id"] == tid
    # the live strides, as the WebSocket has them: three strides per foot by now
    strides = live["strides"]
    assert strides is not None, live
    assert set(strides) == set(ws["strides"])
    assert strides["available"] is True and strides["window_s"] == ws["strides"]["window_s"]
    for side in ("right", "left"):
        got = strides["sides"][side]
        assert got is not None and got["n"] == 3, strides
        assert set(got) == set(ws["strides"]["sides"][side])
        assert got["speed_m_s"] == pytest.approx(SIM["walking_speed_m_s"], abs=0.1), got
    # the other fields the status message carries
    assert live["storage"] == ws["storage"] is None
    assert [s["sensor"] for s in live["sensors"]] == [s["sensor"] for s in ws["sensors"]]
    assert live["trial_started_at"] is not None

    r = c.post(f"/api/trials/{tid}/stop", headers=h)
    assert r.status_code == 200, r.text
    live = _live(c, h, sid)
    assert set(live) == fields
    assert live["state"] == "stopped" and live["strides"] is None  # only while recording
    assert live["trial_started_at"] is None
    assert c.post(f"/api/sessions/{sid}/close", headers=h).status_code == 200
