"""The live message rate follows the device's sample rate: a sample waits at most one
message period for its slot, so a 400 Hz device gets shorter periods than a 100 Hz one."""

import asyncio

import numpy as np
import pytest
from gaitdash.devices.emulators import DeviceEmulator, driver_options, make_ports
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import MAX_LIVE_RATE_HZ, SessionEngine, live_message_rate_hz
from gaitdash.services.store import SessionStore

from tests.helpers.asynchelp import run_async
from tests.helpers.engine import calibrate, engine_db, spy

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")


@pytest.mark.parametrize(
    ("configured", "rate", "expected"),
    [(50, 100, 50), (50, 400, 80), (50, 2000, MAX_LIVE_RATE_HZ), (120, 400, 120), (50, 60, 50)],
)
def test_message_rate(configured, rate, expected):
    assert live_message_rate_hz(configured, rate) == pytest.approx(expected)


def _rows_per_message(tmp_path, sampling_rate_hz: float, seconds: float) -> tuple[float, float]:
    """Median rows per live angles message and messages per second: serial-text sensors on
    ptys (one line per sample, as the bench and a clinic's sensors), after a calibration
    (angles are shown only then). The simulator device is not used: it delivers 10 ms
    batches, which would set the pace."""
    factory, uid, sid = engine_db(tmp_path / f"db{sampling_rate_hz:g}.sqlite", "Rate")

    links = tmp_path / f"links{sampling_rate_hz:g}"
    links.mkdir()
    ports = make_ports("serial-text", link_dir=links)
    emu = DeviceEmulator(
        "serial-text",
        ports,
        sampling_rate_hz=sampling_rate_hz,
        walking=False,
        tick_s=1.0 / sampling_rate_hz,
    ).start()

    async def scenario():
        device = create_device(
            "serial-text", sampling_rate_hz=sampling_rate_hz, **driver_options("serial-text", ports)
        )
        store = SessionStore(factory, uid, "physio")
        eng = SessionEngine(sid, device, store, asyncio.get_running_loop())
        angles = spy(eng, lambda m: m.get("type") == "angles")
        await eng.start()
        try:
            await calibrate(eng, 20)
            angles.clear()
            await asyncio.sleep(seconds)
            return [len(m["t"]) for m in angles]
        finally:
            await eng.close()

    try:
        rows = run_async(scenario())
    finally:
        emu.stop()
    return float(np.median(rows)), len(rows) / seconds


@pytest.mark.realtime  # at load 2x cores from other programs: 8 rows, 48 messages/s
def test_a_400_hz_device_gets_short_message_periods(tmp_path):
    """At 400 Hz each message holds about 5 rows (12.5 ms), not 8 (20 ms); at 100 Hz 2."""
    rows_400, per_s_400 = _rows_per_message(tmp_path, 400, 3.0)
    rows_100, _ = _rows_per_message(tmp_path, 100, 3.0)
    assert rows_400 <= 6, (rows_400, per_s_400)
    assert per_s_400 >= 55, per_s_400
    assert rows_100 <= 3, rows_100
