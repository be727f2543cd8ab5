"""The trial export (zip): the analysis recomputed from the stored samples
(``services.stored_analysis``) as CSV tables (seconds, degrees, % of the cycle), an OpenSim
``.mot`` of the angles, an OpenSim quaternion ``.sto`` of the orientations and a README.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TYPE_CHECKING

import numpy as np

from ... import __version__
from ...core.catalogue import Parameter, in_group, parameter
from ...core.summary import AnalysisSummary
from ...storage.db import unit_of_work
from ...storage.repositories import (
    AnalysisRepo,
    CalibrationRepo,
    PatientRepo,
    Samples,
    SessionRepo,
    TrialRepo,
)
from ..errors import Conflict, NotFound
from .layout import utc_text

if TYPE_CHECKING:
    from ...core.analysis import GaitAnalysis
    from ...core.recording import Recording

__all__ = [
    "CYCLE_COLUMNS",
    "SUMMARY_ROWS",
    "TIME_ORIGIN",
    "Export",
    "session_export_c3d",
    "trial_export_c3d",
    "trial_export_recording_csv",
    "trial_export_zip",
]

_CYCLE_LEAD = ("stride_time_s", "stance_percent", "swing_percent", "step_time_s")
#: the per-cycle columns of ``cycles.csv`` after its cycle columns (``export_column``,
#: ``csv_decimals``): stride time, stance, swing, step time, Table 6 (the file's order),
#: then any other spatio-temporal parameter of the catalogue that has an export column
CYCLE_COLUMNS: tuple[Parameter, ...] = (
    *map(parameter, _CYCLE_LEAD),
    *in_group("table6"),
    *(p for p in in_group("spatiotemporal") if p.export_column and p.id not in _CYCLE_LEAD),
)
#: the rows of ``parameters_summary.csv`` per side (named by id, catalogue order)
SUMMARY_ROWS: tuple[Parameter, ...] = (*in_group("spatiotemporal"), *in_group("table6"))


#: the exports' time origin, in words (the CSVs' ``time_origin`` and the README)
TIME_ORIGIN = (
    "time_s: seconds from the walk's first sample (time 0 = the walk's start); "
    "session_time_s: the same instant on the session's clock, as stored"
)


def walk_time_columns(
    time_s: np.ndarray, walk_start_s: float, origin_s: float = 0.0
) -> dict[str, np.ndarray]:
    """The two time columns of an export: ``time_s`` counted from the walk's start and
    ``session_time_s`` on the session's clock (the stored sample times).

    ``time_s`` are the analysis's times, ``walk_start_s`` the walk's first sample on the
    same clock, ``origin_s`` the session-clock time of the analysis's time 0 (for an
    analysis of stored samples, which counts from the walk's start, ``walk_start_s`` is 0
    and ``origin_s`` the walk's start on the session clock:
    :meth:`_StoredTrial.clock`). Samples before the walk (the calibration) get negative
    times."""
    t = np.asarray(time_s, float)
    return {"time_s": t - walk_start_s, "session_time_s": t + origin_s}


@dataclass
class Export:
    filename: str
    data: bytes
    files: list[str]


@dataclass(frozen=True)
class _StoredTrial:
    """What a trial's exports read from the database (one unit of work): its samples with
    the calibration's, the latest stored analysis's summary and swap correction, and the
    ``trial.csv`` key/value fields."""

    sensors: tuple[str, ...]
    cal_samples: Samples
    trial_samples: Samples
    #: a clinician's swap correction ({label: recorded sensor}), empty for none
    sensor_map: dict[str, str]
    #: the latest stored analysis's summary (what the API and the PDF show), None if none
    stored_summary: dict | None
    #: the ``trial.csv`` fields: identifier, ids, session date (UTC), state, notes
    info: dict[str, object]
    identifier: str | None
    patient_id: int
    session_id: int
    started_at: datetime | None

    @property
    def patient_label(self) -> str:
        """The patient's part of a file name: the identifier, else ``patient-<id>``."""
        return self.identifier or f"patient-{self.patient_id}"

    @property
    def walk_start_s(self) -> float:
        """The walk's start on the stored clock (the session's): its first stored sample
        (the calibration's end for a trial without samples)."""
        tt, tc = self.trial_samples[0], self.cal_samples[0]
        return float(tt[0]) if tt.size else float(tc[-1]) if tc.size else 0.0

    def clock(self, rec: Recording) -> tuple[float, float]:
        """The clock of an analysis of ``rec`` (from :meth:`analysed`), in s: (the walk's
        start on the analysis's clock, the session time of the analysis's time 0), told by
        ``services.stored_analysis.walk_session_offset_s``."""
        from ..stored_analysis import walk_session_offset_s

        origin = walk_session_offset_s(rec)
        return self.walk_start_s - origin, origin

    def analysed(self) -> tuple[Recording, tuple[float, float], GaitAnalysis]:
        """The recording (calibration then trial, t = 0 at the walk's first sample), the
        calibration window (s from the recording's first sample) and the analysis
        recomputed with the swap correction."""
        from ..stored_analysis import analyze_stored, combined_recording

        rec, window = combined_recording(self.cal_samples, self.trial_samples, self.sensors)
        return rec, window, analyze_stored(rec, window, self.sensor_map)


def _load_trial(read_factory, trial_id: int) -> _StoredTrial:
    """A trial's stored data for its exports; NotFound for a missing trial or one without
    a calibration."""
    from ..stored_analysis import stored_sensor_map

    with unit_of_work(read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        sess = SessionRepo(s).require(trial.session_id)
        pat = PatientRepo(s).require(sess.patient_id)
        if trial.calibration_id is None:
            raise NotFound("this trial has no calibration to export with it")
        stored = AnalysisRepo(s).latest_for_trial(trial_id)
        return _StoredTrial(
            sensors=tuple(trial.sensors),
            cal_samples=CalibrationRepo(s).load_samples(trial.calibration_id),
            trial_samples=TrialRepo(s).load_samples(trial_id),
            sensor_map=stored_sensor_map(stored),
            stored_summary=dict(stored.summary) if stored else None,
            info={
                "patient_identifier": pat.identifier or "",
                "patient_id": pat.id,
                "session_id": sess.id,
                "session_date": utc_text(sess.started_at),
                "trial_id": trial.id,
                "calibration_id": trial.calibration_id,
                "trial_state": trial.state,
                "trial_notes": trial.notes or "",
                "session_notes": sess.notes or "",
            },
            identifier=pat.identifier,
            patient_id=pat.id,
            session_id=sess.id,
            started_at=sess.started_at,
        )


def trial_export_zip(read_factory, trial_id: int, now: datetime | None = None) -> Export:
    """The trial's export zip: angles, events, cycles, curves, parameter summary (CSV),
    ``angles.mot``, ``orientations.sto`` and a README. Recomputed from the stored samples."""
    from ...formats.exports import csv_bytes, mot_bytes, safe_filename, zip_bytes
    from ...formats.opensim import write_opensim_sto
    from ..stored_analysis import curves_payload

    now = (now or datetime.now(UTC)).astimezone(UTC)
    st = _load_trial(read_factory, trial_id)
    info = st.info
    rec, window, result = st.analysed()
    w0, origin = st.clock(rec)

    def times(x) -> dict[str, np.ndarray]:
        return walk_time_columns(x, w0, origin)

    summary = (
        AnalysisSummary.from_dict(st.stored_summary) if st.stored_summary else result.summary()
    )
    meta = {
        "patient_identifier": info["patient_identifier"],
        "patient_id": st.patient_id,
        "session_id": st.session_id,
        "trial_id": trial_id,
        "session_date": info["session_date"],
        "calibration_window_s": f"{window[0] - w0:.3f}:{window[1] - w0:.3f}",
        "walk_start_session_s": f"{st.walk_start_s:.6f}",
        "time_origin": TIME_ORIGIN,
        "angle_convention": "flexion, dorsiflexion, abduction, eversion, internal rotation "
        "positive; left frontal/transverse negated to match the right",
        "exported_at": now.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "software": f"gaitdash {__version__}",
    }
    files: dict[str, bytes] = {}
    files["trial.csv"] = csv_bytes(
        meta, {"field": list(info), "value": [str(v) for v in info.values()]}, user_text=("value",)
    )
    ang = {**times(result.time_s), **{f"{k}_deg": v for k, v in result.angles.items()}}
    files["angles.csv"] = csv_bytes(
        meta, ang, {"time_s": 6, "session_time_s": 6, **{k: 4 for k in ang if "time_s" not in k}}
    )
    ev_side, ev_name, ev_t = [], [], []
    for side, r in result.sides.items():
        for name, t in (("heel_strike", r.events.heel_strike_s), ("toe_off", r.events.toe_off_s)):
            ev_side += [side] * t.size
            ev_name += [name] * t.size
            ev_t += list(t)
    order = np.argsort(np.asarray(ev_t, float), kind="stable")
    files["events.csv"] = csv_bytes(
        meta,
        {
            "side": [ev_side[i] for i in order],
            "event": [ev_name[i] for i in order],
            **times(np.asarray(ev_t, float)[order]),
        },
        {"time_s": 6, "session_time_s": 6},
    )
    cyc: dict[str, list] = {
        k: []
        for k in (
            "side",
            "cycle",
            "accepted",
            "reason",
            "start_s",
            "end_s",
            "toe_off_s",
            "session_start_s",
        )
    }
    columns = {p.export_column: p for p in CYCLE_COLUMNS if p.export_column is not None}
    cyc.update({col: [] for col in columns})
    for side, r in result.sides.items():
        c = r.cycles
        acc_idx = {int(i): j for j, i in enumerate(np.flatnonzero(c.accepted))}
        per_cycle = {col: r.per_cycle(p.id) for col, p in columns.items()}
        for i in range(c.start_s.size):
            j = acc_idx.get(i)
            cyc["side"].append(side)
            cyc["cycle"].append(i + 1)
            cyc["accepted"].append("yes" if j is not None else "no")
            cyc["reason"].append("" if j is not None else str(c.reason[i]))
            cyc["start_s"].append(float(c.start_s[i]) - w0)
            cyc["end_s"].append(float(c.end_s[i]) - w0)
            cyc["toe_off_s"].append(float(c.toe_off_s[i]) - w0 if c.toe_off_s.size > i else np.nan)
            cyc["session_start_s"].append(float(c.start_s[i]) + origin)
            for col, arr in per_cycle.items():
                cyc[col].append(float(arr[j]) if j is not None and arr.size > j else np.nan)
    dec = {
        "cycle": 0,
        "start_s": 6,
        "end_s": 6,
        "toe_off_s": 6,
        "session_start_s": 6,
        **{col: p.csv_decimals for col, p in columns.items()},
    }
    files["cycles.csv"] = csv_bytes(
        meta,
        {
            k: (
                np.asarray(v, float)
                if k not in ("side", "accepted", "reason", "cycle")
                else np.asarray(v)
                if k == "cycle"
                else v
            )
            for k, v in cyc.items()
        },
        dec,
    )
    cp = curves_payload(result)
    cs, ca, cpct, cm, csd, cn = [], [], [], [], [], []
    for side, angles in cp.items():
        for angle, c in angles.items():
            if angle.startswith("_"):
                continue
            cs += [side] * 101
            ca += [angle] * 101
            cpct += list(range(101))
            cm += [np.nan if v is None else v for v in c["mean"]]
            csd += [np.nan if v is None else v for v in c["sd"]]
            cn += [c["cycles"]] * 101
    files["curves.csv"] = csv_bytes(
        meta,
        {
            "side": cs,
            "angle": ca,
            "percent": np.asarray(cpct),
            "mean_deg": np.asarray(cm, float),
            "sd_deg": np.asarray(csd, float),
            "cycles": np.asarray(cn, int),
        },
        {"mean_deg": 4, "sd_deg": 4},
    )
    ps, pn, pm, psd, pu = [], [], [], [], []
    for side, d in summary.sides.items():
        for p in SUMMARY_ROWS:
            v = d.value(p.id)
            if v is None:
                continue
            ps.append(side)
            pn.append(p.id)
            pm.append(np.nan if v.mean is None else v.mean)
            psd.append(np.nan if v.sd is None else v.sd)
            pu.append(p.unit)
    files["parameters_summary.csv"] = csv_bytes(
        meta,
        {
            "side": ps,
            "parameter": pn,
            "mean": np.asarray(pm, float),
            "sd": np.asarray(psd, float),
            "unit": pu,
        },
        {"mean": 6, "sd": 6},
    )
    files["angles.mot"] = mot_bytes(
        f"gaitdash trial {trial_id} joint angles",
        times(result.time_s)["time_s"],
        dict(result.angles),
    )
    sto = io.BytesIO()
    from dataclasses import replace

    write_opensim_sto(sto, replace(rec, time_s=times(rec.time_s)["time_s"]), ground="y-up")
    files["orientations.sto"] = sto.getvalue()
    from ...formats.c3dfile import trial_c3d

    files["trial.c3d"] = trial_c3d(result.time_s, result.angles, result.sides, start_s=w0)
    files["README.txt"] = _README.format(version=__version__, trial=trial_id).encode("utf-8")
    name = safe_filename(
        st.patient_label, f"session-{st.session_id}", f"trial-{trial_id}", ext="zip"
    )
    return Export(name, zip_bytes(files), sorted(files))


def trial_export_c3d(read_factory, trial_id: int) -> Export:
    """The trial's joint angles and events as one C3D file (``formats.c3dfile``): the same
    recomputed analysis as ``trial.c3d`` in the zip."""
    from ...formats.c3dfile import trial_c3d
    from ...formats.exports import dated_filename

    st = _load_trial(read_factory, trial_id)
    rec, _, result = st.analysed()
    day = st.started_at.date() if st.started_at is not None else None
    name = dated_filename(st.patient_label, f"session-{st.session_id}-trial-{trial_id}", day, "c3d")
    start, _ = st.clock(rec)
    data = trial_c3d(result.time_s, result.angles, result.sides, start_s=start)
    return Export(name, data, ["trial.c3d"])


def trial_export_recording_csv(read_factory, trial_id: int) -> Export:
    """The calibration window then the trial's samples, t = 0 at the walk's first sample
    (the calibration's times negative; ``# walk_start_s: 0``; each sample's session time in
    the ``session_time_s`` column), as the recording CSV contract (``formats.recording``),
    with a clinician's swap correction applied as in the stored analysis (and said in a
    comment)."""
    from ...core.swaps import remap_recording
    from ..stored_analysis import combined_recording, recording_csv_bytes

    st = _load_trial(read_factory, trial_id)
    rec, window = combined_recording(st.cal_samples, st.trial_samples, st.sensors)
    comments = {
        "trial_id": trial_id,
        "calibration_window_s": f"{window[0]:g}:{window[1]:.3f}",
        "exported_by": f"gaitdash {__version__}",
    }
    if st.sensor_map:
        rec = remap_recording(rec, st.sensor_map)
        comments["sensor_swap_applied"] = ",".join(f"{k}<-{v}" for k, v in st.sensor_map.items())
    return Export(f"trial-{trial_id}.csv", recording_csv_bytes(rec, comments), ["recording.csv"])


def session_export_c3d(
    read_factory, session_id: int, *, trial_numbers: str | None = None, factory=None
) -> Export:
    """The session's pooled mean cycle (the walks that count, or ``trial_numbers`` "1,3,4" by walk
    number) as one C3D file (``formats.c3dfile.mean_cycle_c3d``); Conflict without an
    accepted cycle."""
    from ...formats.c3dfile import mean_cycle_c3d
    from ...formats.exports import dated_filename
    from ..session_pool import parse_trial_numbers, pooled_session, session_trials

    trial_ids = None
    with unit_of_work(read_factory) as s:
        sess = SessionRepo(s).require(session_id)
        pat = PatientRepo(s).require(sess.patient_id)
        ident, pid, started = pat.identifier, pat.id, sess.started_at
        if trial_numbers is not None:
            trial_ids = parse_trial_numbers(session_trials(s, session_id), trial_numbers)
    pooled = pooled_session(read_factory, session_id, factory=factory, trial_ids=trial_ids)
    if pooled.empty:
        raise Conflict("no walk of this session has an accepted gait cycle to export")
    means = {
        side: {a: c["mean"] for a, c in by.items() if not a.startswith("_")}
        for side, by in pooled.curves.items()
    }
    stance = {side: by.get("_toe_off_percent") for side, by in pooled.curves.items()}
    data = mean_cycle_c3d(means, stance, f"gaitdash session {session_id} pooled"[:32])
    day = started.date() if started is not None else None
    name = dated_filename(ident or f"patient-{pid}", f"session-{session_id}-pooled", day, "c3d")
    return Export(name, data, ["session.c3d"])


_README = """gaitdash {version} export of trial {trial}

Every CSV starts with '# key: value' metadata lines; column names carry their units
(_s seconds, _deg degrees, _percent % of the gait cycle). Time 0 is the walk's first
sample (time_s, start_s, end_s, toe_off_s; the calibration's samples before it have
negative times); session_time_s (and session_start_s in cycles.csv) is the same instant on
the session's clock, as stored; angles.mot and orientations.sto count from the walk's
start too. User text cells starting with = + - @ are prefixed with ' so that spreadsheets
do not evaluate them.

trial.csv               patient identifier, ids, notes (key/value)
angles.csv              joint angles per sample (recomputed from the stored samples)
events.csv              heel strikes and toe offs
cycles.csv              every detected cycle: accepted or the rejection reason, stride/stance/
                        swing/step, Table 6 parameters of the accepted cycles
curves.csv              mean and SD over the accepted cycles, 101 points (0..100 % cycle)
parameters_summary.csv  mean (SD) per side: the stored analysis (what the API and the PDF show)
angles.mot              the joint angles as an OpenSim motion file (degrees); columns keep
                        gaitdash names, they are not OpenSim model coordinates
orientations.sto        sensor orientations, OpenSim quaternion table, y-up ground (OpenSense)
trial.c3d               the angles as Plug-in Gait points (LHipAngles ... RAnkleAngles: X
                        sagittal, Y frontal, Z transverse, degrees, Plug-in Gait signs:
                        adduction/varus/inversion positive) and the events (Foot Strike /
                        Foot Off, Left / Right); frame 1 is the walk's first sample (time 0), one
                        frame per sample interval, frames without a sample (a dropout)
                        invalid (residual -1); the event times equal events.csv's time_s
"""
