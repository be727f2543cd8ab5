"""Swapped sensors: which sensor sits on which segment, checked from the walk itself.

The calibration cannot see a swap. At the standing pose the thigh and shank body frames are
the same frame on both legs (Table 1), so a swapped pair of thigh, shank or left/right
sensors is "aligned" perfectly and each sensor then reports its *real* segment's motion
under the wrong name: with the thighs swapped the left knee is the left shank against the
right thigh (36° of "hyperextension" in one clinic's walk), with whole legs swapped the stiff right
knee is reported on the left. A shank/foot swap is absorbed the same way (the offset takes
up the foot frame's fixed rotation). Nothing here needs positions, which IMU orientations
do not give.

:func:`detect_swaps` scores *hypotheses*: the recording as labelled, every exchange of two
leg sensors, and the two legs exchanged as a whole. Each hypothesis is scored by how
implausible the gait it implies is (``J``, lower is better); a swap is reported when one
hypothesis explains the walk clearly better than the labels (``J(labels) - J(best)`` at
least :attr:`SwapSettings.min_gain`). The terms of ``J``, each built from signals that do
not depend on how a sensor is mounted (calibrated segment angular velocity in the segment's
anatomical axes, ``right`` = sagittal, ``anterior`` = frontal, ``up`` = transverse; at
most ``max_check_s`` of walk after the calibration, decimated to ``max_rate_hz``):

``leg``  Segments of one leg swing together. In the stride-frequency band (the fundamental
    of the sagittal angular velocity, 0.5-1.5x the stride frequency) the thigh, shank and
    foot of one leg are within ~65° of each other in phase, the other leg's are 115-180°
    away (its half-stride delay). The cosine of the phase difference of every same-leg pair
    must exceed ``same_leg_min``. Finds a sensor on the wrong leg (thigh, shank or foot
    left/right) whatever the pathology: a leg swings as one.
``order``  Within a leg the thigh leads the shank (20-55° at the stride frequency: the hip
    flexes before the knee extends the shank forward) and the shank leads the foot (10-30°).
``amplitude``  The sagittal angular velocity grows down the leg (range thigh < shank <
    foot: the knee adds to the thigh's swing, the ankle's push-off and heel rocker to the
    shank's). Simulated presets and the OpenSense walk: log ratios -0.3 to -0.7.
``still``  The foot is the segment that stops: flat on the ground in mid-stance, while
    the shank rotates over it and the thigh extends. Ratio of the 10th to 95th percentile of
    the angular speed; the foot's is the lowest of its leg.
``mirror``  Left and right legs are mirror images: the same formulas give the left leg's
    frontal and transverse motion the opposite sign (method.md negates them for the angles).
    Relative to its own sagittal swing, the thigh's frontal angular velocity is ~-95° and
    its transverse ~-50° (mirror-signed: right +, left -), the shank's transverse ~-55°;
    and the pelvis turns its right side forward while the right leg swings (pelvis yaw rate
    in phase with the right leg's sagittal velocity, anti-phase with the left's). A whole
    leg moved to the other side keeps ``leg``, ``order``, ``amplitude`` and ``still`` but
    turns every one of these around: the only signature of a both-legs swap, and why it
    weighs double. (Pelvis obliquity was tried and dropped: on the OpenSense walk its phase
    is the opposite of the simulator's.)
``angles``  Supporting sign: the joint angles the hypothesis gives must be possible
    (knee not hyperextended beyond ``knee_min_deg``; hip, ankle within wide ranges). Swaps
    of adjacent segments give 30-70° of hyperextension or impossible ankles.

The check needs ``min_strides`` strides of walking (the stride period is read from the
autocorrelation of the legs' sagittal velocity); with less it says so and finds nothing.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from itertools import combinations
from typing import Any

import numpy as np

from .angles import joint_angles
from .calibration import Calibration, body_frames_at_rest, calibrate
from .recording import Recording
from .rotations import body_angular_velocity, quat_multiply
from .segments import LEG_SEGMENTS, PELVIS, SIDES, analysable_sides, leg_sensors

Pair = tuple[str, str]


@dataclass(frozen=True)
class SwapSettings:
    """Thresholds of :func:`detect_swaps` (angular velocities in deg/s, angles in deg)."""

    max_rate_hz: float = 50.0  #: faster recordings are decimated to about this rate
    #: seconds of recording checked, from the end of the calibration window: a swap lasts the
    #: whole trial, and a bounded check keeps a 30-minute analysis within its time budget
    max_check_s: float = 60.0
    lowpass_hz: float = 6.0  #: for the amplitude and stillness figures
    max_angle_samples: int = 1200  #: walking samples the angle ranges are read from
    walking_dps: float = 40.0  #: mean sagittal speed of the leg sensors while walking
    min_strides: float = 4.0  #: walking needed before anything is said
    band: tuple[float, float] = (0.5, 1.5)  #: stride-frequency band, multiples of it
    same_leg_min: float = 0.2  #: cos of the phase difference of two segments of one leg
    amplitude_margin: float = 0.1  #: log ratio by which a distal range must exceed
    still_margin: float = 0.1  #: log ratio by which the foot must be the stillest
    knee_min_deg: float = -15.0
    knee_max_deg: float = 130.0
    hip_range_deg: tuple[float, float] = (-45.0, 120.0)
    ankle_range_deg: tuple[float, float] = (-55.0, 50.0)
    frontal_max_deg: float = 40.0  #: |hip and knee abduction|
    min_gain: float = 1.5  #: J(labels) - J(best) needed to report a swap
    weights: Mapping[str, float] = field(
        default_factory=lambda: {
            "leg": 1.0,
            "order": 1.0,
            "amplitude": 1.0,
            "still": 1.0,
            "mirror": 2.0,
            "angles": 1.0,
        }
    )


@dataclass(frozen=True)
class SwapFinding:
    """A likely swap: ``pairs`` of sensor names whose samples should be exchanged."""

    kind: str  #: "left_right" (one segment), "legs" (whole legs), "thigh_shank", ...
    pairs: tuple[Pair, ...]
    confidence: float  #: 0..1
    evidence: str

    @property
    def sensors(self) -> list[str]:
        return [s for p in self.pairs for s in p]

    @property
    def label(self) -> str:
        """The swap in words, e.g. ``right thigh and left thigh``."""
        if self.kind == "legs":
            return "the left and right leg sensors (thigh, shank and foot)"
        return " and ".join(s.replace("_", " ") for s in self.pairs[0])

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "sensors": self.sensors,
            "pairs": [list(p) for p in self.pairs],
            "confidence": self.confidence,
            "evidence": self.evidence,
            "label": self.label,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SwapFinding:
        pairs = d.get("pairs")
        if not pairs:
            s = list(d.get("sensors") or ())
            pairs = [s[i : i + 2] for i in range(0, len(s) - 1, 2)]
        conf = d.get("confidence")
        return cls(
            str(d.get("kind") or ""),
            tuple((str(a), str(b)) for a, b in pairs),
            float(conf) if isinstance(conf, int | float) else 0.0,
            str(d.get("evidence") or ""),
        )


@dataclass(frozen=True)
class SwapCheck:
    """Result of :func:`detect_swaps`: ``checked`` is False when the walk was too short."""

    checked: bool
    findings: tuple[SwapFinding, ...] = ()
    note: str = ""
    #: J of every hypothesis scored (name -> total), for diagnostics and tests
    scores: Mapping[str, float] = field(default_factory=dict)
    terms: Mapping[str, Mapping[str, float]] = field(default_factory=dict)


# --- applying a swap ----------------------------------------------------------------------
def normalise_pairs(pairs: Iterable[Sequence[str]], sensors: Iterable[str]) -> tuple[Pair, ...]:
    """Validated pairs: two different known sensors each, no sensor twice; ValueError else."""
    known = set(sensors)
    out: list[Pair] = []
    seen: set[str] = set()
    for p in pairs:
        p = tuple(p)
        if len(p) != 2 or p[0] == p[1]:
            raise ValueError(f"a swap is two different sensors, got {list(p)}")
        for s in p:
            if s not in known:
                raise ValueError(f"sensor {s!r} is not in this recording")
            if s in seen:
                raise ValueError(f"sensor {s!r} appears in two swaps")
            seen.add(s)
        out.append((str(p[0]), str(p[1])))
    return tuple(out)


def swap_mapping(pairs: Iterable[Sequence[str]]) -> dict[str, str]:
    """``{label: sensor whose samples it gets}`` of a set of exchanges."""
    m: dict[str, str] = {}
    for a, b in pairs:
        m[a], m[b] = b, a
    return m


def swap_columns(columns: Mapping[str, Any], pairs: Iterable[Sequence[str]]) -> dict[str, Any]:
    """A copy of ``{sensor: samples}`` with the samples of each pair exchanged."""
    m = swap_mapping(pairs)
    return {k: columns[m.get(k, k)] for k in columns}


def apply_swaps(recording: Recording, pairs: Iterable[Sequence[str]]) -> Recording:
    """The recording with the pairs' orientation (and raw gyro/acc) columns exchanged."""
    pairs = list(pairs)
    return replace(
        recording,
        quaternions=swap_columns(recording.quaternions, pairs),
        gyro=swap_columns(recording.gyro, pairs) if recording.gyro else {},
        acc=swap_columns(recording.acc, pairs) if recording.acc else {},
    )


def compose_map(current: Mapping[str, str], pairs: Iterable[Sequence[str]]) -> dict[str, str]:
    """The sensor map after exchanging ``pairs`` of *labels* on top of ``current``.

    A map is ``{label: recorded sensor whose samples it gets}``; identity entries are left
    out, so the empty map is the recording as labelled.
    """
    swap = swap_mapping(pairs)
    labels = set(current) | set(swap)
    out = {k: current.get(swap.get(k, k), swap.get(k, k)) for k in labels}
    return {k: v for k, v in sorted(out.items()) if k != v}


def check_map(mapping: Mapping[str, str], sensors: Iterable[str]) -> dict[str, str]:
    """A validated sensor map: a permutation of ``sensors``; ValueError else."""
    known = set(sensors)
    m = {str(k): str(v) for k, v in mapping.items() if k != v}
    if not set(m) <= known or not set(m.values()) <= known:
        raise ValueError(f"the sensor map names sensors not in the recording: {m}")
    if sorted(m) != sorted(m.values()):
        raise ValueError(f"the sensor map is not a permutation: {m}")
    return m


def remap_recording(recording: Recording, mapping: Mapping[str, str]) -> Recording:
    """The recording with every label's columns taken from ``mapping[label]`` (the mapping
    applied on read: the stored samples are never rewritten)."""

    def remap(cols: Mapping[str, Any]) -> dict[str, Any]:
        return {k: cols[mapping.get(k, k)] for k in cols} if cols else {}

    check_map(mapping, recording.all_sensors)
    return replace(
        recording,
        quaternions=remap(recording.quaternions),
        gyro=remap(recording.gyro),
        acc=remap(recording.acc),
    )


# --- signals ------------------------------------------------------------------------------
#: expected phase (deg) of (mirror-signed component of a segment) relative to a sagittal
#: reference, see the module docstring: (component stream, component, reference, phase)
_MIRROR_FEATURES = (
    ("thigh", 1, "thigh", -95.0),
    ("thigh", 2, "thigh", -50.0),
    ("shank", 2, "shank", -55.0),
)
_YAW_PHASE_DEG = 0.0  #: pelvis yaw rate relative to the right shank's sagittal velocity


@dataclass
class _Signals:
    streams: list[str]  # leg sensor streams (data columns), index into the arrays
    sampling_rate_hz: float  #: of the decimated signals (Hz)
    period_s: float
    walk_s: float
    amp: np.ndarray  # (k,) sagittal range
    still: np.ndarray  # (k,) p10/p95 of angular speed
    coh: np.ndarray  # (3k+1, 3k+1) complex coherency of the band signals
    body: dict[str, dict[str, np.ndarray]]  # stream -> class -> (m, 4) body quats, walking
    pelvis_body: np.ndarray


def _anatomical(omega: np.ndarray, label: str) -> np.ndarray:
    """Body-frame angular velocity (n, 3) -> (right, anterior, up) components (Table 1)."""
    if label == PELVIS:  # x up, y left, z posterior
        return np.column_stack([-omega[:, 1], -omega[:, 2], omega[:, 0]])
    if label.endswith("_foot"):  # x right, y anterior, z up
        return omega
    return np.column_stack([omega[:, 2], -omega[:, 1], omega[:, 0]])  # x up, y post., z right


def _lowpass_cols(x: np.ndarray, sampling_rate_hz: float, fc: float) -> np.ndarray:
    f = np.fft.rfftfreq(x.shape[0], 1.0 / sampling_rate_hz)
    gain = 1.0 / np.sqrt(1.0 + (f / fc) ** 4)
    return np.fft.irfft(np.fft.rfft(x, axis=0) * gain[:, None], x.shape[0], axis=0)


def _stride_period(sag: np.ndarray, sampling_rate_hz: float, walk: np.ndarray) -> float:
    """Stride period (s): the highest peak of the summed autocorrelations in 0.6-2.5 s."""
    n = sag.shape[0]
    x = (sag - sag[walk].mean(axis=0)) * walk[:, None]
    spec = np.fft.rfft(x, 2 * n, axis=0)
    ac = np.fft.irfft(np.abs(spec) ** 2, axis=0)[:n]
    ac = (ac / np.maximum(ac[:1], 1e-12)).sum(axis=1)
    lo, hi = int(0.6 * sampling_rate_hz), min(int(2.5 * sampling_rate_hz), n - 1)
    if hi <= lo:
        return float("nan")
    return float((lo + int(np.argmax(ac[lo:hi]))) / sampling_rate_hz)


def _band(
    x: np.ndarray, sampling_rate_hz: float, f0: float, band: tuple[float, float]
) -> np.ndarray:
    """Analytic signal of the columns of ``x`` keeping only ``band`` x ``f0`` (positive)."""
    n = x.shape[0]
    f = np.fft.fftfreq(n, 1.0 / sampling_rate_hz)
    keep = ((f > band[0] * f0) & (f < band[1] * f0)) * 2.0
    return np.fft.ifft(np.fft.fft(x, axis=0) * keep[:, None], axis=0)


def _signals(
    t: np.ndarray, quats: Mapping[str, np.ndarray], cal: Calibration, cfg: SwapSettings
) -> _Signals | str:
    legs = [s for side in SIDES for s in leg_sensors(side) if s in quats and s in cal.offsets]
    sampling_rate_hz = 1.0 / float(np.median(np.diff(t)))
    if not np.isfinite(sampling_rate_hz) or sampling_rate_hz <= 0:
        return "no regular samples to check"
    step = max(1, round(sampling_rate_hz / cfg.max_rate_hz))
    t = t[::step]
    sampling_rate_hz /= step  # of the decimated signals from here on
    names = [PELVIS, *legs]
    omega = {}
    for s in names:
        b = cal.body_orientation(s, np.asarray(quats[s])[::step])
        omega[s] = _anatomical(np.degrees(body_angular_velocity(b, t)), s)
    k = len(legs)
    # columns: sag of every leg stream, frontal, transverse, then the pelvis yaw
    raw = np.column_stack(
        [omega[s][:, 0] for s in legs]
        + [omega[s][:, 1] for s in legs]
        + [omega[s][:, 2] for s in legs]
        + [omega[PELVIS][:, 2]]
    )
    raw = np.where(np.isfinite(raw), raw, 0.0)
    lp = _lowpass_cols(raw, sampling_rate_hz, cfg.lowpass_hz)
    sag = lp[:, :k]
    level = _lowpass_cols(np.abs(sag).mean(axis=1, keepdims=True), sampling_rate_hz, 0.5)[:, 0]
    walk = level > cfg.walking_dps
    walk_s = float(walk.sum() / sampling_rate_hz)
    if walk.sum() < 10:
        return "no walking found"
    period = _stride_period(sag, sampling_rate_hz, walk)
    if not np.isfinite(period) or walk_s < cfg.min_strides * period:
        return f"only {walk_s:.0f} s of walking; the check needs {cfg.min_strides:g} strides"
    z = _band(raw, sampling_rate_hz, 1.0 / period, cfg.band) * walk[:, None]
    cross = z.T @ z.conj()
    d = np.sqrt(np.maximum(np.real(np.diag(cross)), 1e-12))
    coh = cross / np.outer(d, d)
    speed = np.sqrt(lp[:, :k] ** 2 + lp[:, k : 2 * k] ** 2 + lp[:, 2 * k : 3 * k] ** 2)[walk]
    amp = np.percentile(sag[walk], 98, axis=0) - np.percentile(sag[walk], 2, axis=0)
    p10, p95 = np.percentile(speed, [10, 95], axis=0)
    still = p10 / np.maximum(p95, 1e-6)
    # body orientations of every stream as either frame class, on some walking samples
    sel = np.flatnonzero(walk)
    sel = sel[:: max(1, int(np.ceil(sel.size / cfg.max_angle_samples)))]
    pv0 = cal.body_frames_0[PELVIS]
    frames = body_frames_at_rest(pv0, ["right_thigh", "right_foot"])
    cls = {"thigh": frames["right_thigh"], "foot": frames["right_foot"]}
    body: dict[str, dict[str, np.ndarray]] = {}
    for s in legs:
        q = np.asarray(quats[s])[::step][sel]
        mean = cal.body_frames_0[s] * cal.offsets[s]  # the sensor's calibration mean
        body[s] = {
            c: quat_multiply(q, (mean.inv() * f).as_quat(scalar_first=True)) for c, f in cls.items()
        }
    pelvis_body = cal.body_orientation(PELVIS, np.asarray(quats[PELVIS])[::step][sel])
    return _Signals(legs, sampling_rate_hz, period, walk_s, amp, still, coh, body, pelvis_body)


# --- hypotheses ---------------------------------------------------------------------------
def _hypotheses(legs: list[str]) -> dict[str, tuple[Pair, ...]]:
    """Name -> pairs: the labels, every exchange of two leg sensors, whole legs exchanged."""
    out: dict[str, tuple[Pair, ...]] = {"as labelled": ()}
    for a, b in combinations(legs, 2):
        out[f"{a}<->{b}"] = ((a, b),)
    if all(s in legs for side in SIDES for s in leg_sensors(side)):
        out["legs"] = tuple((f"right_{seg}", f"left_{seg}") for seg in LEG_SEGMENTS)
    return out


def _kind(pairs: tuple[Pair, ...]) -> str:
    if len(pairs) > 1:
        return "legs"
    (a, b) = pairs[0]
    (sa, ga), (sb, gb) = a.split("_", 1), b.split("_", 1)
    if ga == gb:
        return "left_right"
    kind = "_".join(g for g in LEG_SEGMENTS if g in (ga, gb))
    return kind if sa == sb else f"{kind}_cross"


def _score(
    sig: _Signals, mapping: Mapping[str, str], sides: list[str], cfg: SwapSettings
) -> tuple[dict[str, float], dict[str, float]]:
    """Implausibility terms of one hypothesis, and the angle figures it implies."""
    idx = {s: i for i, s in enumerate(sig.streams)}
    k = len(sig.streams)
    coh = sig.coh
    terms = dict.fromkeys(cfg.weights, 0.0)
    for side in sides:
        th, sh, ft = (idx[mapping.get(s, s)] for s in leg_sensors(side))
        m = 1.0 if side == "right" else -1.0
        for a, b in ((th, sh), (sh, ft), (th, ft)):
            c = float(np.real(coh[a, b]))
            terms["leg"] += max(0.0, cfg.same_leg_min - c) / (cfg.same_leg_min + 0.5)
        for a, b in ((th, sh), (sh, ft)):
            terms["order"] += max(0.0, -float(np.sin(np.angle(coh[a, b]))))
        amp, still = sig.amp, sig.still
        for a, b in ((th, sh), (sh, ft)):
            r = np.log(amp[a] / amp[b]) + cfg.amplitude_margin
            terms["amplitude"] += min(2.0, max(0.0, float(r)) / 0.3)
        r = np.log(still[ft] / min(still[sh], still[th])) + cfg.still_margin
        terms["still"] += min(2.0, max(0.0, float(r)) / 0.5)
        chi = []
        seg = {"thigh": th, "shank": sh}
        for comp_seg, comp, ref_seg, phase in _MIRROR_FEATURES:
            c = m * coh[comp * k + seg[comp_seg], seg[ref_seg]]
            chi.append(float(np.real(c * np.exp(-1j * np.radians(phase)))))
        c = m * coh[3 * k, sh]  # pelvis yaw vs this leg's shank
        chi.append(float(np.real(c * np.exp(-1j * np.radians(_YAW_PHASE_DEG)))))
        terms["mirror"] += max(0.0, -float(np.mean(chi)))
    # supporting: the joint angles this hypothesis implies
    body = {PELVIS: sig.pelvis_body}
    for side in sides:
        for s in leg_sensors(side):
            stream = mapping.get(s, s)
            body[s] = sig.body[stream]["foot" if s.endswith("_foot") else "thigh"]
    angles = joint_angles(body, sides)
    figures: dict[str, float] = {}
    for side in sides:
        # one percentile call per side: (knee, hip, ankle, |hip abd.|, |knee abd.|) x (1, 99)
        rows = np.vstack(
            [
                angles[f"{side}_knee_flexion"],
                angles[f"{side}_hip_flexion"],
                angles[f"{side}_ankle_dorsiflexion"],
                np.abs(angles[f"{side}_hip_abduction"]),
                np.abs(angles[f"{side}_knee_abduction"]),
            ]
        )
        p = np.nanpercentile(rows, [1, 99], axis=1)
        knee, hip, ankle = p[:, 0], p[:, 1], p[:, 2]
        frontal = float(max(p[1, 3], p[1, 4]))
        figures.update(
            {
                f"{side}_knee_min": float(knee[0]),
                f"{side}_knee_max": float(knee[1]),
                f"{side}_hip_min": float(hip[0]),
                f"{side}_hip_max": float(hip[1]),
                f"{side}_ankle_min": float(ankle[0]),
                f"{side}_ankle_max": float(ankle[1]),
                f"{side}_frontal_max": frontal,
            }
        )
        beyond = (
            max(0.0, cfg.knee_min_deg - knee[0])
            + max(0.0, knee[1] - cfg.knee_max_deg)
            + max(0.0, cfg.hip_range_deg[0] - hip[0])
            + max(0.0, hip[1] - cfg.hip_range_deg[1])
            + max(0.0, cfg.ankle_range_deg[0] - ankle[0])
            + max(0.0, ankle[1] - cfg.ankle_range_deg[1])
            + max(0.0, frontal - cfg.frontal_max_deg)
        )
        terms["angles"] += min(3.0, float(beyond) / 15.0)
    return terms, figures


_TERM_WORDS = {
    "leg": "segments that do not swing together as one leg",
    "order": "the thigh, shank and foot swinging in the wrong order",
    "amplitude": "a proximal segment rotating faster than the one below it",
    "still": "a foot that is not the stillest segment in stance",
    "mirror": "frontal and transverse motion mirrored for its side (and pelvis rotation)",
    "angles": "impossible joint angles",
}


def _angle_words(fig: Mapping[str, float], sides: list[str], cfg: SwapSettings) -> list[str]:
    out = []
    for side in sides:
        if fig[f"{side}_knee_min"] < cfg.knee_min_deg:
            out.append(f"{side} knee hyperextended {-fig[f'{side}_knee_min']:.0f}°")
        lo, hi = cfg.ankle_range_deg
        if fig[f"{side}_ankle_min"] < lo or fig[f"{side}_ankle_max"] > hi:
            out.append(
                f"{side} ankle {fig[f'{side}_ankle_min']:.0f}° to {fig[f'{side}_ankle_max']:.0f}°"
            )
        lo, hi = cfg.hip_range_deg
        if fig[f"{side}_hip_min"] < lo or fig[f"{side}_hip_max"] > hi:
            out.append(f"{side} hip {fig[f'{side}_hip_min']:.0f}° to {fig[f'{side}_hip_max']:.0f}°")
    return out


def detect_swaps_calibrated(
    time_s: np.ndarray,
    quaternions: Mapping[str, np.ndarray],
    calibration: Calibration,
    settings: SwapSettings | None = None,
) -> SwapCheck:
    """:func:`detect_swaps` with the calibration already computed (the session engine's)."""
    cfg = settings or SwapSettings()
    t = np.asarray(time_s, float)
    sides = analysable_sides([s for s in quaternions if s in calibration.offsets])
    if PELVIS not in quaternions or not sides or t.size < 20:
        return SwapCheck(False, note="the check needs the pelvis and a complete leg")
    # the walk after the calibration, from its first sample (a calibration recorded long
    # before the walk, or apart from it, leaves a pause: the check starts after the pause)
    end_cal = calibration.window_s[1]
    after = np.flatnonzero(t > end_cal)
    start = t[after[0]] if after.size and end_cal < t[-1] - 10.0 else t[0]
    keep = np.flatnonzero((t >= start) & (t <= start + cfg.max_check_s))
    if keep.size < t.size:
        t = t[keep]
        quaternions = {s: np.asarray(q)[keep] for s, q in quaternions.items()}
    if t.size < 20:
        return SwapCheck(False, note="no walking found after the calibration")
    sig = _signals(t, quaternions, calibration, cfg)
    if isinstance(sig, str):
        return SwapCheck(False, note=sig)
    hyps = _hypotheses(sig.streams)
    scores: dict[str, float] = {}
    terms: dict[str, dict[str, float]] = {}
    figures: dict[str, dict[str, float]] = {}
    for name, pairs in hyps.items():
        tm, fig = _score(sig, swap_mapping(pairs), sides, cfg)
        terms[name], figures[name] = tm, fig
        scores[name] = float(sum(cfg.weights[k] * v for k, v in tm.items()))
    ranked = sorted(scores, key=lambda n: scores[n])
    best = ranked[0]
    gain = scores["as labelled"] - scores[best]
    findings: list[SwapFinding] = []
    note = f"{sig.walk_s:.0f} s of walking, stride {sig.period_s:.2f} s"
    if best != "as labelled" and gain >= cfg.min_gain:
        runner = next(n for n in ranked[1:] if n != "as labelled") if len(ranked) > 2 else None
        margin = gain if runner is None else min(gain, scores[runner] - scores[best] + 1.0)
        confidence = float(np.clip(1.0 - np.exp(-margin / 2.0), 0.05, 0.99))
        worse = [
            k
            for k in cfg.weights
            if cfg.weights[k] * (terms["as labelled"][k] - terms[best][k]) > 0.2
        ]
        words = [_TERM_WORDS[k] for k in worse]
        angle_words = _angle_words(figures["as labelled"], sides, cfg)
        if angle_words:
            words.append("as recorded: " + ", ".join(angle_words))
        pairs = hyps[best]
        text = "; ".join(words)
        evidence = (
            text[:1].upper()
            + text[1:]
            + ". Exchanging them explains the walk (implausibility score"
            + f" {scores['as labelled']:.1f} as recorded, {scores[best]:.1f} exchanged)."
        )
        findings.append(SwapFinding(_kind(pairs), pairs, round(confidence, 3), evidence))
    return SwapCheck(True, tuple(findings), note, scores, terms)


def detect_swaps(
    recording: Recording,
    calibration_window_s: tuple[float, float] = (0.0, 5.0),
    settings: SwapSettings | None = None,
    calibration: Calibration | None = None,
) -> SwapCheck:
    """Check a recording for swapped sensors (window counted from its first sample).

    Pure: arrays in, a :class:`SwapCheck` out. ``calibration`` skips recalibrating.
    """
    rec = recording.validated()
    t = np.asarray(rec.time_s, float)
    if calibration is None:
        a, b = calibration_window_s
        calibration = calibrate(t, dict(rec.quaternions), (t[0] + a, t[0] + b))
    return detect_swaps_calibrated(t, rec.quaternions, calibration, settings)
