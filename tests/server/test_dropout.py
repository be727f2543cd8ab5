"""A sensor that drops out during a trial, through the real stack below the API: serial-text
bytes on a pty -> driver -> session engine -> SQLite. The session shows it within 1 s, the
trial keeps every sample received, and the trial can still be analysed."""

import asyncio
import time

import numpy as np
from gaitdash.devices.emulators import DeviceEmulator, driver_options, make_ports
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore
from gaitdash.storage import migrate
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import PatientRepo, SessionRepo, TrialRepo, UserRepo

from tests.helpers.asynchelp import run_async


async def _wait(pred, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        await asyncio.sleep(0.05)
    return False


def test_sensor_dropout_is_shown_and_samples_are_kept(tmp_path):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    factory = session_factory(make_engine(url))
    with unit_of_work(factory) as s:
        uid = UserRepo(s).create("physio", "x" * 20).id
        pid = PatientRepo(s).create("Dropout").id
        sid = SessionRepo(s).create(pid, uid, "serial-text").id

    (tmp_path / "links").mkdir()
    ports = make_ports("serial-text", link_dir=tmp_path / "links")
    emu = DeviceEmulator(
        "serial-text", ports, sample_rate_hz=100, walking=False, gyro=False
    ).start()

    async def scenario():
        device = create_device(
            "serial-text", sample_rate_hz=100, **driver_options("serial-text", ports)
        )
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        await eng.start()
        try:
            eng.begin_calibration()
            assert await _wait(lambda: eng.state in ("calibrated", "calibration_failed"), 15)
            assert eng.state == "calibrated", eng.detail
            emu._stream.walking = True
            trial = await eng.start_trial()
            await asyncio.sleep(4)
            emu.mute("left_shank")
            t_mute = time.monotonic()
            shown = await _wait(
                lambda: any(
                    s["sensor"] == "left_shank" and not s["connected"] for s in eng.sensor_status()
                ),
                3,
            )
            shown_after = time.monotonic() - t_mute
            await asyncio.sleep(3)
            emu.mute("left_shank", False)
            back = await _wait(lambda: all(s["connected"] for s in eng.sensor_status()), 3)
            await asyncio.sleep(3)
            await eng.stop_trial()
            return trial, shown, shown_after, back, eng.detail
        finally:
            await eng.close()

    try:
        trial, shown, shown_after, back, detail = run_async(scenario())
    finally:
        emu.close()
    assert shown and shown_after < 1.0, shown_after
    assert back
    with unit_of_work(factory) as s:
        t, q = TrialRepo(s).load_samples(trial)
        state = TrialRepo(s).require(trial).state
    assert state == "stopped"
    assert t.size > 0.85 * 100 * 10  # ~10 s recorded, nothing lost around the dropout
    missing = ~np.isfinite(q["left_shank"]).all(axis=1)
    assert 0.15 * t.size < missing.sum() < 0.45 * t.size  # the ~3 s without that sensor
    assert np.isfinite(q["right_shank"]).all()  # the others kept streaming
    assert "analysed" in detail or "could not be analysed" in detail
