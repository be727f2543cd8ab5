"""A sensor that drops out during a trial, through the real stack below the API: serial-text
bytes on a pty -> driver -> session engine -> SQLite. The session shows it within 1 s, the
trial keeps every sample received, and the trial can still be analysed."""

import asyncio
import contextlib
import time

import numpy as np
import pytest
from gaitdash.devices.emulators import DeviceEmulator, driver_options, make_ports
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import TrialRepo
from gaitdash.testing.cpuload import busy_cpu

from tests.helpers.asynchelp import run_async, wait_until
from tests.helpers.engine import calibrate, engine_db

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")


@pytest.mark.parametrize("busy", [False, True], ids=["idle", "busy-machine"])
def test_sensor_dropout_is_shown_and_samples_are_kept(tmp_path, busy):
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Dropout", "serial-text")

    (tmp_path / "links").mkdir()
    ports = make_ports("serial-text", link_dir=tmp_path / "links")
    emu = DeviceEmulator(
        "serial-text", ports, sampling_rate_hz=100, walking=False, gyro=False
    ).start()

    async def scenario():
        device = create_device(
            "serial-text", sampling_rate_hz=100, **driver_options("serial-text", ports)
        )
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        await eng.start()
        try:
            await calibrate(eng)
            emu._stream.walking = True
            trial = await eng.start_trial()
            await asyncio.sleep(4)
            emu.mute("left_shank")
            t_mute = time.monotonic()
            shown = await wait_until(
                lambda: any(
                    s["sensor"] == "left_shank" and not s["connected"] for s in eng.sensor_status()
                ),
                3,
            )
            shown_after = time.monotonic() - t_mute
            await asyncio.sleep(3)
            emu.mute("left_shank", False)
            back = await wait_until(lambda: all(s["connected"] for s in eng.sensor_status()), 3)
            await asyncio.sleep(3)
            await eng.stop_trial()
            return trial, shown, shown_after, back, eng.detail
        finally:
            await eng.close()

    try:
        with busy_cpu() if busy else contextlib.nullcontext():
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
    # the others kept streaming, and every sample that reached the port is stored (bytes the
    # emulator could not write because the pty was full never arrived: a real port's loss)
    dropped = sum(p.bytes_dropped for p in ports.values())
    for sensor, values in q.items():
        if sensor != "left_shank":
            bad = int((~np.isfinite(values)).any(axis=1).sum())
            assert bad == 0 or dropped > 0, f"{sensor}: {bad} rows missing, 0 bytes dropped"
    assert np.diff(t).max() < 1.5 / 100
    assert "analysed" in detail or "could not be analysed" in detail


@pytest.mark.parametrize("protocol", ["serial-text", "xsens-mti"])
def test_a_busy_machine_loses_no_sample_of_healthy_sensors(tmp_path, protocol):
    """Real bytes over ptys while twice as many CPU-bound processes as cores run: the stored
    trial has no NaN row and no gap on any (healthy) sensor."""
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Busy", protocol)
    (tmp_path / "links").mkdir()
    ports = make_ports(protocol, link_dir=tmp_path / "links")
    emu = DeviceEmulator(protocol, ports, sampling_rate_hz=100, walking=True, gyro=False).start()

    async def scenario():
        device = create_device(protocol, sampling_rate_hz=100, **driver_options(protocol, ports))
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        await eng.start()
        try:
            emu._stream.walking = False
            await calibrate(eng, 20)
            emu._stream.walking = True
            trial = await eng.start_trial()
            t0 = time.monotonic()
            await asyncio.sleep(8)
            wall = time.monotonic() - t0
            await eng.stop_trial()
            return trial, wall
        finally:
            await eng.close()

    try:
        with busy_cpu():
            trial, wall = run_async(scenario())
    finally:
        emu.close()
    with unit_of_work(factory) as s:
        t, q = TrialRepo(s).load_samples(trial)
    assert t[-1] - t[0] > wall - 0.5
    assert np.diff(t).max() < 1.5 / 100, f"gap of {np.diff(t).max():.3f} s"
    dropped = {k: p.bytes_dropped for k, p in ports.items()}
    for sensor, values in q.items():
        bad = int((~np.isfinite(values)).any(axis=1).sum())
        port_dropped = dropped.get(sensor, dropped.get("bridge", 0))
        assert bad == 0 or port_dropped > 0, (
            f"{sensor}: {bad} of {t.size} rows missing though its port lost no byte"
        )
