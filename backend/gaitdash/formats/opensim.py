"""OpenSim quaternion tables (``.sto``, ``DataType=Quaternion``) to and from a :class:`Recording`.

A table looks like::

    DataRate=100.000000
    DataType=Quaternion
    version=3
    OpenSimVersion=4.1
    endheader
    time<TAB>pelvis_imu<TAB>femur_r_imu<TAB>...
    0<TAB>0.4559,0.5390,-0.6056,0.3670<TAB>...

Header lines up to ``endheader`` (``key=value``; a first line without ``=`` is the table's
name), then a tab-separated row of column names starting with ``time``, then one row per
sample: the time in seconds and per column one quaternion ``w,x,y,z`` (scalar first,
sensor to ground).

Column names: the OpenSense IMU names are mapped by default (:data:`OPENSENSE_NAMES`,
``pelvis_imu`` -> ``pelvis``, ``femur_r_imu`` -> ``right_thigh``, ``tibia_r_imu`` ->
``right_shank``, ``calcn_r_imu`` -> ``right_foot``, ``_l_`` -> ``left_...``), and so are
columns already named like gaitdash sensors; other columns (``torso_imu``, ...) are ignored.
An explicit map replaces the default.

Ground frame: OpenSim's ground has **y up**; gaitdash's global frame has **z up**. Reading
with ``ground="y-up"`` (the default) turns the ground by +90° about x, ``v_z-up =
R_x(90°) v_y-up``, i.e. ``q_z-up = q_x90 ⊗ q_y-up`` with ``q_x90 = (cos 45°, sin 45°, 0, 0)``;
the writer applies the inverse. ``ground="z-up"`` takes the table as it is (e.g. tables still
in the Xsens world frame, as OpenSense writes them before its ``sensor_to_opensim_rotations``).
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core.errors import RecordingError
from ..core.recording import Recording
from ..core.rotations import quat_multiply
from ..core.segments import SENSORS
from .files import Source, Target, read_bytes, source_name
from .table import write_rows

__all__ = [
    "GROUNDS",
    "OPENSENSE_NAMES",
    "StoConversion",
    "read_opensim_sto",
    "write_opensim_sto",
]

#: OpenSense IMU frame names -> gaitdash sensors (the default map)
OPENSENSE_NAMES = {
    "pelvis_imu": "pelvis",
    "femur_r_imu": "right_thigh",
    "tibia_r_imu": "right_shank",
    "calcn_r_imu": "right_foot",
    "femur_l_imu": "left_thigh",
    "tibia_l_imu": "left_shank",
    "calcn_l_imu": "left_foot",
}
GROUNDS = ("y-up", "z-up")
#: +90° about x: takes a y-up ground to the z-up global frame (v_z = R_x(90°) v_y)
Y_UP_TO_Z_UP = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
QUATERNION_DECIMALS = 10
TIME_DECIMALS = 6


@dataclass(frozen=True)
class StoConversion:
    """What :func:`read_opensim_sto` found: the recording, the columns used and ignored."""

    recording: Recording
    columns: dict[str, str]  #: table column -> sensor, for the columns used
    ignored: list[str]  #: table columns not used
    header: dict[str, str]  #: the ``key=value`` header lines


def _ground(ground: str) -> str:
    if ground not in GROUNDS:
        raise RecordingError(f"ground must be one of {', '.join(GROUNDS)}, got '{ground}'")
    return ground


def read_opensim_sto(
    path: Source,
    sensor_map: Mapping[str, str] | None = None,
    ground: str = "y-up",
    *,
    name: str | None = None,
) -> StoConversion:
    """Read an OpenSim quaternion table into a validated :class:`Recording` (pelvis optional).

    ``sensor_map`` maps column names to sensor names (default: :data:`OPENSENSE_NAMES` and
    the gaitdash names themselves; with an explicit map every name in it must be a column).
    ``ground``: ``"y-up"`` (OpenSim's convention, rotated to z up) or ``"z-up"`` (as is).
    ``path``: a path or a file object opened for reading (binary or text); messages name a
    file object by ``name`` (default: the last part of its own ``name``, else "the file").
    Raises :class:`RecordingError` naming the file, line and column.
    """
    ground = _ground(ground)
    name = source_name(path, name)
    data = _table_text(path, name)
    header, pos, lines_seen = _read_header(data, name)
    columns, header_line, pos = _read_column_names(data, pos, lines_seen, name)
    used = _used_columns(columns, sensor_map, name)
    taken: dict[str, str] = {}
    for c, s in used.items():
        if s in taken:
            raise RecordingError(f"{name}: columns {taken[s]} and {c} both give {s}")
        taken[s] = c
    ignored = [c for c in columns if c not in used]

    # data rows: time and 4 numbers per column
    end = len(data.rstrip(b" \t\r\n"))
    if pos >= end:
        raise RecordingError(f"{name} has column names (line {header_line}) but no data rows")
    body = data[pos:end]
    first_line = header_line + 1
    _check_rows(body, len(columns), name, first_line, columns)
    arr = _read_values(body, columns, used, name, first_line)
    time_s = arr[0].copy()
    quaternions = {}
    for c, s in used.items():
        j = 1 + 4 * columns.index(c)
        q = np.column_stack([arr[j + k] for k in range(4)])
        if ground == "y-up":
            q = quat_multiply(Y_UP_TO_Z_UP, q)
        quaternions[s] = q
    quaternions = {s: quaternions[s] for s in SENSORS if s in quaternions}
    rec = Recording(time_s, quaternions, metadata={})
    # quaternion errors name the sensor; say the column too
    try:
        rec.validate(row_offset=first_line, row_label=f"{name} line", require_pelvis=False)
    except RecordingError as exc:
        msg = str(exc)
        for s, c in taken.items():
            msg = msg.replace(f"the {s} quaternion", f"the {c} quaternion ({s})")
        raise RecordingError(msg) from None
    return StoConversion(rec.normalised(), used, ignored, header)


def _table_text(path: Source, name: str) -> bytes:
    """The table's bytes without a UTF-8 byte-order mark, old Mac line ends made ``\\n``;
    refuses binary files."""
    data = read_bytes(path, "an OpenSim table")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if b"\x00" in data[:65536]:
        raise RecordingError(f"{name} is not a text file; expected an OpenSim .sto table")
    if b"\n" not in data and b"\r" in data:
        data = data.replace(b"\r", b"\n")
    return data


def _read_header(data: bytes, name: str) -> tuple[dict[str, str], int, int]:
    """The ``key=value`` lines up to ``endheader``, the byte offset after it and the lines
    read; refuses a DataType other than Quaternion."""
    lines_seen, pos, header = 0, 0, {}
    while True:
        if pos >= len(data):
            raise RecordingError(f"{name} is not an OpenSim table: no 'endheader' line")
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        lines_seen += 1
        text = data[pos:end].decode("utf-8", "replace").strip()
        pos = end + 1
        if text.lower() == "endheader":
            break
        key, sep, value = text.partition("=")
        if sep and key.strip():
            header[key.strip()] = value.strip()
    data_type = header.get("DataType")
    if data_type is not None and data_type.lower() != "quaternion":
        raise RecordingError(
            f"{name} holds DataType={data_type}, not an orientation table (DataType=Quaternion)"
        )
    return header, pos, lines_seen


def _read_column_names(
    data: bytes, pos: int, lines_seen: int, name: str
) -> tuple[list[str], int, int]:
    """The column names after ``time`` (first non-blank line after the header), that line's
    number (1-based) and the byte offset of the first data row."""
    while True:
        if pos >= len(data):
            raise RecordingError(
                f"{name} has no column names after 'endheader' (line {lines_seen})"
            )
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        lines_seen += 1
        text = data[pos:end].decode("utf-8", "replace").rstrip("\r\n")
        pos = end + 1
        if text.strip():
            break
    header_line = lines_seen
    names = [c.strip() for c in text.split("\t")]
    while names and not names[-1]:
        names.pop()
    if not names or names[0].lower() != "time":
        raise RecordingError(
            f"{name} line {header_line}: the first column must be 'time' (tab-separated), "
            f"found '{names[0] if names else ''}'"
        )
    columns = names[1:]
    seen: set[str] = set()
    for c in columns:
        if not c:
            raise RecordingError(f"{name} line {header_line}: a column has no name")
        if c in seen:
            raise RecordingError(f"{name} line {header_line}: column '{c}' appears twice")
        seen.add(c)
    return columns, header_line, pos


def _used_columns(
    columns: list[str], sensor_map: Mapping[str, str] | None, name: str
) -> dict[str, str]:
    """Which columns become which sensors: the map given, else the OpenSense and gaitdash
    names."""
    if sensor_map:
        unknown = [k for k in sensor_map if k not in columns]
        if unknown:
            raise RecordingError(
                f"--map names {', '.join(unknown)} but {name} has no such column "
                f"(its columns: {', '.join(columns)})"
            )
        unknown_sensors = [v for v in sensor_map.values() if v not in SENSORS]
        if unknown_sensors:
            raise RecordingError(
                f"'{unknown_sensors[0]}' is not a sensor name; expected one of {', '.join(SENSORS)}"
            )
        return {c: sensor_map[c] for c in columns if c in sensor_map}
    default = {**OPENSENSE_NAMES, **{s: s for s in SENSORS}}
    used = {c: default[c] for c in columns if c in default}
    if not used:
        raise RecordingError(
            f"{name} has no OpenSense IMU column ({', '.join(OPENSENSE_NAMES)}); found "
            f"{', '.join(columns) or 'none'}: map them with --map NAME=SEGMENT"
        )
    return used


def _read_values(
    body: bytes, columns: list[str], used: dict[str, str], name: str, first_line: int
) -> dict[int, np.ndarray]:
    """Field index -> float values of the time and the used columns' quaternion fields.

    Tabs become commas for one fast parse; raises at the first missing or non-numeric value.
    """
    n_fields = 1 + 4 * len(columns)
    want = [0] + [1 + 4 * columns.index(c) + k for c in used for k in range(4)]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            frame = pd.read_csv(
                io.BytesIO(body.replace(b"\t", b",")),
                header=None,
                names=range(n_fields),
                usecols=want,
                dtype={i: np.float64 for i in want},
                engine="c",
                index_col=False,
                skip_blank_lines=False,
                encoding="utf-8",
                encoding_errors="replace",
            )
    except (ValueError, UnicodeError, OverflowError):
        raise RecordingError(
            _scan(body, name, first_line, columns, used)
            or f"{name}: the data rows (from line {first_line}) could not be read"
        ) from None
    arr = {i: frame[i].to_numpy(dtype=np.float64) for i in want}
    for i in want:
        bad = np.flatnonzero(np.isnan(arr[i]))
        if bad.size:
            k = int(bad[0])
            what = "time" if i == 0 else columns[(i - 1) // 4]
            raise RecordingError(
                f"{name} line {first_line + k}: the {what} value is missing or not a number"
            )
    return arr


def _check_rows(body: bytes, n_columns: int, name: str, first_line: int, columns) -> None:
    """Every row: n_columns tabs (a trailing one allowed) and 3 commas per cell."""
    b = np.frombuffer(body, dtype=np.uint8)
    ends = np.append(np.flatnonzero(b == 10), b.size)
    tabs = np.concatenate([[0], np.cumsum(b == 9)])
    commas = np.concatenate([[0], np.cumsum(b == 44)])
    per_tabs = np.diff(np.concatenate([[0], tabs[ends]]))
    per_commas = np.diff(np.concatenate([[0], commas[ends]]))
    last = ends - 1
    last = np.where((last > 0) & (b[np.maximum(last, 0)] == 13), last - 1, last)
    trailing = (last >= 0) & (b[np.maximum(last, 0)] == 9)
    ok = ((per_tabs == n_columns) | ((per_tabs == n_columns + 1) & trailing)) & (
        per_commas == 3 * n_columns
    )
    bad = np.flatnonzero(~ok)
    if bad.size:
        k = int(bad[0])
        raw = body.split(b"\n")[k].decode("utf-8", "replace").rstrip("\r")
        if not raw.strip():
            raise RecordingError(
                f"{name} line {first_line + k} is empty; blank lines are only "
                "allowed at the end of the file"
            )
        cells = raw.rstrip("\t").split("\t")
        if len(cells) != n_columns + 1:
            raise RecordingError(
                f"{name} line {first_line + k} has {len(cells)} cells but the "
                f"column names name {n_columns + 1}"
            )
        for c, cell in zip(columns, cells[1:], strict=True):
            if cell.count(",") != 3:
                shown = cell if len(cell) <= 40 else cell[:37] + "..."
                raise RecordingError(
                    f"{name} line {first_line + k}: the {c} cell '{shown}' is "
                    "not a quaternion w,x,y,z"
                )
        raise RecordingError(f"{name} line {first_line + k}: the time cell holds a comma")


def _scan(body: bytes, name: str, first_line: int, columns, used) -> str | None:
    """The first non-numeric value in a used cell, as a message (error path only)."""
    for k, raw in enumerate(body.split(b"\n")):
        cells = raw.decode("utf-8", "replace").rstrip("\r").split("\t")
        checks = [("time", cells[0])] + [
            (c, cells[1 + columns.index(c)]) for c in used if 1 + columns.index(c) < len(cells)
        ]
        for what, cell in checks:
            for v in cell.split(","):
                try:
                    float(v)
                except ValueError:
                    shown = cell if len(cell) <= 40 else cell[:37] + "..."
                    return (
                        f"{name} line {first_line + k}: the {what} value '{shown}' is not a number"
                    )
    return None


def write_opensim_sto(
    path: Target,
    rec: Recording,
    names: Mapping[str, str] | None = None,
    ground: str = "y-up",
) -> None:
    """Write the orientations of ``rec`` as an OpenSim quaternion table.

    ``names`` maps sensor -> column name (default: the OpenSense names of
    :data:`OPENSENSE_NAMES`); only sensors with quaternions are written, in
    :data:`SENSORS` order. ``ground="y-up"`` (default) turns the z-up global frame into
    OpenSim's y-up ground (``q_y-up = q_x90* ⊗ q_z-up``); ``"z-up"`` writes it as is.
    A path is written under a temporary name and renamed when complete; a file object
    (binary or text) is written directly.
    """
    ground = _ground(ground)
    default = {s: c for c, s in OPENSENSE_NAMES.items()}
    names = {**default, **(names or {})}
    sensors = [s for s in SENSORS if s in rec.quaternions]
    if not sensors:
        raise RecordingError("the recording has no orientations to write")
    labels = [names[s] for s in sensors]
    bad = [lab for lab in labels if not lab or any(ch in lab for ch in "\t\r\n,")]
    if bad or len(set(labels)) != len(labels):
        raise ValueError(f"column names must be unique, without tabs, commas or newlines: {labels}")
    to_ground = np.array([Y_UP_TO_Z_UP[0], -Y_UP_TO_Z_UP[1], 0.0, 0.0])  # the inverse
    columns: dict[str, np.ndarray] = {"time": np.asarray(rec.time_s, dtype=np.float64)}
    decimals: dict[str, int] = {"time": TIME_DECIMALS}
    separators: dict[str, bytes] = {"time": b"\t"}
    for s in sensors:
        q = np.asarray(rec.quaternions[s], dtype=np.float64)
        if ground == "y-up":
            q = quat_multiply(to_ground, q)
        for k, comp in enumerate("wxyz"):
            key = f"{s}\x00{comp}"
            columns[key] = q[:, k]
            decimals[key] = QUATERNION_DECIMALS
            separators[key] = b"," if comp != "z" else b"\t"
    sampling_rate_hz = rec.sampling_rate_hz
    preamble = "".join(
        [
            f"DataRate={sampling_rate_hz:.6f}\n" if np.isfinite(sampling_rate_hz) else "",
            "DataType=Quaternion\n",
            "version=3\n",
            "OpenSimVersion=4.1\n",
            "endheader\n",
        ]
    )
    header = "\t".join(["time", *labels]) + "\n"
    write_rows(
        path,
        columns,
        decimals,
        QUATERNION_DECIMALS,
        preamble,
        separators=separators,
        header=header,
        atomic=True,
    )
