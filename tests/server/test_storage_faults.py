"""Nothing recorded is lost when the database refuses writes.

Real parts throughout: a real SQLite file (migrated), the session engine with the simulated
device running in real time, and real faults: another connection holding the database's
write lock longer than the busy timeout, and a real full file system (a small tmpfs, where
the machine lets us mount one). The trial must keep every sample, say what is wrong in
words while it lasts, and stop must answer.
"""

import asyncio
import os
import shutil
import sqlite3
import subprocess
import threading
import time
import uuid

import numpy as np
import pytest
from gaitdash.services.store import SessionStore
from gaitdash.services.trial_writer import (
    Chunk,
    append_spill,
    read_spill,
    recover_spilled,
    spill_path,
)
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import TrialRepo

from tests.helpers.asynchelp import run_async, wait_until
from tests.helpers.engine import calibrated_engine, engine_db

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")

RATE = 100.0


def _assert_complete(factory, trial_id, seconds):
    """Every sample of the trial is stored: no gap, no NaN, at least ``seconds`` - 0.5 s
    long (``seconds``: the wall time from start to stop)."""
    with unit_of_work(factory) as s:
        t, q = TrialRepo(s).load_samples(trial_id)
        state = TrialRepo(s).require(trial_id).state
    assert state == "stopped"
    dt = np.diff(t)
    assert dt.max() < 1.5 / RATE, f"a gap of {dt.max():.3f} s in the stored trial"
    assert t[-1] - t[0] > seconds - 0.5, (t[-1] - t[0], seconds)
    for sensor, values in q.items():
        assert np.isfinite(values).all(), f"{sensor} has missing rows"
    return t


def test_a_locked_database_keeps_the_trial_on_disk_and_stores_it_afterwards(tmp_path):
    """Another program holds the write lock for 8 s (longer than the 5 s busy timeout):
    chunks fail, the clinician is told, the chunks are spilled beside the database, and
    once the lock goes every sample is stored in order."""
    db = tmp_path / "db.sqlite"
    factory, uid, sid = engine_db(db, "Faults")
    spill_dir = tmp_path / "spill"
    seen = {}

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, spill_dir, RATE)
        try:
            trial = await eng.start_trial()
            t_start = time.monotonic()
            await asyncio.sleep(1.5)
            locker = sqlite3.connect(db, timeout=30, isolation_level=None)
            locker.execute("BEGIN EXCLUSIVE")
            t_lock = time.monotonic()
            try:
                assert await wait_until(lambda: eng.storage_status() is not None, 12)
                seen["first"] = eng.storage_status()
                assert await wait_until(lambda: spill_path(spill_dir, trial).exists(), 5)
                # past the 5 s busy timeout: writes now fail, not just wait
                assert await wait_until(lambda: eng.writer.error is not None, 10)
                await asyncio.sleep(max(0.0, 8.0 - (time.monotonic() - t_lock)))
                seen["status"] = eng.storage_status()
                seen["snapshot"] = eng.snapshot()["storage"]
            finally:
                locker.execute("ROLLBACK")
                locker.close()
            await asyncio.sleep(2.0)
            seen["wall"] = time.monotonic() - t_start  # when Stop is pressed
            await eng.stop_trial()
            seen["detail"] = eng.detail
            return trial
        finally:
            await eng.close()

    trial = run_async(scenario())
    assert "not answering" in seen["first"]["problem"]  # a write hangs: told within ~2 s
    status = seen["status"]
    assert "busy" in status["problem"]
    assert status["message"].startswith("storage problem:")
    assert status["kept"] == "on disk" and seen["snapshot"]["buffered_s"] > 5.0
    assert "analysed" in seen["detail"]
    t = _assert_complete(factory, trial, seen["wall"])
    assert not spill_path(spill_dir, trial).exists()  # merged and removed
    assert t.size > 0.97 * RATE * seen["wall"] - 50


def test_stop_answers_while_the_database_is_locked_and_the_trial_is_stored_later(tmp_path):
    """Stop during the fault: it answers within a few seconds with the problem in words;
    the writer finishes the trial (stored and analysed) once the lock goes."""
    db = tmp_path / "db.sqlite"
    factory, uid, sid = engine_db(db, "Faults")

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, tmp_path / "spill", RATE)
        try:
            trial = await eng.start_trial()
            t_start = time.monotonic()
            await asyncio.sleep(2.0)
            locker = sqlite3.connect(db, timeout=30, isolation_level=None)
            locker.execute("BEGIN EXCLUSIVE")
            try:
                await asyncio.sleep(1.5)
                t0 = time.monotonic()
                await eng.stop_trial()
                took = time.monotonic() - t0
                wall = t0 - t_start
                detail = eng.detail
            finally:
                locker.execute("ROLLBACK")
                locker.close()
            writer = eng.writer
            assert await wait_until(writer.finished.is_set, 30)
            return trial, took, wall, detail, eng.detail
        finally:
            await eng.close()

    trial, took, wall, detail_during, detail_after = run_async(scenario())
    assert took < 10.0  # up to 3 s late-sensor wait + 3 s storing wait + one busy timeout
    assert detail_during.startswith("storage problem:") and "kept" in detail_during
    assert detail_after == "trial analysed"
    _assert_complete(factory, trial, wall)


def test_spill_file_round_trip_and_a_truncated_tail(tmp_path):
    """The spill file's records come back bit for bit; a record cut short is ignored."""
    rng = np.random.default_rng(0)
    sensors = ["pelvis", "right_thigh"]
    path = tmp_path / "spill" / "trial-7.chunks"
    chunks = []
    for seq in range(3):
        t = np.arange(10) / RATE + seq * 0.1
        chunk = Chunk(seq, t, {s: rng.normal(size=(10, 4)) for s in sensors})
        append_spill(path, 7, sensors, chunk)
        chunks.append(chunk)
    with open(path, "ab") as f:
        f.write(path.read_bytes()[:50])  # killed while writing a fourth record
    back = list(read_spill(path))
    assert [c.seq for _, _, c in back] == [0, 1, 2]
    for (tid, names, got), want in zip(back, chunks, strict=True):
        assert tid == 7 and names == sensors
        np.testing.assert_array_equal(got.time_s, want.time_s)
        for s in sensors:
            np.testing.assert_array_equal(got.quats[s], want.quats[s])


def test_spill_records_carry_gyro_and_acc_and_old_records_still_read(tmp_path):
    """A chunk's raw signals survive the spill file (NaN for a sensor without); a record
    written in the older layout (no "raw" in its header) still reads, without them."""
    import json
    import struct

    rng = np.random.default_rng(1)
    sensors = ["pelvis", "left_foot"]
    path = tmp_path / "trial-3.chunks"
    t = np.arange(10) / RATE
    q = {s: rng.normal(size=(10, 4)) for s in sensors}
    g = {"left_foot": rng.normal(size=(10, 3))}
    a = {"left_foot": rng.normal(size=(10, 3)), "pelvis": rng.normal(size=(10, 3))}
    append_spill(path, 3, sensors, Chunk(0, t, q, gyro=g, acc=a))
    # the layout before raw signals, written by hand: header without "raw"
    head = json.dumps({"trial_id": 3, "seq": 1, "n": 10, "sensors": sensors}).encode()
    old_q = np.stack([q[s] for s in sensors]).astype("<f8")
    with open(path, "ab") as f:
        f.write(b"GDCK" + struct.pack("<I", len(head)) + head)
        f.write((t + 1).astype("<f8").tobytes() + old_q.tobytes())
    (_, _, new), (_, names, old) = read_spill(path)
    np.testing.assert_array_equal(new.gyro["left_foot"], g["left_foot"])
    assert np.isnan(new.gyro["pelvis"]).all()
    np.testing.assert_array_equal(new.acc["pelvis"], a["pelvis"])
    assert names == sensors and old.seq == 1 and old.gyro is None and old.acc is None
    np.testing.assert_array_equal(old.quats["left_foot"], q["left_foot"])


def test_spilled_chunks_are_merged_at_the_next_start(tmp_path):
    """A server killed while the database refused writes left a spill file: the next start
    stores the chunks that were not stored yet (and skips those that were)."""
    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Faults")
    store = SessionStore(factory, uid, "physio")
    sensors = ["pelvis", "right_thigh", "right_shank", "right_foot"]
    trial = store.create_trial(sid, None, sensors, RATE)
    rng = np.random.default_rng(1)
    chunks = [
        Chunk(seq, np.arange(100) / RATE + seq, {s: rng.normal(size=(100, 4)) for s in sensors})
        for seq in range(4)
    ]
    store.append_trial_chunk(trial, 0, chunks[0])
    store.append_trial_chunk(trial, 1, chunks[1])
    spill_dir = tmp_path / "spill"
    for c in chunks[1:]:  # chunk 1 was stored although its write reported an error
        append_spill(spill_path(spill_dir, trial), trial, sensors, c)
    merged = recover_spilled(store, spill_dir)
    assert merged == {trial: 2}
    assert not spill_path(spill_dir, trial).exists()
    with unit_of_work(factory) as s:
        t, q = TrialRepo(s).load_samples(trial)
    np.testing.assert_array_equal(t, np.concatenate([c.time_s for c in chunks]))
    np.testing.assert_array_equal(
        q["right_shank"], np.concatenate([c.quats["right_shank"] for c in chunks])
    )


@pytest.fixture
def small_disk(tmp_path):
    """A 6 MB tmpfs: a real file system that fills up. Needs root and mount permission."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=6m", f"gaitdash-test-{uuid.uuid4().hex[:8]}", mnt],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", mnt], check=False)


def test_a_full_disk_keeps_the_trial_in_memory_and_recovers_when_space_is_freed(small_disk):
    """The disk fills during a trial: the clinician sees 'the disk is full, kept in memory';
    after space is freed the writes resume and the trial is complete."""
    factory, uid, sid = engine_db(small_disk / "db.sqlite", "Faults")
    seen = {}

    def fill():
        filler = small_disk / "filler"
        # unbuffered: a buffered file would retry its last block at close and raise there
        with open(filler, "wb", buffering=0) as f:
            try:
                while True:
                    f.write(b"\0" * 65536)
            except OSError:
                pass
        return filler

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, small_disk / "spill", RATE)
        try:
            trial = await eng.start_trial()
            t_start = time.monotonic()
            await asyncio.sleep(1.5)
            filler = await asyncio.to_thread(fill)
            assert await wait_until(lambda: eng.storage_status() is not None, 15), (
                "no problem shown"
            )
            seen["status"] = eng.storage_status()
            await asyncio.sleep(2.0)
            seen["later"] = eng.storage_status()
            filler.unlink()
            assert await wait_until(lambda: eng.storage_status() is None, 15), "did not recover"
            await asyncio.sleep(1.0)
            seen["wall"] = time.monotonic() - t_start  # when Stop is pressed
            await eng.stop_trial()
            seen["detail"] = eng.detail
            return trial
        finally:
            await eng.close()

    trial = run_async(scenario())
    assert seen["status"]["problem"] == "the disk is full", seen["status"]
    assert seen["later"]["kept"] == "in memory"
    assert seen["later"]["buffered_s"] >= 2.0
    assert "in memory" in seen["later"]["message"]
    assert "analysed" in seen["detail"], seen["detail"]
    _assert_complete(factory, trial, seen["wall"])


def test_writes_resume_while_other_writers_keep_the_database_busy(tmp_path):
    """Five writers hammer the database with short write transactions during a trial (as
    five rooms would): the trial still loses nothing."""
    db = tmp_path / "db.sqlite"
    factory, uid, sid = engine_db(db, "Faults")
    stop = threading.Event()

    def hammer(i):
        con = sqlite3.connect(db, timeout=10, isolation_level=None)
        con.execute(f"CREATE TABLE IF NOT EXISTS noise_{i} (x BLOB)")
        while not stop.is_set():
            con.execute("BEGIN IMMEDIATE")
            con.execute(f"INSERT INTO noise_{i} VALUES (?)", (os.urandom(4096),))
            time.sleep(0.02)
            con.execute("COMMIT")
        con.close()

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, tmp_path / "spill", RATE)
        threads = [threading.Thread(target=hammer, args=(i,)) for i in range(5)]
        try:
            trial = await eng.start_trial()
            t_start = time.monotonic()
            for th in threads:
                th.start()
            await asyncio.sleep(5.0)
            stop.set()
            wall = time.monotonic() - t_start  # when Stop is pressed
            await eng.stop_trial()
            return trial, wall
        finally:
            stop.set()
            for th in threads:
                th.join(timeout=10)
            await eng.close()

    trial, wall = run_async(scenario())
    _assert_complete(factory, trial, wall)
