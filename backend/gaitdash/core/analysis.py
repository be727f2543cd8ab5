"""The whole method on one recording: calibration, angles, events, cycles, parameters.

:func:`analyze` is what ``gaitdash analyze`` and the server run; it is pure (arrays in,
arrays out) and records the time each stage took in ``timings_s``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .angles import joint_angles
from .calibration import CALIBRATION_WINDOW_S, Calibration, CalibrationSettings, calibrate
from .catalogue import SPATIOTEMPORAL_PARAMETERS, SYMMETRY_PARAMETERS
from .cycles import N_POINTS, Cycles, CycleSettings, mean_sd, normalise, segment_cycles
from .errors import AnalysisError, CoreError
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
from .summary import (
    AnalysisSummary,
    CalibrationSummary,
    CycleEntry,
    MeanSD,
    Rejection,
    SensorSwapsSummary,
    SideSummary,
    TurnEntry,
)
from .swaps import SwapCheck, SwapSettings, detect_swaps_calibrated, remap_recording
from .trajectory import StrideParameters, recording_strides
from .turns import Turn, TurnSettings, recording_turns

#: spatio-temporal parameters from the foot trajectory (``StrideParameters`` fields)
STRIDE_IDS = (
    "stride_length_m",
    "speed_m_s",
    "clearance_m",
    "foot_angle_hs_deg",
    "foot_angle_to_deg",
)


@dataclass(frozen=True)
class AnalysisSettings:
    """Choices of an analysis. ``calibration_window_s`` is counted from the first sample."""

    calibration_window_s: tuple[float, float] = (0.0, CALIBRATION_WINDOW_S)
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    cycles: CycleSettings = field(default_factory=CycleSettings)
    detector: GaitEventDetector = field(default_factory=GaitEventDetector)
    turns: TurnSettings = field(default_factory=TurnSettings)
    #: reject the cycles that overlap a turn (reason "turn"; the clinician may keep them)
    reject_turns: bool = True
    #: swapped-sensor check (None: skip it); ``sensor_map`` {label: recorded sensor} is a
    #: correction applied to the samples (calibration and walk) before anything else
    swaps: SwapSettings | None = field(default_factory=SwapSettings)
    sensor_map: dict[str, str] = field(default_factory=dict)
    #: where the walk starts (s, on the recording's clock): the samples before it only
    #: calibrate, however long before the walk the calibration was recorded. None: the
    #: recording's own ``# walk_start_s:`` comment when it has one (a gaitdash export), else
    #: the whole recording is the walk (its calibration window included)
    walk_start_s: float | None = None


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
    #: the foot trajectory's parameters of every candidate cycle (None: no foot gyro/acc)
    strides: StrideParameters | None = None
    strides_note: str | None = None  #: why there are none, in words

    def curve_mean_sd(self, column: str) -> tuple[np.ndarray, np.ndarray]:
        return mean_sd(self.curves[column])

    def per_cycle(self, pid: str) -> np.ndarray:
        """A Table 6 or spatio-temporal parameter (catalogue id) per accepted cycle.

        NaN-filled when this leg cannot have it (a Table 6 angle or the other leg missing).
        """
        n = self.cycles.n_accepted
        stride = self.spatiotemporal["stride_time"]
        if pid in TABLE6:
            return self.table6.get(pid, np.full(n, np.nan))
        if pid == "step_time_s":
            return self.step_time_s if self.step_time_s.size else np.full(n, np.nan)
        if pid == "cadence_steps_per_min":
            return 120.0 / stride
        if pid == "stride_time_s":
            return stride
        if pid in ("stance_percent", "swing_percent"):
            return self.spatiotemporal[pid]
        if pid in STRIDE_IDS:
            if self.strides is None:
                return np.full(n, np.nan)
            return getattr(self.strides.select(self.cycles.accepted), pid)
        raise KeyError(f"no per-cycle parameter {pid!r}")


@dataclass(frozen=True)
class GaitAnalysis:
    """Result of :func:`analyze`."""

    time_s: np.ndarray
    calibration: Calibration
    angles: dict[str, np.ndarray]  #: column -> (n,) deg, one per input sample
    sides: dict[str, SideResult]
    timings_s: dict[str, float]
    turns: tuple[Turn, ...] = ()  #: turns of the walk (times on the recording's clock)
    swaps: SwapCheck | None = None  #: the swapped-sensor check (core/swaps.py)
    sensor_map: dict[str, str] = field(default_factory=dict)  #: the correction applied
    #: optional steps that could not be run, one sentence each (the rest stands)
    step_warnings: tuple[str, ...] = ()

    def summary(self) -> AnalysisSummary:
        """The summary (``summary.json`` of the recording-format contract, with extras).

        ``.to_dict()`` is its JSON; every parameter of :mod:`.catalogue` that this analysis
        has is in it, each a :class:`~.summary.MeanSD`.
        """
        sides = {side: _side_summary(r) for side, r in self.sides.items()}
        sym = symmetry_of(sides)
        cal = self.calibration
        calibration = CalibrationSummary(
            window=(
                _num(cal.window_s[0] - self.time_s[0]),
                _num(cal.window_s[1] - self.time_s[0]),
            ),
            spread_deg={k: _num(v) for k, v in cal.spread_deg.items()},
            pelvis_tilt_deg=_num(cal.pelvis_tilt_deg),
            samples=cal.n_samples,
            warnings=tuple(cal.warnings),
        )
        turns = tuple(
            TurnEntry(_num(x.start_s), _num(x.end_s), _num(x.angle_deg)) for x in self.turns
        )
        swaps = SensorSwapsSummary.from_check(self.swaps, self.sensor_map)
        return AnalysisSummary(
            sides,
            sym,
            calibration,
            turns=turns,
            sensor_swaps=swaps,
            warnings=(*swaps.warnings(), *self.step_warnings),
        )


def symmetry_of(sides: dict[str, SideSummary]) -> dict[str, float | None] | None:
    """Robinson symmetry index (%) of every :data:`SYMMETRY_PARAMETERS` mean both legs have;
    None unless both legs were analysed."""
    if not {"right", "left"} <= set(sides):
        return None
    sym: dict[str, float | None] = {}
    for p in SYMMETRY_PARAMETERS:
        rv = sides["right"].spatiotemporal.get(p.key, MeanSD(None)).mean
        lv = sides["left"].spatiotemporal.get(p.key, MeanSD(None)).mean
        if rv is not None and lv is not None:
            sym[p.key] = _num(symmetry_index_percent(rv, lv))
    return sym


def side_parameter_ids(r: SideResult) -> list[str]:
    """The catalogue ids (Table 6, then spatio-temporal) one leg's analysis has."""
    ids = [k for k in TABLE6 if k in r.table6]
    for p in SPATIOTEMPORAL_PARAMETERS:
        if p.id == "step_time_s" and not r.step_time_s.size:
            continue  # the other leg is absent
        if p.id in STRIDE_IDS and r.strides is None:
            continue  # no foot gyroscope and accelerometer
        ids.append(p.id)
    return ids


def _side_summary(r: SideResult) -> SideSummary:
    st = {pid: _msd(r.per_cycle(pid)) for pid in side_parameter_ids(r) if pid not in TABLE6}
    # cadence: the overall value (120 / mean stride time) as the mean, per-cycle SD
    st["cadence_steps_per_min"] = MeanSD(
        _num(cadence_steps_per_min(r.spatiotemporal["stride_time"])),
        st["cadence_steps_per_min"].sd,
    )
    return SideSummary(
        cycles=r.cycles.n_accepted,
        rejected_cycles=r.cycles.n_rejected,
        table6={k: _msd(r.table6[k]) for k in TABLE6 if k in r.table6},
        spatiotemporal=st,
        heel_strikes=int(r.events.heel_strike_s.size),
        toe_offs=int(r.events.toe_off_s.size),
        rejections=_rejections(r.cycles),
        cycle_list=_cycle_list(r.cycles),
        heel_strike_times_s=tuple(round(float(x), 4) for x in r.events.heel_strike_s),
        toe_off_times_s=tuple(round(float(x), 4) for x in r.events.toe_off_s),
    )


def _num(x) -> float | None:
    x = float(x)
    return round(x, 6) if np.isfinite(x) else None


def _msd(values) -> MeanSD:
    m, s = param_mean_sd(np.asarray(values))
    return MeanSD(_num(m), _num(s))


def _cycle_list(c: Cycles) -> tuple[CycleEntry, ...]:
    """Every candidate cycle in order (the index a clinician's choice refers to)."""
    return tuple(
        CycleEntry(_num(a), _num(b), not r, str(r))
        for a, b, r in zip(c.start_s, c.end_s, c.reason, strict=True)
    )


def _rejections(c: Cycles) -> tuple[Rejection, ...]:
    rej = ~c.accepted
    return tuple(
        Rejection(_num(a), _num(b), str(r))
        for a, b, r in zip(c.start_s[rej], c.end_s[rej], c.reason[rej], strict=True)
    )


def analyze(recording: Recording, settings: AnalysisSettings | None = None) -> GaitAnalysis:
    """Run the method on a recording: calibrate, angles, events, cycles, parameters."""
    cfg = settings or AnalysisSettings()
    recording = recording.validated()  # no-op for what the file reader already checked
    if cfg.sensor_map:  # a clinician's swap correction, on every sample (core/swaps.py)
        recording = remap_recording(recording, cfg.sensor_map)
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
    walk_start = _walk_start_s(recording, cfg)
    if walk_start is not None:  # the walk alone from here on; the calibration is done
        recording = walk_part(recording, walk_start, float(cal.window_s[1]))
        t = np.asarray(recording.time_s, float)
        imus = {s: recording.quaternions[s] for s in recording.sensors}
    notes: list[str] = []

    # 1b. swapped sensors (core/swaps.py): a finding in the summary, nothing is blocked
    swaps = None
    if cfg.swaps is not None:
        tic = time.perf_counter()
        try:
            swaps = detect_swaps_calibrated(t, imus, cal, cfg.swaps)
        except Exception as exc:  # an optional step: its failure must not take the rest
            swaps = SwapCheck(False, note=f"the check could not be run ({_why(exc)})")
        timings["swaps"] = time.perf_counter() - tic

    # 2. joint angles
    tic = time.perf_counter()
    body = cal.body_orientations(imus)
    angles = joint_angles(body, sides)
    timings["angles"] = time.perf_counter() - tic

    # 3. events (the measured foot gyro when the recording has one); turns
    tic = time.perf_counter()
    events = {}
    for side in sides:
        foot = f"{side}_foot"
        omega = foot_omega_dps(cal, foot, body[foot], t, recording.gyro.get(foot))
        events[side] = cfg.detector.detect(omega, t)
    timings["events"] = time.perf_counter() - tic
    tic = time.perf_counter()
    try:
        turns = tuple(recording_turns(recording, cfg.turns))
    except Exception as exc:
        turns = ()
        notes.append(f"Turns could not be detected ({_why(exc)}): no cycle was rejected as a turn.")
    timings["turns"] = time.perf_counter() - tic

    # 4. cycles (a cycle overlapping a turn is rejected as 'turn')
    tic = time.perf_counter()
    turns_s = np.array([[x.start_s, x.end_s] for x in turns]) if cfg.reject_turns else None
    cycles = {}
    for side in sides:
        ev = events[side]
        cycles[side] = segment_cycles(
            side, t, ev.heel_strike_idx, ev.toe_off_idx, cfg.cycles, turns_s
        )
    timings["cycles"] = time.perf_counter() - tic

    # 5. the feet's trajectories (feet with gyroscope and accelerometer)
    tic = time.perf_counter()
    try:
        strides, why = recording_strides(
            recording, cycles, {s: events[s].toe_off_idx for s in sides}
        )
    except Exception as exc:
        reason = f"the foot trajectories could not be computed ({_why(exc)})"
        strides, why = {}, dict.fromkeys(sides, reason)
        notes.append(f"Stride length and speed are missing: {reason}.")
    timings["strides"] = time.perf_counter() - tic

    results = {
        side: _side_result(
            side, t, angles, events[side], cycles[side], events, strides.get(side), why.get(side)
        )
        for side in sides
    }
    return GaitAnalysis(
        t, cal, angles, results, timings, turns, swaps, dict(cfg.sensor_map), tuple(notes)
    )


def _why(exc: Exception) -> str:
    """An optional step's failure in words: a core error's own sentence, else its kind."""
    if isinstance(exc, CoreError):
        return str(exc)
    return f"an internal error, {type(exc).__name__}"


def _walk_start_s(recording: Recording, cfg: AnalysisSettings) -> float | None:
    """The walk's start (s): the settings', else the recording's ``walk_start_s`` comment."""
    if cfg.walk_start_s is not None:
        return float(cfg.walk_start_s)
    text = recording.metadata.get("walk_start_s")
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise AnalysisError(
            f"the recording's walk_start_s comment must be a time in seconds, got '{text}'"
        ) from None
    if not np.isfinite(value):
        raise AnalysisError(f"the recording's walk_start_s comment is not a time: '{text}'")
    return value


def walk_part(recording: Recording, walk_start_s: float, calibration_end_s: float) -> Recording:
    """The samples of the walk: from ``walk_start_s`` on, and never the calibration window's
    (a walk that starts inside it starts after it). AnalysisError when none is left."""
    t = np.asarray(recording.time_s, float)
    keep = t >= max(walk_start_s, np.nextafter(calibration_end_s, np.inf))
    if int(keep.sum()) < 2:
        raise AnalysisError(
            "the recording has no walk after its calibration: every sample is before "
            f"{walk_start_s:g} s or inside the calibration window"
        )
    if keep.all():
        return recording
    return replace(
        recording,
        time_s=t[keep],
        quaternions={k: v[keep] for k, v in recording.quaternions.items()},
        extra={k: v[keep] for k, v in recording.extra.items()},
        gyro={k: v[keep] for k, v in recording.gyro.items()},
        acc={k: v[keep] for k, v in recording.acc.items()},
    )


#: the measured foot gyro is used when its sagittal component correlates at least this well
#: with the orientation's (the same sensor); else the gyro columns belong to another frame
#: or sensor and the orientation is differentiated
GYRO_AGREEMENT = 0.7


def foot_omega_dps(
    cal: Calibration, foot: str, body, time_s: np.ndarray, gyro_rad_s: np.ndarray | None
) -> np.ndarray:
    """Sagittal angular velocity of a calibrated foot, deg/s, toes-up positive.

    The measured gyroscope (sensor frame, rad/s) rotated into the foot's body frame
    (``q_body = q_IMU ⊗ (q_IMU^BF)*``, so ``w_body = q_IMU^BF w_IMU``) when there is one
    and it agrees with the orientation (correlation of the two sagittal components at least
    :data:`GYRO_AGREEMENT`); else the body orientation differentiated (Eq. 9).
    """
    derived = foot_sagittal_velocity_dps(body, time_s)
    if gyro_rad_s is None:
        return derived
    measured = np.degrees(cal.offsets[foot].apply(np.asarray(gyro_rad_s, dtype=float))[:, 0])
    if np.std(measured) > 0 and np.std(derived) > 0:
        if float(np.corrcoef(measured, derived)[0, 1]) >= GYRO_AGREEMENT:
            return measured
    return derived


def _side_result(side, t, angles, ev, cyc, events, strides=None, strides_note=None) -> SideResult:
    acc = cyc.only_accepted()
    curves = {
        col: normalise(t, angles[col], acc.start_s, acc.end_s, N_POINTS)
        for col in angle_columns(side)
        if col in angles
    }
    other = "left" if side == "right" else "right"
    steps = step_times(cyc, events[other].heel_strike_s) if other in events else np.empty(0)
    return SideResult(
        side,
        ev,
        cyc,
        curves,
        table6(cyc, angles),
        spatiotemporal(cyc),
        steps,
        strides,
        strides_note,
    )


def reanalyse_with_choice(analysis: GaitAnalysis, side: str, keep: np.ndarray) -> GaitAnalysis:
    """Same analysis with the clinician's choice of cycles for one side (``keep`` per cycle)."""
    r = analysis.sides[side]
    cyc = r.cycles.with_choice(keep)
    events = {s: v.events for s, v in analysis.sides.items()}
    sides = dict(analysis.sides)
    sides[side] = _side_result(
        side, analysis.time_s, analysis.angles, r.events, cyc, events, r.strides, r.strides_note
    )
    return replace(analysis, sides=sides)
