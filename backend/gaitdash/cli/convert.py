"""``gaitdash convert``: device and OpenSim files to the recording CSV contract.

    gaitdash convert xsens FILE... --map ID=SEGMENT[,...] --out REC.csv [--sampling-rate-hz HZ]
    gaitdash convert opensim-sto FILE --out REC.csv [--map NAME=SEGMENT,...] [--ground y-up|z-up]

Nothing is written unless the whole conversion succeeds (the recording is written under a
temporary name and renamed). Notes (samples dropped, columns ignored, a pelvis sensor that
does not look upright) go to standard error; the summary line to standard output.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..core.rotations import to_wxyz

#: the pelvis sensor's x axis should be near vertical at the start (sensors worn x up)
_UPRIGHT_CHECK_S = 1.0
_UPRIGHT_LIMIT_DEG = 45.0


def _note(message: str) -> None:
    print(f"note: {message}", file=sys.stderr)


def _check_out(out: str, inputs) -> Path:
    from ..core.errors import RecordingError

    path = Path(out)
    if path.is_dir():
        raise RecordingError(f"--out {out} is a folder; give the recording file to write")
    if not path.parent.is_dir():
        raise RecordingError(f"--out {out}: the folder {path.parent} does not exist")
    for p in inputs:
        try:
            if Path(p).resolve() == path.resolve():
                raise RecordingError(f"--out {out} is one of the input files")
        except OSError:
            pass
    return path


def pelvis_tilt_deg(rec, seconds: float = _UPRIGHT_CHECK_S) -> float | None:
    """Angle (degrees) of the pelvis sensor's x axis from vertical, averaged over the start."""
    import numpy as np

    from ..core.rotations import from_wxyz

    q = rec.quaternions.get("pelvis")
    if q is None:
        return None
    sel = rec.time_s <= rec.time_s[0] + seconds
    x = from_wxyz(q[sel]).apply([1.0, 0.0, 0.0]).mean(axis=0)
    return float(np.degrees(np.arccos(np.clip(x[2] / np.linalg.norm(x), -1.0, 1.0))))


#: the pelvis sensor axis pointing forward -> turn of the sensor frame about its x axis (deg)
#: that makes z point backward, as the method needs (x stays up)
PELVIS_FORWARD_TURN_DEG = {"-z": 0.0, "z": 180.0, "y": 90.0, "-y": -90.0}


def turn_pelvis_frame(rec, forward_axis: str):
    """A copy of ``rec`` whose pelvis sensor frame is turned about its x axis so that the axis
    ``forward_axis`` (which points forward on the subject) becomes ``-z`` (z backward).

    ``q' = q ⊗ rot(θ, x)``; the pelvis gyroscope and accelerometer are re-expressed in the
    turned frame (``v' = rot(θ, x)ᵀ v``). ``"-z"`` returns ``rec`` unchanged.
    """
    from dataclasses import replace

    import numpy as np

    from ..core.rotations import axis_angle, quat_multiply

    theta = PELVIS_FORWARD_TURN_DEG[forward_axis]
    if not theta:
        return rec
    turn = axis_angle([1.0, 0.0, 0.0], np.radians(theta))
    q_turn = to_wxyz(turn, canonical=False)
    m_t = turn.as_matrix().T
    quaternions, gyro, acc = dict(rec.quaternions), dict(rec.gyro), dict(rec.acc)
    if "pelvis" in quaternions:
        quaternions["pelvis"] = quat_multiply(quaternions["pelvis"], q_turn)
    for signals in (gyro, acc):
        if "pelvis" in signals:
            signals["pelvis"] = signals["pelvis"] @ m_t.T
    return replace(rec, quaternions=quaternions, gyro=gyro, acc=acc)


def pelvis_faces_forward(rec) -> float | None:
    """How strongly the data say the pelvis sensor's z axis points forward, -1..1, or None.

    At the fast peaks of shank (or foot) rotation, mid-swing, the segment turns about the
    subject's mediolateral axis, pointing to the subject's right for both legs; the pelvis
    sensor's y axis should point left (z backward). Returns the median cosine between the
    pelvis y axis and that rotation axis over the fastest horizontal rotations: near -1 as
    expected, near +1 when the pelvis sensor faces the other way. None without the data.
    """
    import numpy as np

    from ..core.rotations import from_wxyz

    if "pelvis" not in rec.quaternions or rec.n_samples < 10:
        return None
    pelvis = from_wxyz(rec.quaternions["pelvis"])
    dt = np.diff(rec.time_s)
    cosines = []
    for seg in ("shank", "foot"):
        for side in ("right", "left"):
            q = rec.quaternions.get(f"{side}_{seg}")
            if q is None:
                continue
            r = from_wxyz(q)
            w = (r[1:] * r[:-1].inv()).as_rotvec() / dt[:, None]  # global angular velocity
            speed = np.linalg.norm(w, axis=1)
            ok = (speed > 3.0) & (np.abs(w[:, 2]) < 0.5 * speed) & (dt < 0.1)
            if np.count_nonzero(ok) < 10:
                continue
            k = np.flatnonzero(ok)
            k = k[speed[k] >= np.quantile(speed[k], 0.5)]
            y = pelvis[k].apply([0.0, 1.0, 0.0])
            cosines.append(np.einsum("ij,ij->i", y, w[k] / speed[k, None]))
        if cosines:
            break
    if not cosines:
        return None
    return float(np.median(np.concatenate(cosines)))


def _pelvis_notes(rec, forward_axis: str) -> None:
    tilt = pelvis_tilt_deg(rec)
    if tilt is not None and tilt > _UPRIGHT_LIMIT_DEG:
        return  # reported separately
    score = pelvis_faces_forward(rec)
    if score is not None and score > 0.5:
        _note(
            f"in walking the pelvis sensor's z axis seems to point forward (score {score:+.2f}; "
            "gaitdash needs it pointing backward): if so, convert again with "
            f"--pelvis-forward {'z' if forward_axis == '-z' else '-z'}"
        )
    if "pelvis" not in rec.quaternions:
        _note("no pelvis orientation: gaitdash analyze needs one (gaitdash events does not)")


def _summary(rec, out: Path) -> str:
    raw = [s for s in rec.all_sensors if s not in rec.quaternions]
    kinds = []
    if rec.gyro:
        kinds.append("gyroscope")
    if rec.acc:
        kinds.append("accelerometer")
    extra = f", with {' and '.join(kinds)}" if kinds else ""
    only = f" ({', '.join(raw)} without orientation)" if raw else ""
    n = len(rec.all_sensors)
    return (
        f"wrote {rec.n_samples} samples of {n} sensor{'s' if n != 1 else ''}{only}{extra} "
        f"({rec.duration_s:.2f} s at {rec.sampling_rate_hz:.4g} Hz) to {out}"
    )


def cmd_convert_xsens(args) -> int:
    from ..formats.recording_csv import write_recording
    from ..formats.xsens import convert_xsens, parse_sensor_map

    out = _check_out(args.out, args.files)
    mapping = parse_sensor_map(args.map)
    result = convert_xsens(args.files, mapping, sampling_rate_hz=args.sampling_rate_hz)
    rec = turn_pelvis_frame(result.recording, args.pelvis_forward)
    comments = dict(result.comments)
    if args.pelvis_forward != "-z":
        comments["pelvis_frame_turned"] = _turn_comment(args.pelvis_forward)
    for n in result.notes:
        _note(n)
    tilt = pelvis_tilt_deg(rec)
    if tilt is not None and tilt > _UPRIGHT_LIMIT_DEG:
        _note(
            f"the pelvis sensor's x axis is {tilt:.0f}° from vertical in the first "
            f"{_UPRIGHT_CHECK_S:g} s (it should be near vertical when standing): check --map"
        )
    _pelvis_notes(rec, args.pelvis_forward)
    write_recording(out, rec, comments=comments)
    print(_summary(rec, out))
    return 0


def cmd_convert_opensim(args) -> int:
    from ..core.segments import SENSORS
    from ..formats.opensim import read_opensim_sto
    from ..formats.recording_csv import write_recording
    from ..formats.xsens import parse_sensor_map

    out = _check_out(args.out, [args.file])
    mapping = parse_sensor_map(args.map, what="column name") if args.map else None
    result = read_opensim_sto(args.file, mapping, ground=args.ground)
    rec = turn_pelvis_frame(result.recording, args.pelvis_forward)
    if result.ignored:
        _note(
            f"ignored column{'s' if len(result.ignored) > 1 else ''} "
            f"{', '.join(result.ignored)} (not mapped to a gaitdash sensor)"
        )
    tilt = pelvis_tilt_deg(rec)
    if tilt is not None and tilt > _UPRIGHT_LIMIT_DEG:
        other = "z-up" if args.ground == "y-up" else "y-up"
        _note(
            f"with --ground {args.ground} the pelvis sensor's x axis is {tilt:.0f}° from "
            f"vertical in the first {_UPRIGHT_CHECK_S:g} s; if the table is in a {other} frame "
            f"(OpenSense tables before their sensor-to-OpenSim rotation are z-up), "
            f"use --ground {other}"
        )
    _pelvis_notes(rec, args.pelvis_forward)
    comments = {
        "source": f"OpenSim quaternion table {Path(args.file).name}",
        "opensim_ground": args.ground
        + (" (rotated +90 deg about x to z up)" if args.ground == "y-up" else " (as is)"),
        "opensim_columns": ", ".join(
            f"{s}={c}"
            for s, c in sorted(
                ((s, c) for c, s in result.columns.items()), key=lambda sc: SENSORS.index(sc[0])
            )
        ),
    }
    if "DataRate" in result.header:
        comments["opensim_data_rate"] = result.header["DataRate"]
    if args.pelvis_forward != "-z":
        comments["pelvis_frame_turned"] = _turn_comment(args.pelvis_forward)
    write_recording(out, rec, comments=comments)
    print(_summary(rec, out))
    return 0


def _turn_comment(axis: str) -> str:
    return (
        f"{PELVIS_FORWARD_TURN_DEG[axis]:g} deg about its x axis (--pelvis-forward {axis}: "
        "the sensor's z now points backward)"
    )


def _add_pelvis_forward(p) -> None:
    p.add_argument(
        "--pelvis-forward",
        choices=tuple(PELVIS_FORWARD_TURN_DEG),
        default="-z",
        metavar="AXIS",
        help="the pelvis sensor axis that points forward on the subject: -z (the "
        "method's mounting, default), z, y or -y (write --pelvis-forward=-y for "
        "a negative axis); the recording's pelvis frame is turned about x so "
        "that z points backward",
    )


def register(sub) -> None:
    """Add ``gaitdash convert xsens`` and ``gaitdash convert opensim-sto``."""
    p = sub.add_parser(
        "convert",
        help="convert device exports to a recording CSV",
        description="Convert device or OpenSim files to the recording CSV.",
    )
    kinds = p.add_subparsers(dest="format", required=True, metavar="FORMAT")

    x = kinds.add_parser(
        "xsens",
        help="Xsens MT Manager text exports, one file per sensor",
        description="Xsens MT Manager text exports (one file per sensor, the device ID is the "
        "8-hex-digit suffix of the file name) to one recording CSV. Only samples "
        "present in every file are kept.",
    )
    x.add_argument("files", nargs="+", metavar="FILE", help="the exports (.txt), one per sensor")
    x.add_argument(
        "--map",
        action="append",
        required=True,
        metavar="ID=SEGMENT[,...]",
        help="device ID to sensor name, e.g. 00B42279=pelvis,00B4227C=right_thigh "
        "(every FILE must be mapped; may be repeated)",
    )
    x.add_argument("--out", required=True, help="recording CSV to write")
    x.add_argument(
        "--sampling-rate-hz",
        "--rate-hz",  # its name before 0.2.0
        dest="sampling_rate_hz",
        type=float,
        default=None,
        help="samples per second, for files whose header gives no update rate",
    )
    _add_pelvis_forward(x)
    x.set_defaults(func=cmd_convert_xsens)

    o = kinds.add_parser(
        "opensim-sto",
        help="an OpenSim quaternion table (.sto)",
        description="An OpenSim quaternion table (DataType=Quaternion) to a recording CSV. "
        "OpenSense names (pelvis_imu, femur_r_imu, tibia_r_imu, calcn_r_imu and "
        "_l_) are mapped by default; other columns are ignored.",
    )
    o.add_argument("file", metavar="FILE")
    o.add_argument("--out", required=True, help="recording CSV to write")
    o.add_argument(
        "--map",
        action="append",
        default=None,
        metavar="NAME=SEGMENT[,...]",
        help="column name to sensor name (replaces the OpenSense default)",
    )
    o.add_argument(
        "--ground",
        choices=("y-up", "z-up"),
        default="y-up",
        help="the table's ground frame: y-up (OpenSim, rotated to z up; default) "
        "or z-up (taken as is, e.g. OpenSense tables in the Xsens frame)",
    )
    _add_pelvis_forward(o)
    o.set_defaults(func=cmd_convert_opensim)
