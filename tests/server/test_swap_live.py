"""The swapped-sensor check over a trial's first strides, in the session engine: a warning
in the live state message naming the swap, while the trial keeps recording."""

import asyncio

import pytest
from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore

from tests.helpers.asynchelp import run_async, wait_until
from tests.helpers.engine import calibrate, engine_db, spy

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")


def test_live_warning_names_the_swap(tmp_path):
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Swapped")

    async def scenario():
        device = create_device("simulator", seed=5, swap="right_thigh:left_thigh")
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        states = spy(eng, lambda m: m.get("type") == "state")
        await eng.start()
        try:
            await calibrate(eng)
            await eng.start_trial()
            found = await wait_until(lambda: eng.sensor_swaps is not None, 30)
            state_during = eng.state
            snap = eng.snapshot()
            await eng.stop_trial()
            return found, state_during, snap, states
        finally:
            await eng.close()

    found, state_during, snap, messages = run_async(scenario())
    assert found and state_during == "recording"  # a warning: the trial went on
    (finding,) = snap["sensor_swaps"]["findings"]
    assert sorted(finding["sensors"]) == ["left_thigh", "right_thigh"]
    assert "right thigh and left thigh" in snap["sensor_swaps"]["message"]
    warned = [m for m in messages if m["sensor_swaps"]]
    assert warned and warned[0]["state"] == "recording"
    assert warned[0]["sensor_swaps"]["findings"][0]["kind"] == "left_right"
