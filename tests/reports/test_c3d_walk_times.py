"""The C3D's frames and events on one clock, and the CSV exports counted from
the walk's start. Read back with ezc3d (an independent C++ reader) and checked against the
analysis's own heel strikes and toe offs and against the simulator's true ones.

Before this, the writer counted frames by sample (0-38 s) while the events kept the
analysis's times (50-83 s): every event after the last frame."""

from __future__ import annotations

import datetime as dt
import io
import zipfile
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.analysis import AnalysisSettings, analyze
from gaitdash.core.recording import Recording
from gaitdash.formats.c3dfile import trial_c3d
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services.reports.stored_exports import (
    trial_export_c3d,
    trial_export_zip,
    walk_time_columns,
)
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import TrialRepo
from gaitdash.testing.reportdata import build, new_session, sample_rows, store_calibration

ezc3d = pytest.importorskip("ezc3d")

WALK_S = 20.0
#: rows of the walk left out (a sensor dropout of 0.3 s), seconds after the walk's start
DROPOUT = (6.0, 6.3)


def _ezc3d_read(data: bytes, tmp_path: Path):
    """(rate, first frame, last frame, {label: (3, n) with NaN for invalid}, events as
    (context, label, seconds from the first frame))."""
    f = tmp_path / "walk.c3d"
    f.write_bytes(data)
    c = ezc3d.c3d(str(f))
    rate = float(c["header"]["points"]["frame_rate"])
    first = int(c["header"]["points"]["first_frame"])
    last = int(c["header"]["points"]["last_frame"])
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    pts = np.array(c["data"]["points"][:3], float)  # (3, points, frames)
    res = np.array(c["data"]["meta_points"]["residuals"], float)[0]  # (points, frames)
    pts[:, res < 0] = np.nan
    ev = c["parameters"]["EVENT"]
    times = np.asarray(ev["TIMES"]["value"], float).reshape(2, -1)
    events = [
        (ctx.strip(), lab.strip(), float(m * 60 + s))
        for ctx, lab, m, s in zip(
            ev["CONTEXTS"]["value"], ev["LABELS"]["value"], times[0], times[1], strict=True
        )
    ]
    return rate, first, last, {lab: pts[:, j, :] for j, lab in enumerate(labels)}, events


def _check_events(events, rate, n_frames, want: dict[tuple[str, str], np.ndarray]):
    """Every event inside the frames, and each of ``want`` (times from frame 1) within one
    frame of one written event (and as many of each kind)."""
    last_s = (n_frames - 1) / rate
    assert events and all(0.0 <= x <= last_s for _, _, x in events), (
        f"events outside 0..{last_s:.2f} s: {[x for _, _, x in events if not 0 <= x <= last_s][:5]}"
    )
    for (ctx, lab), times in want.items():
        got = np.sort([x for c, la, x in events if c == ctx and la == lab])
        assert got.size == times.size > 3, (ctx, lab, got.size, times.size)
        np.testing.assert_allclose(got, np.sort(times), atol=1.0 / rate)


# --- the writer: a real analysis of a walk 70 s after its calibration, with a dropout ----


def test_c3d_of_a_walk_long_after_its_calibration(tmp_path):
    """Calibration at 0-5 s, the walk 70 s later (75-95 s on the recording's clock), 0.3 s
    of it lost: frame 1 is the walk's first sample, one frame per 10 ms, the lost frames
    invalid, and every Foot Strike / Foot Off at the analysis's own time (and within 40 ms
    of the simulator's true one)."""
    walk = simulate_walk(duration_s=5.0 + WALK_S, seed=3)
    rec = walk.recording()
    t = rec.time_s
    gap = 70.0
    shift = np.where(t > 5.0, gap, 0.0)
    lost = (t > 5.0 + DROPOUT[0]) & (t < 5.0 + DROPOUT[1])
    keep = ~lost
    moved = Recording(
        t[keep] + shift[keep],
        {k: v[keep] for k, v in rec.quaternions.items()},
        dict(rec.metadata),
        gyro={k: v[keep] for k, v in rec.gyro.items()},
        acc={k: v[keep] for k, v in rec.acc.items()},
    )
    # the swap check looks for walking in the 60 s after the calibration (a step of its own, not
    # this test's concern): the rest of the analysis as the server runs it
    result = analyze(moved, AnalysisSettings(swaps=None))
    walk_start = float(moved.time_s[moved.time_s > 5.0 + gap][0])
    data = trial_c3d(result.time_s, result.angles, result.sides, start_s=walk_start)
    rate, first, last, points, events = _ezc3d_read(data, tmp_path)
    n_frames = last - first + 1
    assert rate == pytest.approx(100.0, rel=1e-6)
    assert first == 0  # ezc3d counts frames from 0: the header's frame 1
    # the frames cover the walk from its first to its last sample, no more
    assert n_frames == round((result.time_s[-1] - walk_start) * rate) + 1
    # the dropout: invalid frames, exactly there; the frames either side valid
    knee = points["RKneeAngles"][0]
    bad = np.flatnonzero(~np.isfinite(knee))
    assert bad.size == round((DROPOUT[1] - DROPOUT[0]) * rate) - 1, bad
    assert bad[0] / rate == pytest.approx(DROPOUT[0], abs=0.015)
    # the angle at a frame is the analysis's angle at that sample (Plug-in Gait X = flexion)
    i = np.flatnonzero(result.time_s >= walk_start + 10.0)[0]
    frame = round((result.time_s[i] - walk_start) * rate)
    assert knee[frame] == pytest.approx(result.angles["right_knee_flexion"][i], abs=1e-4)
    want = {}
    truth = {}
    for side, r in result.sides.items():
        for name, label, times in (
            ("heel_strike", "Foot Strike", r.events.heel_strike_s),
            ("toe_off", "Foot Off", r.events.toe_off_s),
        ):
            want[(side.capitalize(), label)] = np.asarray(times) - walk_start
            truth[(side.capitalize(), label)] = walk.events[side][name] - 5.0
    _check_events(events, rate, n_frames, want)
    # against the truth: each analysed heel strike near a true one (same clock)
    for key, times in want.items():
        true = truth[key]
        near = np.min(np.abs(times[:, None] - true[None, :]), axis=1)
        assert np.median(near) < 0.04, (key, near)


# --- the exports of a stored trial -----------------------------------------------------


def _stored_walk(tmp_path, gap_s: float):
    """A stored trial whose walk's samples start ``gap_s`` after its calibration ends (old
    timestamps, as if recorded then), with a 0.3 s dropout. Returns (Built, trial id,
    simulated walk)."""
    b = build(tmp_path, sessions=0)
    sid = new_session(b, started_at=dt.datetime(2026, 3, 10, 9, 30, tzinfo=dt.UTC))
    walk = simulate_walk(duration_s=5.0 + WALK_S, seed=3)
    rec = walk.recording()
    t = rec.time_s
    with unit_of_work(b.factory) as s:
        cal = store_calibration(s, sid, rec)
        tr = TrialRepo(s).create(
            sid, sensors=list(rec.sensors), sampling_rate_hz=100.0, calibration_id=cal
        )
        for seq, c in enumerate(np.arange(5.0, 5.0 + WALK_S, 1.0)):
            m = (t > c) & (t <= c + 1.0)
            m &= ~((t > 5.0 + DROPOUT[0]) & (t < 5.0 + DROPOUT[1]))
            TrialRepo(s).append_chunk(tr.id, seq, t[m] + gap_s, *sample_rows(rec, m))
        TrialRepo(s).stop(tr.id)
        tid = tr.id
    return b, tid, walk


def _csv(z: zipfile.ZipFile, name: str):
    lines = z.read(name).decode().splitlines()
    meta = dict(x[2:].split(": ", 1) for x in lines if x.startswith("# "))
    body = [x.split(",") for x in lines if not x.startswith("#")]
    return meta, body[0], body[1:]


@pytest.mark.parametrize("gap_s", [30.0, 70.0, 300.0])
def test_stored_walk_exports_count_from_the_walk(tmp_path, gap_s):
    """A stored walk 30 s, 70 s and 5 min after its calibration: the C3D (API route's builder
    and the zip's copy) has every event inside its frames, at the events.csv times, which
    count from the walk's first sample; session_time_s keeps the stored clock."""
    b, tid, walk = _stored_walk(tmp_path, gap_s)
    c3d_bytes = trial_export_c3d(b.read_factory, tid).data
    z = zipfile.ZipFile(io.BytesIO(trial_export_zip(b.read_factory, tid).data))
    assert z.read("trial.c3d") == c3d_bytes
    rate, first, last, _, events = _ezc3d_read(c3d_bytes, tmp_path)
    n_frames = last - first + 1
    # the walk's 20 s (less one sample interval), not the calibration and the gap
    assert (n_frames - 1) / rate == pytest.approx(WALK_S - 0.01, abs=0.02)
    meta, head, rows = _csv(z, "events.csv")
    assert head == ["side", "event", "time_s", "session_time_s"]
    assert "walk's first sample" in meta["time_origin"]
    assert float(meta["walk_start_session_s"]) == pytest.approx(5.01 + gap_s)
    names = {"heel_strike": "Foot Strike", "toe_off": "Foot Off"}
    want: dict[tuple[str, str], list[float]] = {}
    for side, ev, ts, sess in rows:
        # the session clock is the stored one: the walk's time + its start on that clock
        assert float(sess) == pytest.approx(float(ts) + 5.01 + gap_s, abs=2e-6)
        want.setdefault((side.capitalize(), names[ev]), []).append(float(ts))
    _check_events(events, rate, n_frames, {k: np.array(v) for k, v in want.items()})
    # events.csv's heel strikes are the simulator's true ones (walk time = simulated - 5 s)
    hs = np.array(want[("Right", "Foot Strike")])
    true = walk.events["right"]["heel_strike"] - 5.0
    assert np.median(np.min(np.abs(hs[:, None] - true[None, :]), axis=1)) < 0.04
    # angles.csv: the walk's angles (the analysis is of the walk alone), time 0 at its first
    # sample, the session clock beside it
    _, head, rows = _csv(z, "angles.csv")
    assert head[:2] == ["time_s", "session_time_s"]
    t = np.array([float(r[0]) for r in rows])
    ts = np.array([float(r[1]) for r in rows])
    assert t[0] == pytest.approx(0.0, abs=1e-9)
    assert t[-1] == pytest.approx(WALK_S - 0.01, abs=0.02)
    np.testing.assert_allclose(ts - t, 5.01 + gap_s, atol=2e-6)
    # cycles.csv: the same clock as events.csv
    _, head, rows = _csv(z, "cycles.csv")
    i0, i1 = head.index("start_s"), head.index("session_start_s")
    starts = {round(float(r[i0]), 4) for r in rows}
    assert starts <= {round(x, 4) for x in hs} | {
        round(x, 4) for x in want[("Left", "Foot Strike")]
    }
    assert all(float(r[i1]) - float(r[i0]) == pytest.approx(5.01 + gap_s) for r in rows)
    assert "walk's first sample" in z.read("README.txt").decode()


def test_walk_time_columns_whatever_the_analysis_counts_from():
    """The same two columns whether the analysis counts from the calibration's first sample
    (today: origin 2.0 on the session clock, walk at 80 s = 78 s on the analysis's clock) or
    already from the walk's start (walk start 0, origin 80)."""
    session = np.array([80.0, 80.01, 95.5])
    today = walk_time_columns(session - 2.0, 78.0, 2.0)
    later = walk_time_columns(session - 80.0, 0.0, 80.0)
    for cols in (today, later):
        np.testing.assert_allclose(cols["time_s"], [0.0, 0.01, 15.5], atol=1e-12)
        np.testing.assert_allclose(cols["session_time_s"], session, atol=1e-12)


def test_the_exports_and_the_stored_analyses_say_their_clock(tmp_path):
    """The analysis of stored samples counts from the walk's first sample (not the
    calibration's): the exports take that clock from the recording
    (``walk_session_offset_s``, exact), and a stored analysis's settings say it
    (``stored_time_origin_s``); one stored by an older version, without ``time_origin``,
    counted from the calibration's first sample. The walk starts at 0 and the session
    clock is the stored one either way."""
    from gaitdash.services.reports.stored_exports import _load_trial
    from gaitdash.services.store import SessionStore
    from gaitdash.services.stored_analysis import (
        WALK_START,
        stored_time_origin_s,
        walk_session_offset_s,
    )

    b, tid, _ = _stored_walk(tmp_path, 30.0)
    st = _load_trial(b.read_factory, tid)
    rec, window, result = st.analysed()
    tc0, tt0 = float(st.cal_samples[0][0]), float(st.trial_samples[0][0])
    assert tt0 == pytest.approx(35.01)
    now = np.asarray(result.time_s)
    assert now[0] == pytest.approx(0.0, abs=1e-9)
    assert walk_session_offset_s(rec) == tt0
    assert st.clock(rec) == (0.0, tt0)

    SessionStore(b.factory).analyse_trial(tid)  # stored as the server stores it
    settings = _settings(b, tid)
    assert settings["time_origin"] == WALK_START
    assert stored_time_origin_s(settings, tc0) == pytest.approx(tt0, abs=1e-6)
    older = {"calibration_window_s": list(window)}  # stored before the walk had its clock
    assert stored_time_origin_s(older, tc0) == tc0
    before = now + (tt0 - tc0)  # the same samples on the calibration's clock
    for t, kept in ((now, settings), (before, older)):
        origin = stored_time_origin_s(kept, tc0)
        cols = walk_time_columns(t, tt0 - origin, origin)
        assert cols["time_s"][0] == pytest.approx(0.0, abs=1e-6)
        assert cols["session_time_s"][0] == pytest.approx(tt0)


def _settings(b, tid: int) -> dict:
    """The settings of the trial's latest stored analysis."""
    from gaitdash.storage.repositories import AnalysisRepo

    with unit_of_work(b.read_factory) as s:
        return dict(AnalysisRepo(s).latest_for_trial(tid).settings)
