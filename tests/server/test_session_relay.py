"""``GET /api/sessions/{id}`` of a session in its own process shows what the in-process
engine shows: every field of
:meth:`~gaitdash.services.acquisition.SessionEngine.snapshot`, the live strides included,
with the values the WebSocket carries. A real ``gaitdash serve`` (sessions in their own
processes, the default) and a simulated walk."""

from __future__ import annotations

import httpx
import pytest
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.testing.sessions import calibrate, login, open_session

from tests.helpers.asynchelp import live_messages, run_async

SIM = {"driver": "simulator", "seed": 4, "noise_deg": 0.1, "walking_speed_m_s": 1.2}


def _in_process_fields() -> set[str]:
    """The fields the engine's own snapshot has (the shape the relay must keep)."""
    eng = SessionEngine(1, create_device("simulator"), store=None, loop=None)
    return set(eng.snapshot())


def _live(c, h, sid) -> dict:
    return c.get(f"/api/sessions/{sid}", headers=h).json()["live"]


def test_relayed_status_has_every_field_and_the_live_strides(server):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, tok = login(c)
    sid = open_session(c, SIM, h)["id"]
    fields = _in_process_fields()
    assert "strides" in fields  # the field this test is about
    assert set(_live(c, h, sid)) == fields

    calibrate(c, sid, h)
    tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
    url = f"ws://127.0.0.1:{server.port}/api/sessions/{sid}/live?token={tok}"
    ws = next(  # the last status message with strides
        (
            m
            for m in reversed(run_async(live_messages(url, 12)))
            if m["type"] == "status" and m.get("strides")
        ),
        {},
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
