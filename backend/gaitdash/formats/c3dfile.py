"""A trial's joint angles and gait events as a C3D file, named as Vicon Plug-in Gait does.

Written and read with the pure-Python ``c3d`` package. Points: ``LHipAngles``,
``LKneeAngles``, ``LAnkleAngles``, ``RHipAngles``, ``RKneeAngles``, ``RAnkleAngles`` (the
sides analysed), each frame's X, Y, Z = sagittal, frontal, transverse angle in degrees,
listed in ``POINT:ANGLES`` with ``POINT:ANGLE_UNITS = deg`` as Plug-in Gait files have them.
A sample whose three angles are not all finite is written as invalid (residual -1).

**Signs: Plug-in Gait's**, so that tools which read Plug-in Gait C3D files plot the curves
the way they expect. Names, components and signs are the angle catalogue's
(:mod:`gaitdash.core.angle_catalogue`): gaitdash reports abduction (knee: valgus) and ankle
eversion positive; Plug-in Gait reports adduction (knee: varus) and ankle inversion
positive, so the frontal (Y) component is negated for all three joints. X (flexion, knee
flexion, dorsiflexion) and Z (internal rotation) keep their sign. The file says so itself:
``POINT:ANGLE_SIGNS`` holds one sentence per written point and component, e.g.
``RKneeAngles Y: adduction (varus) + (gaitdash knee_abduction negated)``. Both sides read
alike (the left's frontal and transverse angles are already mirrored by gaitdash, as in
Plug-in Gait). Angles stay referenced to the standing calibration, as the sensors give
them; marker-based Plug-in Gait angles are absolute, so a constant offset between the
two is expected.

A pooled session (:func:`mean_cycle_c3d`) is its mean gait cycle per side: 101 frames at
100 Hz, so frame k is k % of the cycle and an event's time in seconds is its % / 100.

Events: ``EVENT:LABELS`` ``Foot Strike`` / ``Foot Off``, ``EVENT:CONTEXTS`` ``Left`` /
``Right``, ``EVENT:TIMES`` as (minutes, seconds) pairs with minutes 0: seconds from the
first frame (frame 1 is time 0, the first sample of the walk).

A trial's samples are put on a uniform grid (:func:`trial_c3d`): frame k is (k - 1) / rate
seconds after frame 1 whatever the samples' clock, and a frame without a sample (a sensor
dropout, the pause between a calibration and its walk) is invalid, so that the events,
which are the analysis's own heel strike and toe off times, fall on the frames of those
samples in every reader.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..core.angle_catalogue import BY_PLANE, JOINTS, Angle
from ..core.angle_catalogue import PLANES as _PLANE_NAMES

__all__ = [
    "POINT_NAMES",
    "C3DEvent",
    "frame_grid",
    "mean_cycle_c3d",
    "read_c3d_angles",
    "trial_c3d",
    "write_c3d_angles",
]

#: joint -> its angles for X (sagittal), Y (frontal), Z (transverse), from the catalogue
JOINT_COMPONENTS: dict[str, tuple[Angle, Angle, Angle]] = {
    joint: tuple(BY_PLANE[(joint, plane)] for plane in _PLANE_NAMES)  # type: ignore[misc]
    for joint in JOINTS
}
#: (side, joint) -> Plug-in Gait point label
POINT_NAMES = {
    (side, joint): JOINT_COMPONENTS[joint][0].pig_point(side)
    for side in ("left", "right")
    for joint in JOINTS
}
#: joint -> gaitdash angle names for X (sagittal), Y (frontal), Z (transverse)
PLANES = {joint: tuple(a.id for a in angles) for joint, angles in JOINT_COMPONENTS.items()}
#: gaitdash sign -> Plug-in Gait sign, per component (X, Y, Z): the same for every joint
PIG_SIGN = tuple(float(JOINT_COMPONENTS["hip"][k].pig_sign) for k in range(3))
if any(tuple(a.pig_sign for a in c) != PIG_SIGN for c in JOINT_COMPONENTS.values()):
    raise RuntimeError(
        "angle catalogue: Plug-in Gait signs differ between joints"
    )  # pragma: no cover
EVENT_LABELS = {"heel_strike": "Foot Strike", "toe_off": "Foot Off"}


@dataclass(frozen=True)
class C3DEvent:
    context: str  # "Left" | "Right"
    label: str  # "Foot Strike" | "Foot Off"
    time_s: float


def _strings(values: Sequence[str]) -> tuple[bytes, list[int]]:
    width = max([1, *(len(v) for v in values)])
    data = "".join(v.ljust(width) for v in values).encode("ascii")
    return data, [width, len(values)]


def _sign_sentence(label: str, a: Angle) -> str:
    """``RKneeAngles Y: adduction (varus) + (gaitdash knee_abduction negated)``."""
    how = "negated" if a.pig_sign < 0 else "as is"
    return f"{label} {a.pig_component}: {a.pig_positive} + (gaitdash {a.id} {how})"


def write_c3d_angles(
    angles: Mapping[str, np.ndarray],
    sampling_rate_hz: float,
    events: Sequence[C3DEvent] = (),
    description: str = "gaitdash joint angles",
) -> bytes:
    """A C3D file (bytes) of ``angles`` (gaitdash names, e.g. ``right_knee_flexion``, one
    value per frame at ``sampling_rate_hz`` frames per second, degrees) and ``events``
    (times from the first frame)."""
    import c3d

    points: list[tuple[str, np.ndarray]] = []
    signs: list[str] = []  # POINT:ANGLE_SIGNS, one per written point and component
    for (side, joint), label in POINT_NAMES.items():
        components = JOINT_COMPONENTS[joint]
        names = [f"{side}_{a.id}" for a in components]
        if not all(n in angles for n in names):
            continue
        xyz = np.column_stack(
            [
                np.asarray(angles[n], float) * a.pig_sign
                for n, a in zip(names, components, strict=True)
            ]
        )
        points.append((label, xyz))
        signs += [_sign_sentence(label, a) for a in components]
    if not points:
        raise ValueError("no complete joint (three angles of one side) to write")
    n = points[0][1].shape[0]
    if n == 0 or any(p.shape[0] != n for _, p in points):
        raise ValueError("the angles must have one and the same number of frames")
    w = c3d.Writer(point_rate=float(sampling_rate_hz), point_units="mm  ")
    w.set_point_labels([label for label, _ in points])
    pg = w.point_group
    desc, dims = _strings(
        [f"{label} (deg; X sagittal, Y frontal, Z transverse)" for label, _ in points]
    )
    pg.add_param(
        "DESCRIPTIONS", desc="Point descriptions", bytes_per_element=-1, bytes=desc, dimensions=dims
    )
    lab, dims = _strings([label for label, _ in points])
    pg.add_param(
        "ANGLES", desc="Angle point labels", bytes_per_element=-1, bytes=lab, dimensions=dims
    )
    pg.add_str("ANGLE_UNITS", "Units of the angle points", "deg", 3)
    sgn, dims = _strings(signs)
    pg.add_param(
        "ANGLE_SIGNS",
        desc="Positive direction of each angle component",
        bytes_per_element=-1,
        bytes=sgn,
        dimensions=dims,
    )
    if events:
        eg = w.get_create("EVENT")
        eg.add("USED", "Number of events", 2, "<h", len(events))
        ctx, dims = _strings([e.context for e in events])
        eg.add_param(
            "CONTEXTS", desc="Event contexts", bytes_per_element=-1, bytes=ctx, dimensions=dims
        )
        lab, dims = _strings([e.label for e in events])
        eg.add_param(
            "LABELS", desc="Event labels", bytes_per_element=-1, bytes=lab, dimensions=dims
        )
        times = np.zeros((len(events), 2), np.float32)  # (minutes, seconds) per event
        times[:, 1] = [e.time_s for e in events]
        eg.add_param(
            "TIMES",
            desc="Event times (minutes, seconds)",
            bytes_per_element=4,
            bytes=times.astype("<f4").tobytes(),
            dimensions=[2, len(events)],
        )
        dsc, dims = _strings([description[:32]] * len(events))
        eg.add_param(
            "DESCRIPTIONS",
            desc="Event descriptions",
            bytes_per_element=-1,
            bytes=dsc,
            dimensions=dims,
        )
        eg.add_array("ICON_IDS", "Event icons", np.zeros(len(events), "<i2"))
        eg.add_array("GENERIC_FLAGS", "Generic event flags", np.zeros(len(events), "<i2"))
    frames = np.zeros((n, len(points), 5), np.float32)
    for j, (_, xyz) in enumerate(points):
        ok = np.asarray(np.isfinite(xyz).all(axis=1), bool)
        frames[:, j, :3] = np.where(ok[:, None], xyz, 0.0)
        frames[:, j, 3] = np.where(ok, 0.0, -1.0)  # residual: -1 marks an invalid sample
    empty = np.zeros((0, 0), np.float32)
    w.add_frames([(frames[i], empty) for i in range(n)])
    buf = io.BytesIO()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "No analog data found": none meant
        w.write(buf)
    return buf.getvalue()


def read_c3d_angles(
    data: bytes,
) -> tuple[float, dict[str, np.ndarray], list[C3DEvent]]:
    """Read a file written by :func:`write_c3d_angles`: rate (Hz), ``{label: (n, 3)}``
    (invalid samples NaN, Plug-in Gait signs as written), events."""
    import warnings

    import c3d

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "No analog data found": none written
        return _read(c3d.Reader(io.BytesIO(data)))


def _read(r) -> tuple[float, dict[str, np.ndarray], list[C3DEvent]]:
    labels = [s.strip() for s in r.point_labels]
    frames = np.array([p for _, p, _ in r.read_frames(copy=True)], np.float64)
    out = {}
    for j, label in enumerate(labels):
        xyz = frames[:, j, :3].copy()
        xyz[frames[:, j, 3] < 0] = np.nan
        out[label] = xyz
    events: list[C3DEvent] = []
    used = r.get("EVENT:USED")
    if used is not None and used.int16_value > 0:
        ctx = [s.strip() for s in r.get("EVENT:CONTEXTS").string_array]
        lab = [s.strip() for s in r.get("EVENT:LABELS").string_array]
        t = np.asarray(r.get("EVENT:TIMES").float_array, float).reshape(-1, 2)
        events = [
            C3DEvent(c, label, float(m * 60.0 + s))
            for c, label, (m, s) in zip(ctx, lab, t, strict=True)
        ]
    return float(r.point_rate), out, events


def frame_grid(time_s: np.ndarray) -> tuple[float, np.ndarray, int]:
    """A uniform frame grid for samples at ``time_s`` (seconds, any origin, increasing,
    with gaps where rows were left out or the recording paused): the rate (Hz, from the
    median sample interval), each sample's frame index (0 = the first sample) and the
    number of frames (the last sample's frame + 1)."""
    t = np.asarray(time_s, float)
    if t.size < 2:
        raise ValueError("too few samples for a C3D file")
    dt = np.diff(t)
    dt = dt[dt > 0]
    if dt.size == 0:
        raise ValueError("the samples have no time between them")
    sampling_rate_hz = round(float(1.0 / np.median(dt)), 6)
    idx = np.rint((t - t[0]) * sampling_rate_hz).astype(np.int64)
    return sampling_rate_hz, idx, int(idx[-1]) + 1


def trial_c3d(
    time_s: np.ndarray,
    angles: Mapping[str, np.ndarray],
    sides: Mapping,
    start_s: float | None = None,
) -> bytes:
    """The C3D of an analysed trial: ``time_s`` and ``angles`` as ``AnalysisResult`` has
    them, ``sides``: ``{side: result}`` with ``.events.heel_strike_s`` / ``.toe_off_s``.

    The samples are put on a uniform frame grid at the samples' rate (:func:`frame_grid`):
    frame 1 is the first sample at or after ``start_s`` (the walk's start on the
    analysis's clock; None: the first sample), each sample goes to the frame nearest its
    time, and frames without a sample (a dropout, a pause, the time between a calibration
    and its walk) are invalid (residual -1), so that frame k is always (k - 1) / rate
    seconds after frame 1. Event times are seconds from frame 1, the analysis's own heel
    strike and toe off times; an event before ``start_s`` moves frame 1 back to it, so
    that every event lies inside the frames."""
    t = np.asarray(time_s, float)
    ev: list[tuple[str, str, float]] = []
    for side, r in sides.items():
        for name, times in (
            ("heel_strike", r.events.heel_strike_s),
            ("toe_off", r.events.toe_off_s),
        ):
            ev += [(side.capitalize(), EVENT_LABELS[name], float(x)) for x in np.asarray(times)]
    keep = np.ones(t.size, bool)
    if start_s is not None and t.size:
        first = min([float(start_s), *(x for _, _, x in ev)])
        keep = t >= first - 1e-9
    t = t[keep]
    sampling_rate_hz, idx, n = frame_grid(t)
    # several samples on one frame (clock jitter): the first one is kept
    frames, first_sample = np.unique(idx, return_index=True)
    gridded: dict[str, np.ndarray] = {}
    for name, v in angles.items():
        col = np.full(n, np.nan)
        col[frames] = np.asarray(v, float)[keep][first_sample]
        gridded[name] = col
    t_first = float(t[0])
    events = sorted((C3DEvent(c, label, x - t_first) for c, label, x in ev), key=lambda e: e.time_s)
    last = (n - 1) / sampling_rate_hz
    for e in events:
        if not -0.5 / sampling_rate_hz <= e.time_s <= last + 0.5 / sampling_rate_hz:
            raise ValueError(f"a {e.context} {e.label} at {e.time_s:.3f} s lies outside the frames")
    return write_c3d_angles(gridded, sampling_rate_hz, events)


#: frames of a mean cycle (0..100 % of the gait cycle) and the rate that makes 1 frame 1 %
CYCLE_FRAMES = 101
CYCLE_SAMPLING_RATE_HZ = 100.0


def mean_cycle_c3d(
    curves: Mapping[str, Mapping[str, Sequence[float | None]]],
    toe_off_percent: Mapping[str, float | None],
    description: str = "gaitdash pooled mean cycle",
) -> bytes:
    """A pooled session's mean gait cycle as C3D: ``curves`` ``{side: {angle: 101 means}}``
    (gaitdash angle names without the side, degrees; None for a point without data),
    ``toe_off_percent`` ``{side: mean stance %}``. Frame k is k % of the cycle (100 Hz);
    events: Foot Strike at 0 % and 100 %, Foot Off at the mean toe off, per side."""
    angles: dict[str, np.ndarray] = {}
    events: list[C3DEvent] = []
    for side, by_angle in curves.items():
        for angle, values in by_angle.items():
            if angle.startswith("_"):
                continue
            row = np.array([np.nan if v is None else v for v in values], float)
            if row.shape != (CYCLE_FRAMES,):
                raise ValueError(f"{side} {angle}: expected {CYCLE_FRAMES} points")
            angles[f"{side}_{angle}"] = row
        ctx = side.capitalize()
        events += [C3DEvent(ctx, "Foot Strike", 0.0), C3DEvent(ctx, "Foot Strike", 1.0)]
        stance = toe_off_percent.get(side)
        if stance is not None and np.isfinite(stance):
            events.append(C3DEvent(ctx, "Foot Off", float(stance) / 100.0))
    events.sort(key=lambda e: (e.time_s, e.context))
    return write_c3d_angles(angles, CYCLE_SAMPLING_RATE_HZ, events, description)
