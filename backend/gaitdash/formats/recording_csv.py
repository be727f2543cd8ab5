"""The recording CSV contract (``docs``: ``recording-format.md``): reader and writer.

Reading
    :func:`read_recording` parses a recording with pandas' C reader (which reads a large
    local file with several threads) and numpy, and only falls back to a slow line-by-line
    scan when something is wrong, so that the error names the line (1-based, counting the
    comment and header lines, i.e. the row number a spreadsheet shows) and the column.
    ``.gz`` files are recognised by their content and decompressed transparently.

Writing
    :func:`write_recording` writes the contract format with the fast table writer of
    :mod:`gaitdash.formats.table`.

Every error on bad input is a :class:`~gaitdash.core.errors.RecordingError` with a
one-line message for the clinician.
"""

from __future__ import annotations

import csv
import io
import os
import warnings
import zlib
from collections.abc import Mapping
from operator import itemgetter
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.errors import RecordingError
from ..core.recording import Recording
from ..core.segments import PELVIS, SENSORS
from .files import Source, Target, read_bytes, source_name
from .table import write_rows

__all__ = [
    "acc_columns",
    "gyro_columns",
    "quaternion_columns",
    "read_recording",
    "write_recording",
]

#: decimals the contract writes: time in seconds, quaternion components, gyro (rad/s), acc (m/s²).
TIME_DECIMALS = 6
QUATERNION_DECIMALS = 7
GYRO_DECIMALS = 6
ACC_DECIMALS = 5

#: the comment key of the sampling rate (samples per second) the writer states
RATE_KEY = "sampling_rate_hz"
#: old comment key -> its name now; files with the old key still read
OLD_COMMENT_KEYS = {"sample_rate_hz": RATE_KEY}

_COMPONENTS = ("qw", "qx", "qy", "qz")
_GYRO = ("gx", "gy", "gz")
_ACC = ("ax", "ay", "az")
_GZIP_MAGIC = b"\x1f\x8b"
_WHITESPACE = b" \t\r\n\x0b\x0c"
#: control characters that never occur in a text file (tab, LF, FF and CR excepted)
_BINARY_BYTES = bytes(sorted(set(range(32)) - {9, 10, 12, 13}))


def quaternion_columns(sensor: str) -> list[str]:
    """The four CSV column names of a sensor, scalar first: ``pelvis_qw, ..., pelvis_qz``."""
    return [f"{sensor}_{c}" for c in _COMPONENTS]


def gyro_columns(sensor: str) -> list[str]:
    """The three optional gyroscope columns of a sensor (rad/s, sensor frame):
    ``pelvis_gx, ...``."""
    return [f"{sensor}_{c}" for c in _GYRO]


def acc_columns(sensor: str) -> list[str]:
    """The three optional accelerometer columns of a sensor (m/s², sensor frame):
    ``pelvis_ax, ...``."""
    return [f"{sensor}_{c}" for c in _ACC]


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------


def read_recording(
    path: Source,
    require_pelvis: bool = True,
    *,
    name: str | None = None,
    max_inflated_bytes: int | None = None,
) -> Recording:
    """Read a recording CSV (or ``.csv.gz``) into a validated, normalised :class:`Recording`.

    ``path``: a path or a file object opened for reading (binary or text); messages name a
    file object by ``name`` (default: the last part of its own ``name``, else "the file").

    1. Read the bytes; reject a missing, unreadable, binary or empty file.
    2. Skip the leading ``#`` comment lines (``# key: value`` goes into ``metadata``) and
       parse the header: ``time`` and, for each sensor present, its four quaternion columns
       and, optionally, its three gyroscope (``_gx.._gz``, rad/s) and three accelerometer
       (``_ax.._az``, m/s²) columns. A sensor may have raw signals without quaternions.
    3. Parse the data rows with pandas' C reader (float64 for the known columns).
    4. If pandas fails, a row is blank, or a known column holds a missing value, find the
       offending line with a line-by-line scan and name it.
    5. ``Recording.validate`` (time increasing, quaternions finite and non-zero, raw signals
       finite) with the line number of the first data row as offset; normalise small norm
       deviations.

    ``require_pelvis=False`` accepts a file without pelvis quaternions (e.g. feet-only gyro
    recordings for ``gaitdash events``); it must still name at least one sensor.
    Raises :class:`RecordingError` with a one-line message for every bad input;
    :class:`RecordingTooLarge` when a ``.gz`` inflates to more than ``max_inflated_bytes``.
    """
    label = source_name(path, name)
    data = read_bytes(path)
    # pandas reads a local file in parallel; decoded bytes and file objects from memory
    local = Path(path) if isinstance(path, (str, os.PathLike)) else None
    in_memory = local is None
    if data[:2] == _GZIP_MAGIC:
        data = _gunzip(data, label, max_inflated_bytes)
        in_memory = True
    _check_text(data, label)
    if b"\n" not in data and b"\r" in data:  # old Mac line endings: CR only
        data = data.replace(b"\r", b"\n")
        in_memory = True

    head = _parse_head(data, require_pelvis)
    names, known = head.names, head.known
    first_line = head.header_line + 1  # line number of the first data row
    end = _content_end(data)
    if head.data_start >= end:
        raise RecordingError(f"the file has a header (line {head.header_line}) but no data rows")
    n_lines = data.count(b"\n", head.data_start, end) + 1

    # pandas silently turns the first column into an index when the first data row has one
    # field too many; check that row by hand before trusting the fast reader.
    first_row = data[head.data_start : _line_end(data, head.data_start)]
    problem = _line_problem(first_row, first_line, head)
    if problem:
        raise RecordingError(problem)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            frame = pd.read_csv(
                local if local is not None and not in_memory else io.BytesIO(data),
                skiprows=head.header_line,
                header=None,
                names=names,
                dtype={c: np.float64 for c in known},
                engine="c",
                comment=None,
                encoding="utf-8",
                encoding_errors="replace",
            )
    except (ValueError, pd.errors.ParserError, UnicodeError, OverflowError) as exc:
        # ParserError is a ValueError; both name no (reliable) line: find it ourselves.
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
        raise RecordingError(
            _scan(data, head, end)
            or f"the data rows (from line {first_line}) could not be read: {detail}"
        ) from None
    except MemoryError:
        raise RecordingError(f"{label} is too large to read into memory") from None

    if len(frame) != n_lines:  # pandas skipped blank lines, or a quoted field spans lines
        raise RecordingError(
            _scan(data, head, end)
            or f"the data rows (from line {first_line}) could not be matched to lines of the file"
        )

    time_s = frame["time"].to_numpy(dtype=np.float64, copy=True)
    quaternions = _stack(frame, head.sensors, quaternion_columns)
    gyro = _stack(frame, head.gyro_sensors, gyro_columns)
    acc = _stack(frame, head.acc_sensors, acc_columns)
    signals = [*quaternions.values(), *gyro.values(), *acc.values()]
    # a sum is NaN when any value is (or when +inf meets -inf: harmless, checked again below)
    if np.isnan(time_s.sum() + sum(v.sum() for v in signals)):
        missing = np.isnan(time_s)
        for v in signals:
            missing |= np.isnan(v).any(axis=1)
    else:
        missing = np.zeros(0, dtype=bool)
    if missing.any():  # an empty cell, a short row or a 'NA': say which (a literal 'nan' passes)
        k = int(np.argmax(missing))
        start = _nth_line_start(data, head.data_start, k)
        problem = _line_problem(data[start : _line_end(data, start)], first_line + k, head)
        if problem:
            raise RecordingError(problem)

    extra = {}
    for name in head.extra:
        col = frame[name]
        if pd.api.types.is_numeric_dtype(col.dtype) and not pd.api.types.is_bool_dtype(col.dtype):
            extra[name] = col.to_numpy(dtype=np.float64, na_value=np.nan)

    rec = Recording(time_s, quaternions, extra, head.metadata, gyro=gyro, acc=acc)
    # in a file the row number is the line number
    return rec.validated(row_offset=first_line, row_label="line", require_pelvis=require_pelvis)


def _stack(frame: pd.DataFrame, sensors: list[str], columns) -> dict[str, np.ndarray]:
    """Per sensor an (n, k) float64 array of its columns (``columns(sensor)`` names them)."""
    return {
        s: np.column_stack([frame[c].to_numpy(dtype=np.float64) for c in columns(s)])
        for s in sensors
    }


class _Head:
    """What the comment lines and the header row say."""

    def __init__(
        self,
        header_line,
        data_start,
        names,
        metadata,
        sensors,
        extra,
        gyro_sensors=(),
        acc_sensors=(),
    ):
        self.header_line: int = header_line  # 1-based line number of the header row
        self.data_start: int = data_start  # byte offset of the first data row
        self.names: list[str] = names  # column names as pandas gets them (unique)
        self.metadata: dict[str, str] = metadata
        self.sensors: list[str] = sensors  # with quaternions, in SENSORS order
        self.gyro_sensors: list[str] = list(gyro_sensors)  # with gyroscope columns
        self.acc_sensors: list[str] = list(acc_sensors)  # with accelerometer columns
        self.extra: list[str] = extra  # named non-contract columns
        self.known = (
            ["time"]
            + [c for s in sensors for c in quaternion_columns(s)]
            + [c for s in self.gyro_sensors for c in gyro_columns(s)]
            + [c for s in self.acc_sensors for c in acc_columns(s)]
        )
        self.index = {c: i for i, c in enumerate(names)}


class RecordingTooLarge(RecordingError):
    """A compressed recording inflates to more than the allowed size."""


def _gunzip(data: bytes, name: str, max_bytes: int | None = None) -> bytes:
    """Inflate gzip ``data`` (several members allowed, like ``gzip.decompress``) a megabyte at
    a time, stopping with :class:`RecordingTooLarge` as soon as the output passes
    ``max_bytes``: a small "gzip bomb" never inflates whole in memory."""
    out: list[bytes] = []
    total = 0
    d = zlib.decompressobj(wbits=31)
    pending = data
    try:
        while True:
            chunk = d.decompress(pending, 1 << 20)
            total += len(chunk)
            if max_bytes is not None and total > max_bytes:
                raise RecordingTooLarge(
                    f"{name} inflates to more than {max_bytes} bytes, the largest allowed"
                )
            out.append(chunk)
            pending = d.unconsumed_tail
            if d.eof:
                rest = d.unused_data
                if not rest.strip(b"\x00"):  # the end (or zero padding, as gzip allows)
                    break
                d = zlib.decompressobj(wbits=31)
                pending = rest
            elif not pending and not chunk:
                raise EOFError
    except (OSError, EOFError, zlib.error):
        raise RecordingError(f"{name} is a damaged or incomplete compressed (.gz) file") from None
    return b"".join(out)


def _check_text(data: bytes, name: str) -> None:
    if _content_end(data) <= (3 if data.startswith(b"\xef\xbb\xbf") else 0):
        raise RecordingError(f"{name} is empty")
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise RecordingError(
            f"{name} is saved as UTF-16 text; save the recording as a UTF-8 (plain) CSV file"
        )
    if b"\x00" in data or data[:65536].translate(None, _BINARY_BYTES) != data[:65536]:
        kind = " (it looks like a spreadsheet or zip archive)" if data[:4] == b"PK\x03\x04" else ""
        raise RecordingError(f"{name} is not a text CSV file{kind}; export the recording as CSV")


def _parse_head(data: bytes, require_pelvis: bool = True) -> _Head:
    """Comment lines, then the header row: names, sensors, extras (steps 1-2)."""
    metadata, line_no, header, nxt = _read_comments(data)
    raw = next(csv.reader([header])) if '"' in header else header.split(",")
    fields = [f.strip() for f in raw]
    where = f"the header (line {line_no})"
    seen = _check_header_names(fields, header, line_no, where)
    sensors, gyro_sensors, acc_sensors = _sensor_columns(seen, where)
    if require_pelvis and PELVIS not in sensors:
        raise RecordingError(
            f"the pelvis sensor is missing: {where} needs the columns "
            f"{', '.join(quaternion_columns(PELVIS))}"
        )
    if not (sensors or gyro_sensors or acc_sensors):
        raise RecordingError(
            f"{where} names no sensor columns: expected e.g. "
            f"{', '.join(quaternion_columns(PELVIS))} or {', '.join(gyro_columns('right_foot'))}"
        )
    known = {
        "time",
        *(c for s in sensors for c in quaternion_columns(s)),
        *(c for s in gyro_sensors for c in gyro_columns(s)),
        *(c for s in acc_sensors for c in acc_columns(s)),
    }
    # unnamed columns (e.g. a trailing comma) are read but not kept
    names = [f if f else f"\x00unnamed{i}" for i, f in enumerate(fields)]
    extra = [f for f in fields if f and f not in known]
    return _Head(
        line_no, min(nxt, len(data)), names, metadata, sensors, extra, gyro_sensors, acc_sensors
    )


def _read_comments(data: bytes) -> tuple[dict[str, str], int, str, int]:
    """The ``# key: value`` comment lines (blank lines skipped) before the header row.

    Returns them, the header row's line number (1-based), its text and the byte offset just
    after it.
    """
    pos = 3 if data.startswith(b"\xef\xbb\xbf") else 0
    line_no = 0
    metadata: dict[str, str] = {}
    while True:
        if pos >= len(data):
            raise RecordingError(
                "the file has no header row: it holds only comment lines"
                if line_no
                else "the file is empty"
            )
        end = _line_end(data, pos)
        line_no += 1
        text = data[pos:end].decode("utf-8", "replace").strip()
        pos = end + 1
        if not text:
            continue
        if not text.startswith("#"):
            return _renamed_keys(metadata), line_no, text, pos
        key, sep, value = text[1:].partition(":")
        if sep and key.strip():
            metadata[key.strip()] = value.strip()


def _renamed_keys(metadata: dict[str, str]) -> dict[str, str]:
    """``metadata`` with an old comment key under its new name (``# sample_rate_hz:`` of
    files written before 0.2.0 reads as ``sampling_rate_hz``); the new one wins when both."""
    for old, new in OLD_COMMENT_KEYS.items():
        if old in metadata:
            value = metadata.pop(old)
            metadata.setdefault(new, value)
    return metadata


def _check_header_names(fields: list[str], header: str, line_no: int, where: str) -> set[str]:
    """The header's column names as a set; raises when it holds numbers, names a column
    twice or has no ``time`` column (with a hint for other separators and case)."""
    named = [f for f in fields if f]
    if named and all(_is_number(f) for f in named):
        raise RecordingError(
            f"line {line_no} should be the header naming the columns "
            f"(time, {', '.join(quaternion_columns(PELVIS))}, ...) but it holds numbers"
        )
    seen: set[str] = set()
    for f in fields:
        if f and f in seen:
            raise RecordingError(f"column '{f}' appears twice in {where}")
        seen.add(f)
    if "time" in seen:
        return seen
    if len(fields) == 1 and (";" in header or "\t" in header):
        sep_name = "semicolons" if ";" in header else "tabs"
        raise RecordingError(
            f"{where} separates columns with {sep_name}; save the file as comma-separated CSV"
        )
    hint = next((f for f in fields if f.lower() == "time"), None)
    found = ", ".join(f if len(f) <= 24 else f[:21] + "..." for f in fields[:8] if f)
    found += ", ..." if len(fields) > 8 else ""
    detail = f"; found: {found}"
    if hint:
        detail = f" (found '{hint}'; column names are case-sensitive)"
    raise RecordingError(f"{where} has no 'time' column{detail}")


def _sensor_columns(seen: set[str], where: str) -> tuple[list[str], list[str], list[str]]:
    """The sensors with quaternion, gyroscope and accelerometer columns, in canonical order;
    raises when a sensor has only some of a group's columns."""
    groups: dict[str, list[str]] = {}
    for kind, columns in (
        ("", quaternion_columns),
        (" gyroscope", gyro_columns),
        (" accelerometer", acc_columns),
    ):
        sensors_found: list[str] = []
        for sensor in SENSORS:
            cols = columns(sensor)
            present = [c for c in cols if c in seen]
            if present and len(present) < len(cols):
                missing = [c for c in cols if c not in seen]
                what = f"the {sensor} sensor is" if not kind else f"the {sensor}{kind} columns are"
                raise RecordingError(
                    f"{what} incomplete in {where}: "
                    f"{'column' if len(missing) == 1 else 'columns'} {', '.join(missing)} "
                    f"{'is' if len(missing) == 1 else 'are'} missing"
                )
            if present:
                sensors_found.append(sensor)
        groups[kind] = sensors_found
    return groups[""], groups[" gyroscope"], groups[" accelerometer"]


def _line_end(data: bytes, start: int) -> int:
    """Offset of the end of the line starting at ``start`` (its '\\n' or the end of data)."""
    end = data.find(b"\n", start)
    return len(data) if end < 0 else end


def _content_end(data: bytes) -> int:
    """Offset just after the last non-blank character (trailing blank lines are allowed)."""
    end = len(data)
    while end:
        tail = data[max(0, end - 4096) : end]
        kept = len(tail.rstrip(_WHITESPACE))
        if kept:
            return end - len(tail) + kept
        end -= len(tail)
    return 0


def _nth_line_start(data: bytes, start: int, k: int) -> int:
    """Offset of the k-th (0-based) line from ``start`` (only on the error path)."""
    pos = start
    for _ in range(k):
        pos = data.index(b"\n", pos) + 1
    return pos


def _scan(data: bytes, head: _Head, end: int) -> str | None:
    """The first problem of the data rows, as a message naming its line (error path only).

    A cheap test per line (field count, then ``float`` over the known fields) and the
    detailed :func:`_line_problem` only for a line that fails it: ~3 us per line.
    """
    commas = len(head.names) - 1
    pick = itemgetter(*[head.index[c] for c in head.known])
    line_no = head.header_line
    for raw in data[head.data_start : end].split(b"\n"):
        line_no += 1
        if raw.count(b",") == commas and b'"' not in raw and b"_" not in raw:
            try:
                sum(map(float, pick(raw.split(b","))))  # float() takes bytes; raises if not numeric
                continue
            except ValueError:
                pass
        problem = _line_problem(raw, line_no, head)
        if problem:
            return problem
    return None


def _line_problem(raw: bytes, line_no: int, head: _Head) -> str | None:
    """What is wrong with one data line, or None: blank, comment, field count, non-number."""
    text = raw.decode("utf-8", "replace").strip()
    if not text:
        return f"line {line_no} is empty; blank lines are only allowed at the end of the file"
    if text.startswith("#"):
        return f"line {line_no}: comment lines ('#') are only allowed before the header"
    if '"' in text:
        try:
            fields = next(csv.reader([text], strict=True))
        except csv.Error:
            return f'line {line_no} has an unmatched quote (")'
    else:
        fields = text.split(",")
    n = len(head.names)
    if len(fields) != n:
        return (
            f"line {line_no} has {len(fields)} values but the header (line {head.header_line}) "
            f"names {n} columns"
        )
    for col in head.known:
        value = fields[head.index[col]].strip()
        if not value:
            return f"line {line_no}: the {col} value is empty"
        if not _is_number(value):
            shown = value if len(value) <= 20 else value[:17] + "..."
            return f"line {line_no}: the {col} value '{shown}' is not a number"
    return None


def _is_number(text: str) -> bool:
    """Whether pandas' C reader would read ``text`` as a float ('nan' and 'inf' included)."""
    if not text.isascii() or "_" in text:
        return False
    try:
        float(text)
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------


def write_recording(
    path: Target, rec: Recording, comments: Mapping[str, object] | None = None
) -> None:
    """Write ``rec`` in the recording CSV contract (gzip-compressed when ``path`` ends in .gz;
    a file object, binary or text, gets the plain CSV).

    Comment lines: ``# sampling_rate_hz: ...`` (samples per second, from the times), then
    ``rec.metadata`` (an old ``sample_rate_hz`` key is left out), then
    ``comments`` (which win over metadata of the same key). Columns: ``time`` (6 decimals),
    then per sensor in :data:`SENSORS` order its quaternion (7 decimals), gyroscope
    ``_gx.._gz`` (rad/s, 6 decimals) and accelerometer ``_ax.._az`` (m/s², 5 decimals)
    columns, each when present; then the extra columns (shortest exact representation).
    No sign canonicalisation. A path is written under a temporary name in the same folder
    and renamed when complete, so a failure never leaves a partial recording.
    """
    meta: dict[str, str] = {}
    sampling_rate_hz = rec.sampling_rate_hz
    if np.isfinite(sampling_rate_hz):
        meta[RATE_KEY] = f"{sampling_rate_hz:.10g}"
    for source in (rec.metadata, comments or {}):
        for key, value in source.items():
            key = str(key).strip()
            if source is rec.metadata and key in OLD_COMMENT_KEYS:
                continue  # its new name is written (from the times)
            if key == RATE_KEY and RATE_KEY in meta and source is rec.metadata:
                continue  # the times decide; an explicit comment may still override
            if not key or ":" in key or "\n" in key or "\r" in key:
                raise ValueError(f"comment key {key!r} must be non-empty, without ':' or newline")
            meta[key] = " ".join(str(value).splitlines()).strip()

    columns: dict[str, np.ndarray] = {"time": np.asarray(rec.time_s, dtype=np.float64)}
    decimals: dict[str, int | None] = {"time": TIME_DECIMALS}
    for sensor in SENSORS:
        for signals, names, d in (
            (rec.quaternions, quaternion_columns, QUATERNION_DECIMALS),
            (rec.gyro, gyro_columns, GYRO_DECIMALS),
            (rec.acc, acc_columns, ACC_DECIMALS),
        ):
            if sensor in signals:
                v = np.asarray(signals[sensor], dtype=np.float64)
                for i, name in enumerate(names(sensor)):
                    columns[name] = v[:, i]
                    decimals[name] = d
    for name, values in rec.extra.items():
        if name in columns:
            raise ValueError(f"extra column {name!r} clashes with a contract column")
        columns[name] = np.asarray(values)
        decimals[name] = None
    preamble = "".join(f"# {k}: {v}\n" for k, v in meta.items())
    write_rows(path, columns, decimals, 4, preamble, atomic=True)
