"""Trial analysis and export: the stored samples -> a Recording -> the core's analysis.

A trial is always analysed together with the calibration it was recorded under: the
calibration window's samples come first, then the trial's, with time 0 at the walk's first
sample (the calibration's times are negative: it may have been recorded any time before).
The samples before the walk only calibrate; the walk is analysed alone, so nothing depends
on how long after its calibration it started. The ``recording.csv`` export has exactly this
shape (with a ``# walk_start_s: 0`` comment), so ``gaitdash analyze`` on it reproduces the
stored analysis; ``session_time_s`` keeps each sample's time on the session's clock.
"""

from __future__ import annotations

import io

import numpy as np

from .. import __version__
from ..core.analysis import AnalysisSettings, GaitAnalysis, analyze
from ..core.cycles import mean_sd
from ..core.recording import Recording
from ..core.segments import SENSORS
from .errors import Conflict


def combined_recording(
    cal_samples, trial_samples, sensors
) -> tuple[Recording, tuple[float, float]]:
    """Calibration + trial samples as one Recording, t = 0 at the walk's first sample.

    The recording says where its walk starts (``metadata["walk_start_s"]`` = 0, which the
    analysis honours) and carries each sample's session time as the extra column
    ``session_time_s``. Rows where any sensor is missing (NaN: a sensor dropped out) are
    left out, which the analysis sees as a pause. The samples' raw signals (``.gyro``
    rad/s, ``.acc`` m/s², when stored: :class:`~gaitdash.storage.repositories.Samples`)
    become the recording's gyroscope and accelerometer columns: a sensor's signal that
    covers at least :data:`RAW_MIN_COVERAGE` of the rows is kept, and its few missing rows
    are left out like a dropout; one that covers less is left out. Returns the recording
    and the calibration window (s from the recording's first sample).
    """
    (tc, qc), (tt, qt) = cal_samples, trial_samples
    if tc.size == 0:
        raise Conflict("the trial has no calibration samples to analyse it with")
    if tt.size == 0:
        raise Conflict("the walk has no samples: nothing was recorded after the calibration")
    t0 = float(tt[0])
    session_t = np.concatenate([tc, tt]).astype(float)
    t = session_t - t0
    quats = {s: np.concatenate([qc[s], qt[s]]) for s in sensors}
    ok = np.all([np.isfinite(q).all(axis=1) for q in quats.values()], axis=0)
    ok &= np.concatenate([[True], np.diff(t) > 0])
    raw: dict[str, dict[str, np.ndarray]] = {}
    for kind in ("gyro", "acc"):
        parts = (getattr(cal_samples, kind, {}), getattr(trial_samples, kind, {}))
        raw[kind] = {}
        for s in sensors:
            if not any(s in p for p in parts):
                continue
            v = np.concatenate(
                [
                    p.get(s, np.full((n, 3), np.nan))
                    for p, n in zip(parts, (tc.size, tt.size), strict=True)
                ]
            )
            finite = np.isfinite(v).all(axis=1)
            if ok.any() and finite[ok].mean() >= RAW_MIN_COVERAGE:
                raw[kind][s] = v
                ok &= finite
    order = [s for s in SENSORS if s in quats]
    rec = Recording(
        t[ok],
        {s: quats[s][ok] for s in order},
        extra={SESSION_TIME: session_t[ok]},
        metadata={"source": f"gaitdash {__version__}", "walk_start_s": "0"},
        gyro={s: v[ok] for s, v in raw["gyro"].items()},
        acc={s: v[ok] for s, v in raw["acc"].items()},
    )
    return rec, (0.0, float(tc[-1] - tc[0]))


#: the extra column of a stored trial's recording: each sample's time on the session clock
SESSION_TIME = "session_time_s"


def walk_session_offset_s(rec: Recording) -> float:
    """Session time (s) of the walk's time 0 in a :func:`combined_recording` (0 without
    the session column, e.g. a file analysed on its own clock): the one answer to where an
    analysis of stored samples counts from. Read at the walk's first kept sample (time 0
    when it was kept), where the difference is exact: the walk's start on the analysis's
    clock comes out exactly 0."""
    st = rec.extra.get(SESSION_TIME)
    if st is None or not np.asarray(st).size:
        return 0.0
    t = np.asarray(rec.time_s, float)
    i = min(int(np.searchsorted(t, 0.0)), t.size - 1)
    return float(np.asarray(st, float)[i] - t[i])


#: ``settings["time_origin"]`` of a stored analysis whose time 0 is the walk's first sample
WALK_START = "walk start"


def stored_time_origin_s(settings: dict | None, calibration_start_s: float) -> float:
    """Session time (s) of a stored analysis's time 0, as its settings say: the walk's
    first sample (``walk_start_session_s``) when ``time_origin`` is :data:`WALK_START`
    (every analysis stored since the walk has its own clock); else the calibration's first
    sample, ``calibration_start_s`` (session s): an analysis stored by an older version has
    no ``time_origin`` and counted from there."""
    s = settings if isinstance(settings, dict) else {}
    if s.get("time_origin") == WALK_START:
        return float(s["walk_start_session_s"])
    return float(calibration_start_s)


#: a sensor's gyroscope or accelerometer is used when it has values on this share of the rows
RAW_MIN_COVERAGE = 0.9


def analyze_stored(
    rec: Recording, window: tuple[float, float], sensor_map: dict[str, str] | None = None
) -> GaitAnalysis:
    """:func:`gaitdash.core.analysis.analyze` of a stored trial (calibration window in s from
    the start of ``rec``; one spelling, ``analyze``, throughout). ``sensor_map`` is a swap
    correction ({label: recorded sensor}) applied on read to the calibration and trial
    samples alike (see ``stored_sensor_map``)."""
    return analyze(
        rec, AnalysisSettings(calibration_window_s=window, sensor_map=dict(sensor_map or {}))
    )


def stored_sensor_map(analysis_row) -> dict[str, str]:
    """The swap correction an analysis row was computed with (``settings["sensor_map"]``);
    empty for none, or for an analysis stored before swaps could be corrected.

    The stored samples are never rewritten: a swap is this mapping, applied whenever the
    trial is analysed or exported, and "swap and recompute" stores a new analysis with a new
    mapping (earlier analyses are kept, so every state stays recoverable and audited)."""
    settings = getattr(analysis_row, "settings", None) or {}
    m = settings.get("sensor_map") if isinstance(settings, dict) else None
    return {str(k): str(v) for k, v in m.items()} if isinstance(m, dict) else {}


def curve_json(values) -> list[float | None]:
    """A curve as stored and served: degrees to 4 decimals, None where not finite."""
    return [None if not np.isfinite(v) else round(float(v), 4) for v in np.asarray(values, float)]


def curves_payload(result: GaitAnalysis) -> dict:
    """Mean and SD curves (101 points) per side and angle, JSON-ready."""
    out: dict = {}
    for side, r in result.sides.items():
        out[side] = {}
        for col, curves in r.curves.items():
            m, s = mean_sd(curves)
            out[side][col[len(side) + 1 :]] = {
                "mean": curve_json(m),
                "sd": curve_json(s),
                "cycles": int(curves.shape[0]),
            }
        out[side]["_toe_off_percent"] = (
            None
            if not r.spatiotemporal["stance_percent"].size
            else round(float(np.mean(r.spatiotemporal["stance_percent"])), 3)
        )
    return out


def recording_csv_bytes(rec: Recording, comments: dict) -> bytes:
    """The recording in the contract format (what ``gaitdash analyze`` reads)."""
    from ..formats.recording_csv import write_recording

    buf = io.BytesIO()
    write_recording(buf, rec, comments=comments)
    return buf.getvalue()


def read_uploaded_recording(data: bytes, max_inflated_bytes: int | None = None) -> Recording:
    """Parse an uploaded recording CSV (bytes) with the file reader's checks; messages call
    it ``upload.csv``. A ``.gz`` upload is inflated a megabyte at a time and refused
    (:class:`PayloadTooLarge`, 413) once it passes ``max_inflated_bytes``."""
    from ..formats.recording_csv import RecordingTooLarge, read_recording
    from .errors import PayloadTooLarge

    try:
        return read_recording(
            io.BytesIO(data), name="upload.csv", max_inflated_bytes=max_inflated_bytes
        )
    except RecordingTooLarge as exc:
        raise PayloadTooLarge(str(exc)) from None


#: the server fell this far (s) behind the sensors while recording: the computer was busy
HOST_LAG_BUSY_S = 1.0


def recording_completeness(
    trial_samples,
    sampling_rate_hz: float,
    host_dropped_samples: int | None = None,
    host_lag_max_s: float | None = None,
) -> str | None:
    """One sentence on the walk's missing samples for the analysis's warnings, None when
    none is missing: how much of the walk (s, rows) had a sensor missing, which sensors,
    and whether the computer is the likely cause (samples it dropped, all sensors missing
    at the same moments, or the server more than :data:`HOST_LAG_BUSY_S` behind) or a
    sensor (its battery, strap or radio)."""
    t, q = trial_samples[0], trial_samples[1]
    dropped = int(host_dropped_samples or 0)
    if not q or np.size(t) == 0:
        return None
    missing = {s: ~np.isfinite(np.asarray(v, float)).all(axis=1) for s, v in q.items()}
    any_missing = np.any(list(missing.values()), axis=0)
    n = int(any_missing.sum())
    if n == 0 and dropped == 0:
        return None
    per_s = 1.0 / float(sampling_rate_hz)
    parts = []
    if n:
        who = ", ".join(f"{s} {m.sum() * per_s:.1f} s" for s, m in missing.items() if m.any())
        parts.append(
            f"{n * per_s:.1f} s of the walk ({n} of {np.size(t)} samples) had a sensor "
            f"missing ({who}) and {'was' if n == 1 else 'were'} left out of the analysis"
        )
    all_at_once = bool(n) and bool(np.all(list(missing.values()), axis=0)[any_missing].all())
    lag = float(host_lag_max_s or 0.0)
    busy_gaps = bool(n) and (all_at_once or lag >= HOST_LAG_BUSY_S)
    if dropped:
        parts.append(
            f"the computer was too busy to keep up with the sensors and dropped "
            f"{dropped * per_s / max(1, len(q)):.1f} s of samples"
        )
    elif busy_gaps:
        parts.append(
            "the gaps fall on every sensor at once"
            if all_at_once
            else f"the computer fell up to {lag:.1f} s behind the sensors"
        )
        parts.append("the computer was the likely cause, not a sensor")
    elif n:
        parts.append("check that sensor's battery, strap and distance to the receiver")
    text = "; ".join(parts)
    advice = (
        ": close other programs and record the walk again if it matters"
        if dropped or busy_gaps
        else ""
    )
    return text[0].upper() + text[1:] + advice + "."
