"""``gaitdash events``: heel strikes and toe offs of every foot sensor, without a calibration.

    gaitdash events REC --out DIR [--source auto|gyro|orientation] [--progress]

Reads a recording CSV in which the pelvis and the leg sensors other than the feet are
optional, and writes ``DIR/events.csv`` (``side,event,time``, the format of ``analyze``)
and, for feet with gyroscope and accelerometer columns, ``DIR/strides.csv`` (stride
length, speed, clearance and foot angles of the accepted heel-strike-to-heel-strike
cycles; see :mod:`gaitdash.core.trajectory`).
Each foot uses its gyroscope columns (``{side}_foot_gx.._gz``, rad/s) when present, else
its orientation; the sagittal axis is estimated from the walking itself, so the sensor may
sit in any orientation (see :mod:`gaitdash.core.foot`).
"""

from __future__ import annotations

import sys
from pathlib import Path

#: below these the estimated axis or its sign is unclear (see ``core.foot.SagittalAxis``)
_MIN_DOMINANCE = 0.5
_MIN_SKEWNESS = 0.1


def cmd_events(args) -> int:
    import numpy as np

    from ..core.foot import recording_foot_events
    from ..formats.recording_csv import read_recording
    from ..formats.table import write_table
    from . import Progress

    progress = Progress(args.progress or sys.stderr.isatty())
    rec = read_recording(args.recording, require_pelvis=False)
    progress(
        f"read {rec.n_samples} samples of {len(rec.all_sensors)} sensors "
        f"({rec.duration_s:.1f} s at {rec.sampling_rate_hz:.0f} Hz)"
    )
    feet = recording_foot_events(rec, source=args.source)
    progress("events detected")

    sides, names, times = [], [], []
    for side, fe in feet.items():
        for name, t in (("heel_strike", fe.events.heel_strike_s), ("toe_off", fe.events.toe_off_s)):
            sides += [side] * t.size
            names += [name] * t.size
            times.append(t)
    t_all = np.concatenate(times)
    order = np.argsort(t_all, kind="stable")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "events.csv"
    write_table(
        path,
        {
            "side": np.array(sides, dtype=object)[order],
            "event": np.array(names, dtype=object)[order],
            "time": t_all[order],
        },
        decimals=6,
    )
    progress(f"wrote {path}")

    parts = []
    for side, fe in feet.items():
        ev = fe.events
        how = f"{fe.source}, axis {'estimated' if fe.estimated else 'given'}"
        parts.append(
            f"{side}: {ev.heel_strike_s.size} heel strikes, {ev.toe_off_s.size} toe offs ({how})"
        )
        if ev.heel_strike_s.size == 0:
            print(f"warning: {side} foot: no walking found", file=sys.stderr)
        elif fe.estimated and (fe.dominance < _MIN_DOMINANCE or -fe.skewness < _MIN_SKEWNESS):
            print(
                f"warning: {side} foot: the sagittal axis is unclear (dominant rotation "
                f"{100 * fe.dominance:.0f} % of the total, pitch skewness {fe.skewness:.2f}); "
                "check the events",
                file=sys.stderr,
            )
    print(f"events of {args.recording}: " + "; ".join(parts))
    print(f"events in {path.resolve()}")

    from ..core.cycles import segment_cycles
    from ..core.trajectory import recording_strides
    from .strides import write_stride_file

    cycles = {
        side: segment_cycles(side, rec.time_s, fe.events.heel_strike_idx, fe.events.toe_off_idx)
        for side, fe in feet.items()
    }
    toe_offs = {side: fe.events.toe_off_idx for side, fe in feet.items()}
    strides, why = recording_strides(rec, cycles, toe_offs)
    print(write_stride_file(strides, why, cycles, out))
    return 0


def register(sub) -> None:
    """Add this module's commands to the ``gaitdash`` parser."""
    p = sub.add_parser(
        "events", help="heel strikes and toe offs of the foot sensors (no calibration needed)"
    )
    p.add_argument("recording", help="recording CSV; pelvis and other leg sensors optional")
    p.add_argument("--out", required=True, help="folder for events.csv (and strides.csv)")
    p.add_argument(
        "--source",
        choices=("auto", "gyro", "orientation"),
        default="auto",
        help="angular velocity from the gyroscope columns or the orientation "
        "(auto: the gyroscope when present)",
    )
    p.add_argument("--progress", action="store_true", help="print stage messages on stderr")
    p.set_defaults(func=cmd_events)
