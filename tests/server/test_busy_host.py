"""A busy computer is not a broken sensor: the session engine with the real
simulator, its device thread held up (a stall injected) or its loop blocked, then the
stored trial checked sample by sample.

- a 2.5 s stall of the device thread in mid-walk: every sample is kept, no NaN row, no gap;
- a 2 s stall just as Stop is pressed: the walk's end is still stored (Stop waits for it);
- the loop blocked while the inbox is small: the samples the host dropped are counted, shown
  in the live status, stored with the trial and worded in its analysis as the computer's
  fault, not a sensor's.
"""

from __future__ import annotations

import asyncio
import threading
import time

import numpy as np
import pytest
from gaitdash.services import acquisition
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AnalysisRepo, TrialRepo

from tests.helpers.asynchelp import run_async, wait_until
from tests.helpers.engine import calibrated_engine, engine_db

pytestmark = pytest.mark.usefixtures("steady_heap")

RATE_HZ = 100.0


class Stall:
    """Hold the simulator's device thread up once for ``seconds`` on its next delivery round,
    and let the loop run between every two sensors' deliveries afterwards (as a busy
    machine's scheduler may)."""

    def __init__(self, device):
        self.device = device
        self.seconds = 0.0
        self.armed = threading.Event()
        self.done = threading.Event()
        produce, deliver = device._produce, device._deliver

        def held_produce(start, now):
            if self.armed.is_set():
                self.armed.clear()
                time.sleep(self.seconds)
                now = time.monotonic()
                out = produce(start, now)
                self.done.set()
                return out
            return produce(start, now)

        def yielding_deliver(*args, **kwargs):
            deliver(*args, **kwargs)
            time.sleep(0.001)  # the GIL to the loop: it may drain between two sensors

        device._produce = held_produce
        device._deliver = yielding_deliver

    def arm(self, seconds: float) -> None:
        self.seconds = seconds
        self.done.clear()
        self.armed.set()


def _stored(factory, trial_id):
    with unit_of_work(factory) as s:
        t, q = TrialRepo(s).load_samples(trial_id)
        trial = TrialRepo(s).require(trial_id)
        latest = AnalysisRepo(s).latest_for_trial(trial_id)
        return (
            t,
            q,
            trial.host_dropped_samples,
            trial.host_lag_max_s,
            None if latest is None else dict(latest.summary),
        )


def _nan_rows(q) -> dict[str, int]:
    return {
        s: int((~np.isfinite(v)).any(axis=1).sum()) for s, v in q.items() if (~np.isfinite(v)).any()
    }


def test_a_stalled_device_thread_loses_no_sample(tmp_path):
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Stall")

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, tmp_path, RATE_HZ)
        stall = Stall(eng.device)
        try:
            trial = await eng.start_trial()
            t0 = time.monotonic()
            await asyncio.sleep(3)
            stall.arm(2.5)
            assert await wait_until(stall.done.is_set, 10)
            await asyncio.sleep(3)
            wall = time.monotonic() - t0
            await eng.stop_trial()
            return trial, wall
        finally:
            await eng.close()

    trial, wall = run_async(scenario())
    t, q, dropped, lag, summary = _stored(factory, trial)
    assert not _nan_rows(q), f"NaN rows by sensor: {_nan_rows(q)} of {t.size}"
    assert np.diff(t).max() < 1.5 / RATE_HZ, f"gap of {np.diff(t).max():.3f} s"
    assert t[-1] - t[0] > wall - 0.3, (t[-1] - t[0], wall)
    assert dropped == 0
    assert lag is not None and lag >= 2.4, lag  # the stall, measured
    assert summary is not None
    assert not any("missing" in w or "busy" in w for w in summary["warnings"])


def test_stop_during_a_stall_keeps_the_end_of_the_walk(tmp_path):
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "StopStall")

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, tmp_path, RATE_HZ)
        stall = Stall(eng.device)
        try:
            trial = await eng.start_trial()
            await asyncio.sleep(4)
            stall.arm(2.0)
            await asyncio.sleep(0.05)  # the device thread is now held up
            pressed = time.monotonic()
            await eng.stop_trial()
            answered = time.monotonic() - pressed
            return trial, pressed, answered
        finally:
            await eng.close()

    trial, pressed, answered = run_async(scenario())
    t, q, _, _, _ = _stored(factory, trial)
    assert not _nan_rows(q), _nan_rows(q)
    # everything due before Stop was pressed is stored, though it arrived 2 s later
    assert t[-1] >= pressed - 0.05 - 1.0 / RATE_HZ, f"{pressed - t[-1]:.2f} s cut off"
    assert t[-1] <= pressed + 0.02  # and nothing after it
    assert answered < acquisition.RECORD_WAIT_S + 2.0


def test_samples_the_host_drops_are_counted_and_blamed_on_the_computer(tmp_path, monkeypatch):
    monkeypatch.setattr(acquisition, "INBOX_BATCHES", 70)  # 0.1 s of 7 sensors' batches
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Dropped")
    status: list[dict] = []

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, tmp_path, RATE_HZ)
        try:
            trial = await eng.start_trial()
            await asyncio.sleep(5)
            time.sleep(1.0)  # the loop is blocked: the device thread fills the inbox
            await asyncio.sleep(5)
            status.append(eng._status_message())
            await eng.stop_trial()
            return trial
        finally:
            await eng.close()

    trial = run_async(scenario())
    _, q, dropped, _, summary = _stored(factory, trial)
    assert dropped is not None and dropped > 0.5 * 7 * RATE_HZ  # most of the 1 s, 7 sensors
    assert status[0]["host_dropped_s"] >= 0.5, status[0]["host_dropped_s"]
    missing = _nan_rows(q)
    assert set(missing) == set(q), missing  # every sensor at the same moments
    assert summary is not None, "the walk was still analysed"
    words = " ".join(summary["warnings"])
    assert "too busy" in words and "dropped" in words, summary["warnings"]
    assert "battery" not in words
