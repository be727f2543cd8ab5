"""The swapped-sensor check over a trial's first strides, in the session engine: a warning
in the live state message naming the swap, while the trial keeps recording."""

import asyncio

from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore
from gaitdash.storage import migrate
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import PatientRepo, SessionRepo, UserRepo

from tests.helpers.asynchelp import run_async, wait_until


def test_live_warning_names_the_swap(tmp_path):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    factory = session_factory(make_engine(url))
    with unit_of_work(factory) as s:
        uid = UserRepo(s).create("physio", "x" * 20).id
        pid = PatientRepo(s).create("Swapped").id
        sid = SessionRepo(s).create(pid, uid, "simulator").id

    async def scenario():
        device = create_device("simulator", seed=5, swap="right_thigh:left_thigh")
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        states: list[dict] = []
        publish = eng.hub.publish

        def spy(message):
            if message.get("type") == "state":
                states.append(message)
            publish(message)

        eng.hub.publish = spy  # type: ignore[method-assign]
        await eng.start()
        try:
            eng.begin_calibration()
            assert await wait_until(lambda: eng.state in ("calibrated", "calibration_failed"), 15)
            assert eng.state == "calibrated", eng.detail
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
