"""A replayed recording is aligned and stored at the rate its file states, not at an assumed
100 Hz: a 200 Hz recording replayed through the session engine keeps every sample of the
trial (it used to be put on a 100 Hz grid, half its samples dropped, the trial stored as
100 Hz)."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from gaitdash.devices.registry import create_device
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import TrialRepo

from tests.helpers.asynchelp import run_async
from tests.helpers.engine import calibrate, engine_db

pytestmark = pytest.mark.usefixtures("steady_heap")


@pytest.mark.parametrize("sampling_rate_hz", [200.0, 50.0])
def test_a_replayed_recording_keeps_its_own_rate(tmp_path, sampling_rate_hz):
    path = tmp_path / "walk.csv"
    walk = simulate_walk(duration_s=14.0, seed=3, sampling_rate_hz=sampling_rate_hz, noise_deg=0.1)
    write_recording(path, walk.recording())
    device = create_device("replay", path=str(path), speed=1.0)
    assert device.sampling_rate_hz == sampling_rate_hz
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", device="replay")

    async def scenario() -> int:
        eng = SessionEngine(
            sid, device, SessionStore(factory, uid, "physio"), asyncio.get_running_loop()
        )
        await eng.start()
        try:
            assert eng.sampling_rate_hz == sampling_rate_hz
            await calibrate(eng)
            await eng.start_trial()
            await asyncio.sleep(3.0)
            # the browser's status message keeps its key for the measured rate: rate_hz
            status = eng.sensor_status()
            assert all("measured_rate_hz" not in st for st in status)
            assert status[0]["rate_hz"] == pytest.approx(sampling_rate_hz, rel=0.3)
            return await eng.stop_trial()
        finally:
            await eng.close()

    trial_id = run_async(scenario())
    with unit_of_work(factory) as s:
        repo = TrialRepo(s)
        trial = repo.require(trial_id)
        assert trial.sampling_rate_hz == sampling_rate_hz
        samples = repo.load_samples(trial_id)
    t = np.asarray(samples[0])
    steps = np.diff(t)
    # the stored grid is the file's: its median step is one sample of the recording
    assert np.median(steps) == pytest.approx(1.0 / sampling_rate_hz, rel=1e-6)
    assert trial.n_samples == t.size >= 0.8 * 3.0 * sampling_rate_hz
