"""The live status message's last strides, in the session engine with real devices: the
simulator's strides near its true speed; a device without gyroscope and accelerometer says
so instead of showing a number."""

from __future__ import annotations

import asyncio

import pytest
from gaitdash.devices.emulators import DeviceEmulator, driver_options, make_ports
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore

from tests.helpers.asynchelp import run_async
from tests.helpers.engine import calibrate, engine_db, spy

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")


def _db(tmp_path):
    return engine_db(tmp_path / "db.sqlite")


def _record(factory, uid, sid, device, walk=None, seconds=14.0):
    """Calibrate standing, record ``seconds`` of walking; every status message's strides."""

    async def scenario():
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        status = spy(eng, lambda m: m.get("type") == "status" and eng.state == "recording")
        await eng.start()
        try:
            await calibrate(eng)
            await eng.start_trial()
            if walk is not None:
                walk(True)
            await asyncio.sleep(seconds)
            await eng.stop_trial()
            after = eng._status_message()["strides"]
            return [m["strides"] for m in status], after
        finally:
            await eng.close()

    return run_async(scenario())


def test_simulator_last_strides_near_its_true_speed(tmp_path):
    factory, uid, sid = _db(tmp_path)
    device = create_device("simulator", seed=2, walking_speed_m_s=1.0, noise_deg=0.1)
    seen, after = _record(factory, uid, sid, device)
    assert seen and after is None  # only while a trial records
    assert seen[0]["sides"]["right"] is None or seen[0]["sides"]["right"]["n"] == 0
    last = seen[-1]
    assert last["available"] and last["window_s"] == 8.0
    for side in ("right", "left"):
        got = last["sides"][side]
        assert got["n"] == 3, last
        assert got["speed_m_s"] == pytest.approx(1.0, abs=0.08), got


def test_a_device_without_gyro_and_acc_shows_no_speed(tmp_path):
    factory, uid, sid = _db(tmp_path)
    ports = make_ports("serial-text", link_dir=tmp_path)
    emu = DeviceEmulator(
        "serial-text", ports, sampling_rate_hz=100, seed=1, walking=False, gyro=False, acc=False
    )
    emu.start()
    try:
        device = create_device("serial-text", **driver_options("serial-text", ports))
        seen, _ = _record(factory, uid, sid, device, walk=emu.set_walking, seconds=5.0)
    finally:
        emu.close()
    last = seen[-1]
    assert last["available"] is False
    assert "no foot gyroscope and accelerometer" in last["message"]
    assert all(v is None for v in last["sides"].values())
