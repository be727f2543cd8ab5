"""``strides.csv``: stride length, speed, clearance and foot angles per accepted stride."""

from __future__ import annotations

import os

import numpy as np

from .table import write_table

#: the columns of strides.csv, in order
STRIDE_COLUMNS = (
    "side",
    "start",
    "end",
    "stride_length_m",
    "speed_m_s",
    "clearance_m",
    "foot_angle_hs_deg",
    "foot_angle_to_deg",
)
_FIELDS = STRIDE_COLUMNS[3:]


def write_strides(path: str | os.PathLike, strides: dict) -> int:
    """Write side -> :class:`~gaitdash.core.trajectory.StrideParameters` as ``strides.csv``.

    One row per stride, sorted by start time (heel strike, s; ties by side in the order
    given); missing values are empty cells. Returns the number of rows.
    """
    sides: list[str] = []
    cols: dict[str, list] = {k: [] for k in ("start", "end", *_FIELDS)}
    for side, sp in strides.items():
        sides += [side] * len(sp)
        cols["start"].append(sp.start_s)
        cols["end"].append(sp.end_s)
        for k in _FIELDS:
            cols[k].append(getattr(sp, k))
    cat = {k: np.concatenate(v) if v else np.empty(0) for k, v in cols.items()}
    order = np.argsort(cat["start"], kind="stable")
    write_table(
        path,
        {"side": np.array(sides, dtype=object)[order], **{k: v[order] for k, v in cat.items()}},
        decimals={
            "start": 6,
            "end": 6,
            "stride_length_m": 4,
            "speed_m_s": 4,
            "clearance_m": 4,
            "foot_angle_hs_deg": 2,
            "foot_angle_to_deg": 2,
        },
    )
    return int(order.size)
