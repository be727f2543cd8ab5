"""Xsens MT Manager text exports (one file per sensor) to a :class:`Recording`.

An export looks like::

    // Start Time: Unknown
    // Update Rate: 100.0Hz
    // Filter Profile: human (46.1)
    PacketCounter<TAB>SampleTimeFine<TAB>...<TAB>Acc_X<TAB>Acc_Y<TAB>Acc_Z<TAB>Mat[1][1]<TAB>Mat[2][1]...
    00472<TAB><TAB>...<TAB>9.414882<TAB>0.727244<TAB>-2.823645<TAB>-0.051582<TAB>...

- ``//`` header lines; the rate comes from ``Update Rate: 100.0Hz`` (older exports:
  ``Sample rate: 120.0Hz``).
- Tab- or comma-separated (decided by the column header row); empty cells are allowed in
  columns that are not used; a trailing separator is tolerated.
- A counter column ``PacketCounter`` (or ``Counter`` in older exports), 16 bits: it wraps
  from 65535 to 0 and is unwrapped here.
- Orientation, sensor to the Xsens global frame (x north/heading, z up): either
  ``Quat_q0..Quat_q3`` (or ``Quat_w, Quat_x, Quat_y, Quat_z``), scalar first, or the nine
  rotation-matrix columns ``Mat[i][j]`` (row i, column j; MT Manager lists them column by
  column). The matrix must be a rotation within :data:`MATRIX_TOLERANCE`. No orientation is
  allowed when gyroscope or accelerometer columns are present (a raw-signal sensor).
- ``Gyr_X..Z`` (rad/s) and ``Acc_X..Z`` (m/s²), sensor frame, are carried when present.

Several files become one recording by :func:`convert_xsens`: each file's device ID (the
8-hex-digit suffix of its name, ``..._00B40B91.txt``) is mapped to a gaitdash sensor name,
the files are aligned on their unwrapped counters, and only the samples present in every
file are kept; ``time = (counter - first common counter) / rate``.

Every error on bad input is a :class:`~gaitdash.core.errors.RecordingError` naming the
file, and where it applies the line (1-based, as an editor shows it) and the column.
"""

from __future__ import annotations

import io
import os
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from ..core.errors import RecordingError
from ..core.recording import Recording
from ..core.rotations import bad_quaternion_rows, to_wxyz
from ..core.segments import SENSORS
from .files import read_bytes

__all__ = [
    "MATRIX_TOLERANCE",
    "XsensConversion",
    "XsensFile",
    "convert_xsens",
    "device_id",
    "parse_sensor_map",
    "read_xsens_file",
]

#: largest |RᵀR − I| element accepted for a ``Mat[i][j]`` orientation (exports have 6 decimals)
MATRIX_TOLERANCE = 1e-3
#: the packet counter is 16 bits
COUNTER_MODULUS = 65536

_COUNTER_NAMES = ("PacketCounter", "Counter")
_QUAT_NAMES = (
    ("Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"),
    ("Quat_w", "Quat_x", "Quat_y", "Quat_z"),
)
_MAT_NAMES = tuple(f"Mat[{i}][{j}]" for j in (1, 2, 3) for i in (1, 2, 3))  # as MT Manager lists
_GYRO_NAMES = ("Gyr_X", "Gyr_Y", "Gyr_Z")
_ACC_NAMES = ("Acc_X", "Acc_Y", "Acc_Z")
_EULER_NAMES = ("Roll", "Pitch", "Yaw")
_RATE = re.compile(
    rb"(?:update|sample|sampling|output)\s*rate\s*[:=]\s*([0-9]*\.?[0-9]+)\s*hz", re.IGNORECASE
)
_ID = re.compile(r"_([0-9A-Fa-f]{8})$")


@dataclass(frozen=True)
class XsensFile:
    """One parsed export: unwrapped counters and the signals found, row by row."""

    path: Path
    device_id: str
    sampling_rate_hz: float | None  #: from the header, None when it names none
    counter: np.ndarray  #: (n,) int64, unwrapped (strictly increasing)
    quaternions: np.ndarray | None  #: (n, 4) scalar-first, sensor to global; None: no orientation
    gyro: np.ndarray | None  #: (n, 3) rad/s
    acc: np.ndarray | None  #: (n, 3) m/s²
    orientation: str  #: "quaternion", "matrix" or "none"
    header: dict[str, str] = field(default_factory=dict)  #: the ``// key: value`` lines
    first_line: int = 0  #: line number of the first data row

    @property
    def n_samples(self) -> int:
        return int(self.counter.size)


@dataclass(frozen=True)
class XsensConversion:
    """The result of :func:`convert_xsens`: the recording, its comment lines, notes for the user."""

    recording: Recording
    comments: dict[str, str]
    notes: list[str]
    files: dict[str, XsensFile]  #: sensor name -> its file


# ---------------------------------------------------------------------------------------------
# the sensor map
# ---------------------------------------------------------------------------------------------


def device_id(path: str | os.PathLike) -> str:
    """The device ID of an export: the 8-hex-digit suffix of its name (upper case), e.g.
    ``00B42279`` for ``MT_012005D6_009-001_00B42279.txt``; a name without one is its own ID
    (the file name without extension, e.g. ``walking_xsens_lowerLeg``)."""
    stem = Path(path).stem
    m = _ID.search(stem)
    return m.group(1).upper() if m else stem


def _key(text: str) -> str:
    """How map keys and device IDs are compared: no leading '_', case-insensitive."""
    return text.strip().lstrip("_").upper()


def parse_sensor_map(specs: str | Iterable[str], what: str = "device ID") -> dict[str, str]:
    """``"ID=SEGMENT,ID=SEGMENT"`` (or several such strings) -> ``{ID: SEGMENT}``.

    SEGMENT must be a gaitdash sensor name; a key or a segment may appear only once.
    Keys keep their spelling; compare them with device IDs case-insensitively.
    """
    if isinstance(specs, str):
        specs = [specs]
    mapping: dict[str, str] = {}
    used: dict[str, str] = {}
    for spec in specs:
        for item in spec.split(","):
            item = item.strip()
            if not item:
                continue
            key, sep, segment = item.partition("=")
            key, segment = key.strip(), segment.strip()
            if not sep or not key or not segment:
                raise RecordingError(
                    f"--map entry '{item}' must look like "
                    f"{what.upper().replace(' ', '_')}=SEGMENT, e.g. 00B42279=pelvis"
                )
            if segment not in SENSORS:
                raise RecordingError(
                    f"--map entry '{item}': '{segment}' is not a sensor name; "
                    f"expected one of {', '.join(SENSORS)}"
                )
            if any(_key(k) == _key(key) for k in mapping):
                raise RecordingError(f"--map names {what} {key} twice")
            if segment in used:
                raise RecordingError(f"--map gives {segment} to both {used[segment]} and {key}")
            mapping[key] = segment
            used[segment] = key
    if not mapping:
        raise RecordingError("--map is empty; give ID=SEGMENT pairs, e.g. 00B42279=pelvis")
    return mapping


# ---------------------------------------------------------------------------------------------
# one file
# ---------------------------------------------------------------------------------------------


def read_xsens_file(path: str | os.PathLike, sampling_rate_hz: float | None = None) -> XsensFile:
    """Parse one MT Manager export (see the module docstring).

    ``sampling_rate_hz`` is used when the header gives no update rate; it must agree with a header
    that does. Raises :class:`RecordingError` naming the file, line and column.
    """
    path = Path(path)
    name = path.name
    data = _export_text(path)
    header, rate_from_header, header_line, column_row, data_start = _read_header(data, name)
    sep = "\t" if "\t" in column_row else ","
    names = [f.strip() for f in column_row.split(sep)]
    while names and not names[-1]:
        names.pop()
    index = {n: i for i, n in enumerate(names) if n}
    counter_name, groups = _column_groups(names, index, name, header_line)
    stated_hz = _update_rate(rate_from_header, sampling_rate_hz, name)

    # data rows
    end = len(data.rstrip(b" \t\r\n"))
    if data_start >= end:
        raise RecordingError(f"{name} has a column header (line {header_line}) but no data rows")
    body = data[data_start:end]
    first_line = header_line + 1
    _check_field_counts(body, sep, len(names), name, first_line, header_line)
    wanted = [counter_name] + [c for cols in groups.values() for c in cols]
    values = _read_values(body, sep, wanted, index, name, first_line)
    _drop_empty_groups(groups, values)
    _check_no_missing(
        body, [counter_name] + [c for g in groups.values() for c in g], values, name, first_line
    )

    counter = _unwrap(values[counter_name], name, counter_name, first_line)
    quaternions, orientation = _orientation(groups, values, counter.size, name, first_line)
    gyro = np.column_stack([values[c] for c in _GYRO_NAMES]) if "gyro" in groups else None
    acc = np.column_stack([values[c] for c in _ACC_NAMES]) if "acc" in groups else None
    for arr, cols in ((gyro, _GYRO_NAMES), (acc, _ACC_NAMES)):
        if arr is not None:
            bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
            if bad.size:
                raise RecordingError(
                    f"{name} line {first_line + int(bad[0])}: a {'/'.join(cols)} value "
                    "is not finite"
                )
    return XsensFile(
        path,
        device_id(path),
        stated_hz,
        counter,
        quaternions,
        gyro,
        acc,
        orientation,
        header,
        first_line,
    )


def _export_text(path: Path) -> bytes:
    """The export's bytes without a UTF-8 byte-order mark; refuses UTF-16 and binary files."""
    data = read_bytes(path, "an Xsens export file")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if data[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in data[:65536]:
        raise RecordingError(
            f"{path.name} is not a text export; export as text (.txt) from MT Manager"
        )
    return data


def _read_header(data: bytes, name: str) -> tuple[dict[str, str], float | None, int, str, int]:
    """The ``//`` lines (and blank lines) before the column names.

    Returns the ``key: value`` pairs, the update rate they give (Hz, None when none), the
    column header's line number (1-based), its text and the byte offset of the first data row.
    """
    pos, line_no = 0, 0
    header: dict[str, str] = {}
    rate_from_header = None
    while True:
        if pos >= len(data):
            raise RecordingError(f"{name} has no column header row (expected PacketCounter, ...)")
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        line_no += 1
        raw = data[pos:end].strip()
        pos = end + 1
        if not raw:
            continue
        if not raw.startswith(b"//"):
            return header, rate_from_header, line_no, raw.decode("utf-8", "replace"), pos
        text = raw[2:].decode("utf-8", "replace").strip()
        key, colon, value = text.partition(":")
        if colon and key.strip():
            header[key.strip()] = value.strip()
        rate_match = _RATE.search(raw)
        if rate_match:
            rate_from_header = float(rate_match.group(1))


def _column_groups(
    names: list[str], index: dict[str, int], name: str, header_line: int
) -> tuple[str, dict[str, tuple[str, ...]]]:
    """The packet-counter column and the signal groups (kind -> its columns) the header has.

    Raises when there is no counter, a group is incomplete or no signal is there at all.
    """
    counter_name = next((c for c in _COUNTER_NAMES if c in index), None)
    if counter_name is None:
        shown = ", ".join(n for n in names[:6] if n) + (", ..." if len(names) > 6 else "")
        raise RecordingError(
            f"{name} is not an Xsens MT Manager export this reader knows: the column header "
            f"(line {header_line}) has no PacketCounter column (found: {shown or 'nothing'})"
        )
    groups: dict[str, tuple[str, ...]] = {}
    quat = next((q for q in _QUAT_NAMES if any(c in index for c in q)), None)
    if quat is not None:
        groups["quaternion"] = quat
    elif any(c in index for c in _MAT_NAMES):
        groups["matrix"] = _MAT_NAMES
    for kind, cols in (("gyro", _GYRO_NAMES), ("acc", _ACC_NAMES)):
        if any(c in index for c in cols):
            groups[kind] = cols
    for kind, group in groups.items():
        missing = [c for c in group if c not in index]
        if missing:
            raise RecordingError(
                f"{name} line {header_line}: incomplete {_KIND_TEXT[kind]} columns: "
                f"{', '.join(missing)} missing"
            )
    if not groups:
        euler = all(c in index for c in _EULER_NAMES)
        raise RecordingError(
            f"{name} has no orientation, gyroscope or accelerometer columns"
            + (
                " (Euler angles Roll/Pitch/Yaw are not supported; export the orientation as "
                "Quaternion or Rotation Matrix)"
                if euler
                else " (expected Quat_q0..Quat_q3 or Mat[1][1]..Mat[3][3], Gyr_X..Z, Acc_X..Z)"
            )
        )
    return counter_name, groups


def _update_rate(rate_from_header: float | None, given_hz: float | None, name: str) -> float | None:
    """The sampling rate (Hz): the header's update rate, else the one given; the two must agree
    when both are."""
    if rate_from_header is not None and given_hz is not None:
        if not _same_rate(rate_from_header, given_hz):
            raise RecordingError(
                f"{name} says Update Rate {rate_from_header:g} Hz "
                f"but --sampling-rate-hz is {given_hz:g}"
            )
    sampling_rate_hz = rate_from_header if rate_from_header is not None else given_hz
    if sampling_rate_hz is not None and not (
        np.isfinite(sampling_rate_hz) and sampling_rate_hz > 0
    ):
        raise RecordingError(
            f"{name}: the update rate {sampling_rate_hz:g} Hz is not a positive number"
        )
    return sampling_rate_hz


def _read_values(
    body: bytes, sep: str, wanted: list[str], index: dict[str, int], name: str, first_line: int
) -> dict[str, np.ndarray]:
    """The ``wanted`` columns of the data rows as float arrays (NaN where a cell is empty)."""
    usecols = [index[c] for c in wanted]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            frame = pd.read_csv(
                io.BytesIO(body),
                sep=sep,
                header=None,
                usecols=usecols,
                dtype={i: np.float64 for i in usecols},
                engine="c",
                index_col=False,
                skip_blank_lines=False,
                skipinitialspace=True,
                encoding="utf-8",
                encoding_errors="replace",
            )
    except (ValueError, UnicodeError, OverflowError):
        raise RecordingError(
            _scan(body, sep, wanted, index, name, first_line)
            or f"{name}: the data rows (from line {first_line}) could not be read"
        ) from None
    return {c: frame[index[c]].to_numpy(dtype=np.float64) for c in wanted}


def _drop_empty_groups(groups: dict[str, tuple[str, ...]], values: dict[str, np.ndarray]) -> None:
    """An optional group that is empty throughout is absent (an orientation only when another
    group remains)."""
    for kind in ("gyro", "acc"):
        if kind in groups and all(np.isnan(values[c]).all() for c in groups[kind]):
            del groups[kind]
    for kind in ("quaternion", "matrix"):
        if (
            kind in groups
            and all(np.isnan(values[c]).all() for c in groups[kind])
            and len(groups) > 1
        ):
            del groups[kind]


def _check_no_missing(
    body: bytes, used: list[str], values: dict[str, np.ndarray], name: str, first_line: int
) -> None:
    """Raise at the first row where a used column has no value."""
    for c in used:
        bad = np.flatnonzero(np.isnan(values[c]))
        if bad.size:
            k = int(bad[0])
            raise RecordingError(
                f"{name} line {first_line + k}: the {c} value is missing"
                + (" (the line is empty)" if _line(body, k).strip() == b"" else "")
            )


def _orientation(
    groups: dict[str, tuple[str, ...]],
    values: dict[str, np.ndarray],
    n: int,
    name: str,
    first_line: int,
) -> tuple[np.ndarray | None, str]:
    """Unit scalar-first quaternions (n, 4) from the quaternion or matrix columns, and which
    of the two it was ("none" and None without an orientation)."""
    if "quaternion" in groups:
        quaternions = np.column_stack([values[c] for c in groups["quaternion"]])
        bad = bad_quaternion_rows(quaternions)
        if bad.size:
            k = int(bad[0])
            norm = float(np.linalg.norm(quaternions[k]))
            raise RecordingError(
                f"{name} line {first_line + k}: the quaternion ({', '.join(groups['quaternion'])}) "
                f"has norm {norm:.3f}, not 1"
            )
        return quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True), "quaternion"
    if "matrix" in groups:
        m = np.empty((n, 3, 3))
        for i in range(3):
            for j in range(3):
                m[:, i, j] = values[f"Mat[{i + 1}][{j + 1}]"]
        _check_rotations(m, name, first_line)
        return to_wxyz(Rotation.from_matrix(m), canonical=False), "matrix"
    return None, "none"


_KIND_TEXT = {
    "quaternion": "quaternion",
    "matrix": "rotation matrix",
    "gyro": "gyroscope",
    "acc": "accelerometer",
}


def _same_rate(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(abs(a), abs(b))


def _line(body: bytes, k: int) -> bytes:
    """The k-th (0-based) line of ``body`` (error path only)."""
    lines = body.split(b"\n")
    return lines[k] if k < len(lines) else b""


def _check_field_counts(
    body: bytes, sep: str, n_names: int, name: str, first_line: int, header_line: int
) -> None:
    """Every data line has as many fields as the header (one trailing separator allowed)."""
    b = np.frombuffer(body, dtype=np.uint8)
    ends = np.append(np.flatnonzero(b == 10), b.size)  # exclusive end of each line
    seps = np.concatenate([[0], np.cumsum(b == ord(sep))])  # separators before each offset
    per_line = np.diff(np.concatenate([[0], seps[ends]]))
    last = ends - 1  # the last character of each line, before a '\r'
    last = np.where((last > 0) & (b[np.maximum(last, 0)] == 13), last - 1, last)
    trailing = (last >= 0) & (b[np.maximum(last, 0)] == ord(sep))
    ok = (per_line == n_names - 1) | ((per_line == n_names) & trailing)
    bad = np.flatnonzero(~ok)
    if bad.size:
        k = int(bad[0])
        line = _line(body, k).rstrip(b"\r")
        if not line.strip():
            raise RecordingError(
                f"{name} line {first_line + k} is empty; blank lines are only "
                "allowed at the end of the file"
            )
        fields = per_line[k] + 1 - (1 if line.endswith(sep.encode()) else 0)
        raise RecordingError(
            f"{name} line {first_line + k} has {fields} values but the column header "
            f"(line {header_line}) names {n_names} columns"
        )


def _scan(
    body: bytes,
    sep: str,
    wanted: Sequence[str],
    index: Mapping[str, int],
    name: str,
    first_line: int,
) -> str | None:
    """The first non-numeric value of a used column, as a message (error path only)."""
    for k, raw in enumerate(body.split(b"\n")):
        fields = raw.decode("utf-8", "replace").split(sep)
        for c in wanted:
            i = index[c]
            value = fields[i].strip() if i < len(fields) else ""
            if not value:
                continue  # reported as missing later
            try:
                float(value)
            except ValueError:
                shown = value if len(value) <= 20 else value[:17] + "..."
                return f"{name} line {first_line + k}: the {c} value '{shown}' is not a number"
    return None


def _unwrap(raw: np.ndarray, name: str, column: str, first_line: int) -> np.ndarray:
    """16-bit counter values -> strictly increasing int64 (a wrap 65535 -> 0 adds 65536)."""
    bad = np.flatnonzero((raw != np.floor(raw)) | (raw < 0) | (raw >= COUNTER_MODULUS))
    if bad.size:
        k = int(bad[0])
        raise RecordingError(
            f"{name} line {first_line + k}: {column} {raw[k]:g} is not a "
            f"whole number from 0 to {COUNTER_MODULUS - 1}"
        )
    c = raw.astype(np.int64)
    step = np.diff(c) % COUNTER_MODULUS
    repeat = np.flatnonzero(step == 0)
    if repeat.size:
        k = int(repeat[0]) + 1
        raise RecordingError(
            f"{name} line {first_line + k}: {column} {c[k]} repeats the line before"
        )
    back = np.flatnonzero(step > COUNTER_MODULUS // 2)
    if back.size:
        k = int(back[0]) + 1
        raise RecordingError(
            f"{name} line {first_line + k}: {column} goes back from {c[k - 1]} to {c[k]}"
        )
    return c[0] + np.concatenate([[0], np.cumsum(step)])


def _check_rotations(m: np.ndarray, name: str, first_line: int) -> None:
    """Each matrix orthonormal within :data:`MATRIX_TOLERANCE` and not a reflection."""
    finite = np.isfinite(m).all(axis=(1, 2))
    err = np.full(m.shape[0], np.inf)
    mf = m[finite]
    err[finite] = np.abs(np.einsum("nki,nkj->nij", mf, mf) - np.eye(3)).max(axis=(1, 2))
    det = np.full(m.shape[0], np.nan)
    det[finite] = np.linalg.det(mf)
    bad = np.flatnonzero(~(err <= MATRIX_TOLERANCE) | ~(det > 0))
    if bad.size:
        k = int(bad[0])
        if not finite[k]:
            why = "holds a value that is not finite"
        elif err[k] > MATRIX_TOLERANCE:
            why = (
                f"is not a rotation: its columns are not orthonormal "
                f"(largest |RᵀR − I| element {err[k]:.3g}, tolerance {MATRIX_TOLERANCE:g})"
            )
        else:
            why = f"is not a rotation: its determinant is {det[k]:.3f} (a reflection)"
        raise RecordingError(f"{name} line {first_line + k}: the matrix Mat[1][1]..Mat[3][3] {why}")


# ---------------------------------------------------------------------------------------------
# several files -> one recording
# ---------------------------------------------------------------------------------------------


def convert_xsens(
    paths: Sequence[str | os.PathLike],
    sensor_map: Mapping[str, str] | str | Iterable[str],
    sampling_rate_hz: float | None = None,
) -> XsensConversion:
    """Exports of several sensors -> one :class:`Recording` (validated, pelvis not required).

    ``sensor_map`` maps device IDs (``00B42279``, a leading ``_`` and case do not matter) to
    sensor names, or is the ``--map`` text. Every file must be mapped, every mapped ID must
    have a file, all files must share one update rate. Only samples whose counter is in every
    file are kept; ``comments`` say how many were dropped per file at the start, inside and at
    the end.
    """
    if not isinstance(sensor_map, Mapping):
        sensor_map = parse_sensor_map(sensor_map)
    if not paths:
        raise RecordingError("no Xsens files given")
    wanted = {_key(k): (k, seg) for k, seg in sensor_map.items()}
    by_key = _files_by_device(paths, wanted)

    files: dict[str, XsensFile] = {}
    for key, p in by_key.items():
        files[wanted[key][1]] = read_xsens_file(p, sampling_rate_hz)
    order = [s for s in SENSORS if s in files]
    files = {s: files[s] for s in order}
    sampling_rate_hz = _shared_rate(files, order)
    counters, common = _common_counters(files, order)

    quaternions, gyro, acc = {}, {}, {}
    dropped = {}
    for s, f in files.items():
        c = counters[s]
        idx = np.searchsorted(c, common)
        start = int(idx[0])
        end_ = int(c.size - 1 - idx[-1])
        dropped[s] = (start, c.size - common.size - start - end_, end_)
        if f.quaternions is not None:
            quaternions[s] = f.quaternions[idx]
        if f.gyro is not None:
            gyro[s] = f.gyro[idx]
        if f.acc is not None:
            acc[s] = f.acc[idx]
    time_s = (common - common[0]) / sampling_rate_hz
    rec = Recording(time_s, quaternions, gyro=gyro, acc=acc)
    rec.validate(require_pelvis=False)

    comments = _conversion_comments(files, sampling_rate_hz, common, dropped)
    raw_only = [s for s in order if s not in quaternions]
    notes = _conversion_notes(len(files), sampling_rate_hz, common, time_s, dropped, raw_only)
    return XsensConversion(rec, comments, notes, files)


def _files_by_device(
    paths: Sequence[str | os.PathLike], wanted: dict[str, tuple[str, str]]
) -> dict[str, Path]:
    """Normalised device ID -> its file; every file mapped once, every mapped ID has a file."""
    by_key: dict[str, Path] = {}
    for p in map(Path, paths):
        dev = device_id(p)
        key = _key(dev)
        if key not in wanted:
            hint = f"{dev}=SEGMENT" if _ID.search(p.stem) else f"{dev}=SEGMENT (the file name)"
            raise RecordingError(
                f"{p.name} (device {dev}) is not in --map: add {hint} or leave the file out"
            )
        if key in by_key:
            raise RecordingError(f"{by_key[key].name} and {p.name} are both device {dev}")
        by_key[key] = p
    missing = [orig for key, (orig, _seg) in wanted.items() if key not in by_key]
    if missing:
        raise RecordingError(
            f"--map names {'device' if len(missing) == 1 else 'devices'} {', '.join(missing)} "
            f"but no file given has {'that ID' if len(missing) == 1 else 'those IDs'}"
        )
    return by_key


def _shared_rate(files: dict[str, XsensFile], order: list[str]) -> float:
    """The one update rate (Hz) of all files; raises when a file has none or they differ."""
    rates = {s: f.sampling_rate_hz for s, f in files.items() if f.sampling_rate_hz is not None}
    no_rate = [f.path.name for s, f in files.items() if s not in rates]
    if no_rate:
        raise RecordingError(
            f"{no_rate[0]} gives no update rate in its header ('// Update Rate: 100.0Hz'); "
            "give it with --sampling-rate-hz"
        )
    first = order[0]
    for s in order[1:]:
        if not _same_rate(rates[s], rates[first]):
            raise RecordingError(
                f"the files have different update rates: {files[first].path.name} "
                f"{rates[first]:g} Hz, {files[s].path.name} {rates[s]:g} Hz"
            )
    return float(rates[first])


def _common_counters(
    files: dict[str, XsensFile], order: list[str]
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Each file's counters aligned to the first file's, and the values every file has.

    Each file's start moves by whole wraps to the nearest of the first's; raises when fewer
    than two counter values are shared.
    """
    first = order[0]
    ref = files[first].counter[0]
    counters = {}
    for s, f in files.items():
        wraps = np.round((ref - f.counter[0]) / COUNTER_MODULUS)
        counters[s] = f.counter + int(wraps) * COUNTER_MODULUS
    common = counters[first]
    for s in order[1:]:
        common = np.intersect1d(common, counters[s], assume_unique=True)
    if common.size < 2:
        spans = ", ".join(
            f"{files[s].path.name} {files[s].counter[0] % COUNTER_MODULUS}-"
            f"{files[s].counter[-1] % COUNTER_MODULUS}"
            for s in order
        )
        raise RecordingError(
            f"the files share {'no' if common.size == 0 else 'only one'} packet counter value "
            f"(were they recorded together?): {spans}"
        )
    return counters, common


def _conversion_comments(
    files: dict[str, XsensFile],
    sampling_rate_hz: float,
    common: np.ndarray,
    dropped: dict[str, tuple[int, int, int]],
) -> dict[str, str]:
    """The converted recording's comment lines: source, devices, rate (Hz), samples kept and
    dropped, and the start time when the headers agree on one."""
    comments = {
        "source": f"Xsens MT Manager export, {len(files)} file{'s' if len(files) > 1 else ''}",
        "xsens_devices": ", ".join(f"{s}={f.device_id}" for s, f in files.items()),
        "xsens_files": ", ".join(f"{s}={f.path.name}" for s, f in files.items()),
        "xsens_update_rate_hz": f"{sampling_rate_hz:g}",
        "xsens_first_packet_counter": str(int(common[0] % COUNTER_MODULUS)),
        "xsens_common_samples": str(int(common.size)),
        "xsens_dropped_samples": "; ".join(
            f"{s} {a} at start, {b} inside, {c} at end" for s, (a, b, c) in dropped.items()
        ),
    }
    # when it was recorded, as the export's header says ("// Start Time: ..."; often
    # "Unknown"): read back by formats.recorded_time when the converted file is imported
    starts = {f.header.get("Start Time", "").strip() for f in files.values()} - {""}
    if len(starts) == 1 and (header_start := starts.pop()).lower() != "unknown":
        comments["start_time"] = header_start
    return comments


def _conversion_notes(
    n_files: int,
    sampling_rate_hz: float,
    common: np.ndarray,
    time_s: np.ndarray,
    dropped: dict[str, tuple[int, int, int]],
    raw_only: list[str],
) -> list[str]:
    """Plain-word notes for the user: samples kept (s, Hz), gaps, drops, sensors without an
    orientation."""
    gaps = int(np.count_nonzero(np.diff(common) > 1))
    total = {s: sum(d) for s, d in dropped.items()}
    every = f"all {n_files} files" if n_files > 1 else "the file"
    notes = [
        f"kept {common.size} samples present in {every} "
        f"({time_s[-1]:.2f} s at {sampling_rate_hz:g} Hz)"
        + (f", with {gaps} gap{'s' if gaps != 1 else ''} where a packet is missing" if gaps else "")
    ]
    if any(total.values()):
        notes.append(
            "dropped samples not in every file: "
            + "; ".join(
                f"{s} {a} at start, {b} inside, {c} at end"
                for s, (a, b, c) in dropped.items()
                if a or b or c
            )
        )
    if raw_only:
        notes.append(
            f"no orientation in the file{'s' if len(raw_only) > 1 else ''} of "
            f"{', '.join(raw_only)}: gyroscope/accelerometer only (enough for "
            "gaitdash events, not for gaitdash analyze)"
        )
    return notes
