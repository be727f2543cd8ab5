"""Sample chunks: exact round trips, validation, the owner constraint, crash survival."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from gaitdash.storage import InvalidSamples, InvalidState, NotFound, make_engine, session_factory
from gaitdash.storage.repositories import CalibrationRepo, TrialRepo
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError

from tests.helpers.storage_samples import SENSORS, make_chunk

REPO_ROOT = Path(__file__).resolve().parents[2]  # the child imports tests.helpers


@pytest.fixture
def trial_id(uow, seeded) -> int:
    with uow() as s:
        return TrialRepo(s).create(seeded["session_id"], sensors=SENSORS, sampling_rate_hz=100).id


def test_seven_sensors_ten_chunks_round_trip_exactly(uow, factory, trial_id):
    expected_t, expected_q = [], {s: [] for s in SENSORS}
    for seq in range(10):
        t, q = make_chunk(seq)
        # hand the sensors over in a different order each time: storage order is the trial's
        q = dict(reversed(q.items())) if seq % 2 else q
        with uow() as s:
            chunk = TrialRepo(s).append_chunk(trial_id, seq, t, q)
            assert (chunk.seq, chunk.n, chunk.t_start_s, chunk.t_end_s) == (seq, 100, t[0], t[-1])
        expected_t.append(t)
        for name in SENSORS:
            expected_q[name].append(q[name])
    with factory() as s:
        repo = TrialRepo(s)
        time_s, quats = repo.load_samples(trial_id)
        assert repo.require(trial_id).n_samples == 1000 and repo.chunk_count(trial_id) == 10
    assert time_s.dtype == np.float64 and time_s.shape == (1000,)
    assert time_s.tobytes() == np.concatenate(expected_t).tobytes()
    assert list(quats) == SENSORS
    for name in SENSORS:
        assert quats[name].shape == (1000, 4) and quats[name].dtype == np.float64
        assert quats[name].flags.c_contiguous
        assert quats[name].tobytes() == np.concatenate(expected_q[name]).tobytes()


def test_chunks_load_in_seq_order_and_iterate(uow, factory, trial_id):
    with uow() as s:
        repo = TrialRepo(s)
        for seq in (0, 1, 5):  # gaps in seq are allowed (a lost chunk), order is kept
            repo.append_chunk(trial_id, seq, *make_chunk(seq))
    with factory() as s:
        seqs = [seq for seq, _t, _q in TrialRepo(s).iter_chunks(trial_id)]
        time_s, _ = TrialRepo(s).load_samples(trial_id)
    assert seqs == [0, 1, 5]
    assert np.all(np.diff(time_s) > 0)


def test_a_trial_without_samples_loads_empty_arrays(factory, trial_id):
    with factory() as s:
        time_s, quats = TrialRepo(s).load_samples(trial_id)
    assert time_s.shape == (0,) and list(quats) == SENSORS
    assert all(q.shape == (0, 4) for q in quats.values())


def test_bad_chunks_are_refused(uow, trial_id):
    t, q = make_chunk(0)
    with uow() as s:
        repo = TrialRepo(s)
        repo.append_chunk(trial_id, 0, t, q)
        t1, q1 = make_chunk(1)
        cases = [
            (0, t1, q1, "seq must increase"),  # duplicate seq
            (2, t, q1, "not after the previous chunk"),  # overlaps chunk 0
            (1, t1[::-1], q1, "strictly increasing"),
            (1, t1, {k: v for k, v in q1.items() if k != "left_foot"}, "missing left_foot"),
            (1, t1, {**q1, "head": q1["pelvis"]}, "unexpected head"),
            (1, t1, {**q1, "pelvis": q1["pelvis"][:, :3]}, r"shape \(100, 3\)"),
            (1, t1, {**q1, "pelvis": q1["pelvis"][:50]}, r"expected \(100, 4\)"),
            (1, np.array([]), {}, "non-empty"),
            (1, t1 * np.nan, q1, "non-finite"),
            (-1, t1, q1, "non-negative"),
        ]
        for seq, tt, qq, message in cases:
            with pytest.raises(InvalidSamples, match=message):
                repo.append_chunk(trial_id, seq, tt, qq)
        with pytest.raises(NotFound):
            repo.append_chunk(999, 0, t, q)
        assert repo.chunk_count(trial_id) == 1


def test_samples_cannot_be_added_once_stopped(uow, trial_id):
    with uow() as s:
        TrialRepo(s).stop(trial_id)
    with uow() as s, pytest.raises(InvalidState, match="stopped"):
        TrialRepo(s).append_chunk(trial_id, 0, *make_chunk(0))


def test_quaternions_are_stored_as_received(uow, factory, trial_id):
    t, q = make_chunk(0)
    q["pelvis"][3] = [2.0, 0.0, 0.0, 0.0]  # not unit
    q["pelvis"][4] = [np.nan] * 4  # a device glitch: the core rejects it on analysis
    q["right_foot"] = q["right_foot"].astype(np.float32)  # widened to float64 exactly
    with uow() as s:
        TrialRepo(s).append_chunk(trial_id, 0, t, q)
    with factory() as s:
        _, back = TrialRepo(s).load_samples(trial_id)
    np.testing.assert_array_equal(back["pelvis"], q["pelvis"])
    np.testing.assert_array_equal(back["right_foot"], q["right_foot"].astype(np.float64))


def test_calibration_samples_use_the_same_chunk_api(uow, factory, seeded):
    with uow() as s:
        cal = CalibrationRepo(s).create(
            seeded["session_id"],
            window_start_s=0,
            window_end_s=5,
            offsets={},
            spread_deg={},
            verdict="accepted",
        )
        for seq in range(5):
            t, q = make_chunk(seq, sensors=SENSORS[:4])
            CalibrationRepo(s).append_chunk(cal.id, seq, t, q)
        with pytest.raises(InvalidSamples, match="missing"):  # the first chunk fixed the sensors
            CalibrationRepo(s).append_chunk(cal.id, 5, *make_chunk(5, sensors=SENSORS[:3]))
    with factory() as s:
        time_s, quats = CalibrationRepo(s).load_samples(cal.id)
        assert CalibrationRepo(s).chunk_count(cal.id) == 5
    assert time_s.shape == (500,) and list(quats) == SENSORS[:4]
    expected = np.concatenate(
        [make_chunk(k, sensors=SENSORS[:4])[1]["right_foot"] for k in range(5)]
    )
    assert quats["right_foot"].tobytes() == expected.tobytes()


def _insert_chunk(conn, trial_id, calibration_id, seq=0):
    conn.execute(
        text(
            "INSERT INTO sample_chunks (trial_id, calibration_id, seq, t_start_s, t_end_s, n,"
            " sensors, time_s, quats) VALUES (:t, :c, :seq, 0, 1, 1, '[]', x'00', x'00')"
        ),
        {"t": trial_id, "c": calibration_id, "seq": seq},
    )


def test_a_chunk_belongs_to_exactly_one_trial_or_calibration(engine, uow, seeded, trial_id):
    with uow() as s:
        cal_id = (
            CalibrationRepo(s)
            .create(
                seeded["session_id"],
                window_start_s=0,
                window_end_s=5,
                offsets={},
                spread_deg={},
                verdict="accepted",
            )
            .id
        )
    for owners in ((trial_id, cal_id), (None, None)):
        with (
            pytest.raises(IntegrityError, match="ck_sample_chunks_one_owner"),
            engine.begin() as conn,
        ):
            _insert_chunk(conn, *owners)
    with engine.begin() as conn:  # either owner alone is fine, seq unique per owner
        _insert_chunk(conn, trial_id, None)
        _insert_chunk(conn, None, cal_id)  # same seq, other owner
    with pytest.raises(IntegrityError, match="UNIQUE"), engine.begin() as conn:
        _insert_chunk(conn, trial_id, None)


def test_deleting_a_trial_by_hand_deletes_its_chunks(engine, uow, trial_id):
    with uow() as s:
        TrialRepo(s).append_chunk(trial_id, 0, *make_chunk(0))
    with engine.begin() as conn:
        conn.execute(text("DELETE FROM trials WHERE id = :i"), {"i": trial_id})
        assert conn.execute(text("SELECT count(*) FROM sample_chunks")).scalar() == 0


CHILD = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, sys.argv[4])
    from gaitdash.storage import make_engine, session_factory, unit_of_work
    from gaitdash.storage.repositories import TrialRepo
    from tests.helpers.storage_samples import make_chunk

    url, trial_id, n_committed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    factory = session_factory(make_engine(url))
    for seq in range(n_committed):  # the acquisition writer: one chunk per second, committed
        with unit_of_work(factory) as s:
            TrialRepo(s).append_chunk(trial_id, seq, *make_chunk(seq))
    s = factory()  # one more chunk flushed into an open transaction, never committed
    TrialRepo(s).append_chunk(trial_id, n_committed, *make_chunk(n_committed))
    s.flush()
    print("flushed", flush=True)
    os.kill(os.getpid(), signal.SIGKILL)  # no close, no dispose, no atexit
""")


def test_committed_chunks_survive_a_killed_process_and_the_trial_becomes_interrupted(
    db_path, db_url, uow, factory, trial_id
):
    out = subprocess.run(
        [sys.executable, "-c", CHILD, db_url, str(trial_id), "6", str(REPO_ROOT)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == -9, out.stderr
    assert out.stdout.strip() == "flushed"
    assert Path(str(db_path) + "-wal").exists()  # the data is in the WAL, not yet checkpointed

    # "the server starts again": a fresh engine on the same file
    engine = make_engine(db_url)
    fresh = session_factory(engine)
    try:
        with fresh() as s:
            repo = TrialRepo(s)
            trial = repo.require(trial_id)
            assert trial.state == "recording" and trial.n_samples == 600
            assert repo.chunk_count(trial_id) == 6  # the uncommitted 7th chunk is gone
            time_s, quats = repo.load_samples(trial_id)
        expected = [make_chunk(k) for k in range(6)]
        assert time_s.tobytes() == np.concatenate([t for t, _ in expected]).tobytes()
        assert (
            quats["left_foot"].tobytes()
            == np.concatenate([q["left_foot"] for _, q in expected]).tobytes()
        )

        with fresh.begin() as s:
            assert TrialRepo(s).mark_interrupted_on_startup() == [trial_id]
        with fresh.begin() as s:
            assert TrialRepo(s).mark_interrupted_on_startup() == []  # only once
            trial = TrialRepo(s).require(trial_id)
            assert trial.state == "interrupted" and trial.stopped_at is None
            assert TrialRepo(s).load_samples(trial_id)[0].shape == (600,)  # samples kept
            with pytest.raises(InvalidState):
                TrialRepo(s).append_chunk(trial_id, 6, *make_chunk(6))
    finally:
        engine.dispose()


def test_mark_interrupted_leaves_stopped_trials_alone(uow, seeded, trial_id):
    with uow() as s:
        repo = TrialRepo(s)
        done = repo.create(seeded["session_id"], sensors=["pelvis"], sampling_rate_hz=100)
        repo.stop(done.id)
    with uow() as s:
        assert TrialRepo(s).mark_interrupted_on_startup() == [trial_id]
        assert TrialRepo(s).require(done.id).state == "stopped"
        assert TrialRepo(s).require(trial_id).state == "interrupted"


def _raw(seq: int, sensors, scale: float, n: int = 100) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1000 + seq)
    return {s: scale * rng.standard_normal((n, 3)) for s in sensors}


def test_gyro_and_acc_round_trip_as_float32_with_nan_where_missing(uow, factory, trial_id):
    feet = ["right_foot", "left_foot"]
    sent_g, sent_a = [], []
    with uow() as s:
        repo = TrialRepo(s)
        for seq in range(3):
            t, q = make_chunk(seq)
            # chunk 1 has no raw signals at all (stored NULL); the others only the feet's
            g = None if seq == 1 else _raw(seq, feet, 3.0)
            a = None if seq == 1 else _raw(seq + 50, feet, 9.81)
            chunk = repo.append_chunk(trial_id, seq, t, q, gyro=g, acc=a)
            assert (chunk.gyro is None) == (seq == 1) and (chunk.acc is None) == (seq == 1)
            sent_g.append(g)
            sent_a.append(a)
    with factory() as s:
        samples = TrialRepo(s).load_samples(trial_id)
    time_s, quats = samples  # still unpacks as the pair
    assert time_s.shape == (300,) and list(quats) == SENSORS
    assert sorted(samples.gyro) == sorted(feet) and sorted(samples.acc) == sorted(feet)
    for name in feet:
        for got, sent in ((samples.gyro[name], sent_g), (samples.acc[name], sent_a)):
            assert got.shape == (300, 3) and got.dtype == np.float64
            assert np.isnan(got[100:200]).all()  # the chunk without raw signals
            want = np.concatenate([sent[0][name], sent[2][name]]).astype(np.float32)
            assert np.array_equal(np.concatenate([got[:100], got[200:]]), want)


def test_raw_signals_of_the_wrong_shape_or_sensor_are_refused(uow, trial_id):
    t, q = make_chunk(0)
    with uow() as s:
        repo = TrialRepo(s)
        with pytest.raises(InvalidSamples, match=r"gyro \(rad/s\) of right_foot.*\(100, 3\)"):
            repo.append_chunk(trial_id, 0, t, q, gyro={"right_foot": np.zeros((100, 4))})
        with pytest.raises(InvalidSamples, match="unknown sensors: nose"):
            repo.append_chunk(trial_id, 0, t, q, acc={"nose": np.zeros((100, 3))})


def test_calibration_chunks_keep_raw_signals(uow, factory, seeded):
    t, q = make_chunk(0)
    acc = _raw(0, ["pelvis"], 9.81)
    with uow() as s:
        cal = CalibrationRepo(s).create(
            seeded["session_id"],
            window_start_s=0,
            window_end_s=1,
            offsets={},
            spread_deg={},
            verdict="accepted",
        )
        CalibrationRepo(s).append_chunk(cal.id, 0, t, q, acc=acc)
        cal_id = cal.id
    with factory() as s:
        back = CalibrationRepo(s).load_samples(cal_id)
    assert back.gyro == {} and list(back.acc) == ["pelvis"]
    assert np.array_equal(back.acc["pelvis"], acc["pelvis"].astype(np.float32))
