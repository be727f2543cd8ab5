"""The whole method on one recording: calibration, angles, events, cycles, parameters.

:func:`analyze` is what ``gaitdash analyze`` and the server run; it is pure (arrays in,
arrays out) and records the time each stage took in ``timings_s``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .angles import joint_angles
from .calibration import Calibration, CalibrationSettings, calibrate
from .cycles import N_POINTS, Cycles, CycleSettings, mean_sd, normalise, segment_cycles
from .errors import AnalysisError
from .events import GaitEventDetector, GaitEvents, foot_sagittal_velocity_dps
from .parameters import (
    TABLE6,
    cadence_steps_per_min,
    spatiotemporal,
    step_times,
    symmetry_index_percent,
    table6,
)
from .parameters import mean_sd as param_mean_sd
from .recording import Recording
from .segments import analysable_sides, angle_columns


@dataclass(frozen=True)
class AnalysisSettings:
    """Choices of an analysis. ``calibration_window_s`` is counted from the first sample."""

    calibration_window_s: tuple[float, float] = (0.0, 5.0)
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    cycles: CycleSettings = field(default_factory=CycleSettings)
    detector: GaitEventDetector = field(default_factory=GaitEventDetector)


@dataclass(frozen=True)
class SideResult:
    """Everything computed for one leg."""

    side: str
    events: GaitEvents
    cycles: Cycles
    curves: dict[str, np.ndarray]  #: angle column -> (n_accepted, 101) deg
    table6: dict[str, np.ndarray]  #: HFE1.. -> (n_accepted,) deg
    spatiotemporal: dict[str, np.ndarray]  #: stride_time (s), stance_percent, swing_percent
    step_time_s: np.ndarray  #: (n_accepted,) or empty when the other leg is absent

    def curve_mean_sd(self, column: str) -> tuple[np.ndarray, np.ndarray]:
        return mean_sd(self.curves[column])


@dataclass(frozen=True)
class GaitAnalysis:
    """Result of :func:`analyze`."""

    time_s: np.ndarray
    calibration: Calibration
    angles: dict[str, np.ndarray]  #: column -> (n,) deg, one per input sample
    sides: dict[str, SideResult]
    timings_s: dict[str, float]

    def summary(self) -> dict:
        """The ``summary.json`` of the recording-format contract, with extras."""
        out: dict = {"sides": {}}
        for side, r in self.sides.items():
            st = r.spatiotemporal
            stride_m, stride_sd = param_mean_sd(st["stride_time"])
            d = {
                "cycles": r.cycles.n_accepted,
                "rejected_cycles": r.cycles.n_rejected,
                "cadence_steps_per_min": _num(cadence_steps_per_min(st["stride_time"])),
                "parameters": {k: _msd(r.table6[k]) for k in TABLE6 if k in r.table6},
                "stride_time_s": {"mean": _num(stride_m), "sd": _num(stride_sd)},
                "stance_percent": _msd(st["stance_percent"]),
                "swing_percent": _msd(st["swing_percent"]),
                "heel_strikes": int(r.events.heel_strike_s.size),
                "toe_offs": int(r.events.toe_off_s.size),
                "rejections": _rejections(r.cycles),
                "cycle_list": _cycle_list(r.cycles),
            }
            if r.step_time_s.size:
                d["step_time_s"] = _msd(r.step_time_s)
            out["sides"][side] = d
        if {"right", "left"} <= set(self.sides):
            sym = {}
            for key in ("stride_time_s", "stance_percent", "swing_percent", "step_time_s"):
                rv = out["sides"]["right"].get(key, {}).get("mean")
                lv = out["sides"]["left"].get(key, {}).get("mean")
                if rv is not None and lv is not None:
                    sym[key] = _num(symmetry_index_percent(rv, lv))
            out["symmetry_index_percent"] = sym
        cal = self.calibration
        out["calibration"] = {
            "window": [
                _num(cal.window_s[0] - self.time_s[0]),
                _num(cal.window_s[1] - self.time_s[0]),
            ],
            "spread_deg": {k: _num(v) for k, v in cal.spread_deg.items()},
            "pelvis_tilt_deg": _num(cal.pelvis_tilt_deg),
            "samples": cal.n_samples,
            "warnings": list(cal.warnings),
        }
        return out


def _num(x) -> float | None:
    x = float(x)
    return round(x, 6) if np.isfinite(x) else None


def _msd(values) -> dict:
    m, s = param_mean_sd(np.asarray(values))
    return {"mean": _num(m), "sd": _num(s)}


def _cycle_list(c: Cycles) -> list[dict]:
    """Every candidate cycle in order (the index a clinician's choice refers to)."""
    return [
        {"start": _num(a), "end": _num(b), "accepted": not r, "reason": str(r)}
        for a, b, r in zip(c.start_s, c.end_s, c.reason)
    ]


def _rejections(c: Cycles) -> list[dict]:
    rej = ~c.accepted
    return [
        {"start": _num(a), "end": _num(b), "reason": str(r)}
        for a, b, r in zip(c.start_s[rej], c.end_s[rej], c.reason[rej])
    ]


def analyze(recording: Recording, settings: AnalysisSettings | None = None) -> GaitAnalysis:
    """Run the method on a recording: calibrate, angles, events, cycles, parameters."""
    cfg = settings or AnalysisSettings()
    recording = recording.validated()  # no-op for what the file reader already checked
    sides = analysable_sides(recording.sensors)
    if not sides:
        raise AnalysisError(
            "no complete leg in the recording: a side needs its thigh, shank and foot sensors"
        )
    timings: dict[str, float] = {}
    t = np.asarray(recording.time_s, float)

    # 1. calibration over the window counted from the first sample
    tic = time.perf_counter()
    imus = {s: recording.quaternions[s] for s in recording.sensors}  # arrays: the fast path
    a, b = cfg.calibration_window_s
    cal = calibrate(t, imus, (t[0] + a, t[0] + b), cfg.calibration)
    timings["calibration"] = time.perf_counter() - tic

    # 2. joint angles
    tic = time.perf_counter()
    body = cal.body_orientations(imus)
    angles = joint_angles(body, sides)
    timings["angles"] = time.perf_counter() - tic

    # 3. events; 4. cycles, curves and parameters
    tic = time.perf_counter()
    events = {}
    for side in sides:
        omega = foot_sagittal_velocity_dps(body[f"{side}_foot"], t)
        events[side] = cfg.detector.detect(omega, t)
    timings["events"] = time.perf_counter() - tic

    tic = time.perf_counter()
    results = {}
    for side in sides:
        ev = events[side]
        cyc = segment_cycles(side, t, ev.heel_strike_idx, ev.toe_off_idx, cfg.cycles)
        results[side] = _side_result(side, t, angles, ev, cyc, events)
    timings["cycles"] = time.perf_counter() - tic
    return GaitAnalysis(t, cal, angles, results, timings)


def _side_result(side, t, angles, ev, cyc, events) -> SideResult:
    acc = cyc.only_accepted()
    curves = {
        col: normalise(t, angles[col], acc.start_s, acc.end_s, N_POINTS)
        for col in angle_columns(side)
        if col in angles
    }
    other = "left" if side == "right" else "right"
    steps = step_times(cyc, events[other].heel_strike_s) if other in events else np.empty(0)
    return SideResult(side, ev, cyc, curves, table6(cyc, angles), spatiotemporal(cyc), steps)


def reanalyse_with_choice(analysis: GaitAnalysis, side: str, keep: np.ndarray) -> GaitAnalysis:
    """Same analysis with the clinician's choice of cycles for one side (``keep`` per cycle)."""
    r = analysis.sides[side]
    cyc = r.cycles.with_choice(keep)
    events = {s: v.events for s, v in analysis.sides.items()}
    sides = dict(analysis.sides)
    sides[side] = _side_result(side, analysis.time_s, analysis.angles, r.events, cyc, events)
    return GaitAnalysis(
        analysis.time_s, analysis.calibration, analysis.angles, sides, analysis.timings_s
    )
