"""The recording CSV contract (``docs``: ``recording-format.md``) and a fast table writer.

Reading
    :func:`read_recording` parses a recording with pandas' C reader (which reads a large
    local file with several threads) and numpy, and only falls back to a slow line-by-line
    scan when something is wrong, so that the error names the line (1-based, counting the
    comment and header lines, i.e. the row number a spreadsheet shows) and the column.
    ``.gz`` files are recognised by their content and decompressed transparently.

Writing
    :func:`write_table` formats numbers without a per-value Python loop: each value is
    rounded to a scaled integer, its digit groups are looked up in small tables of packed
    8-byte words, the words of all columns are laid out in one ``uint64`` matrix and the
    padding bytes are deleted in one ``bytes.translate`` pass. :func:`write_recording` writes
    the contract format on top of it.

Every error on bad input is a :class:`~gaitdash.core.errors.RecordingError` with a
one-line message for the clinician.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import os
import warnings
import zlib
from collections.abc import Mapping, Sequence
from functools import cache
from operator import itemgetter
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.errors import RecordingError
from ..core.recording import Recording
from ..core.segments import PELVIS, SENSORS

__all__ = [
    "acc_columns",
    "gyro_columns",
    "quaternion_columns",
    "read_recording",
    "write_recording",
    "write_table",
]

#: decimals the contract writes: time in seconds, quaternion components, gyro (rad/s), acc (m/s²).
TIME_DECIMALS = 6
QUATERNION_DECIMALS = 7
GYRO_DECIMALS = 6
ACC_DECIMALS = 5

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
    """The three optional gyroscope columns of a sensor (rad/s, sensor frame): ``pelvis_gx, ...``."""
    return [f"{sensor}_{c}" for c in _GYRO]


def acc_columns(sensor: str) -> list[str]:
    """The three optional accelerometer columns of a sensor (m/s², sensor frame): ``pelvis_ax, ...``."""
    return [f"{sensor}_{c}" for c in _ACC]


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------


def read_recording(path: str | os.PathLike, require_pelvis: bool = True) -> Recording:
    """Read a recording CSV (or ``.csv.gz``) into a validated, normalised :class:`Recording`.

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
    Raises :class:`RecordingError` with a one-line message for every bad input.
    """
    path = Path(path)
    data = read_bytes(path)
    in_memory = False  # pandas reads a local file in parallel; decoded bytes from memory
    if data[:2] == _GZIP_MAGIC:
        data = _gunzip(data, path)
        in_memory = True
    _check_text(data, path)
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
                io.BytesIO(data) if in_memory else path,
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
        raise RecordingError(f"{path.name} is too large to read into memory") from None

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


def read_bytes(path: Path, what: str = "a recording file") -> bytes:
    """The file's bytes, or a :class:`RecordingError` in words (``what`` names the file kind)."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise RecordingError(f"file not found: {path}") from None
    except IsADirectoryError:
        raise RecordingError(f"{path} is a folder, not {what}") from None
    except PermissionError:
        raise RecordingError(f"cannot read {path}: permission denied") from None
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from None


def _gunzip(data: bytes, path: Path) -> bytes:
    try:
        return gzip.decompress(data)
    except (OSError, EOFError, zlib.error):
        raise RecordingError(
            f"{path.name} is a damaged or incomplete compressed (.gz) file"
        ) from None


def _check_text(data: bytes, path: Path) -> None:
    if _content_end(data) <= (3 if data.startswith(b"\xef\xbb\xbf") else 0):
        raise RecordingError(f"{path.name} is empty")
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise RecordingError(
            f"{path.name} is saved as UTF-16 text; save the recording as a UTF-8 (plain) CSV file"
        )
    if b"\x00" in data or data[:65536].translate(None, _BINARY_BYTES) != data[:65536]:
        kind = " (it looks like a spreadsheet or zip archive)" if data[:4] == b"PK\x03\x04" else ""
        raise RecordingError(
            f"{path.name} is not a text CSV file{kind}; export the recording as CSV"
        )


def _parse_head(data: bytes, require_pelvis: bool = True) -> _Head:
    """Comment lines, then the header row: names, sensors, extras (steps 1-2)."""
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
        nxt = end + 1
        if not text:
            pos = nxt
            continue
        if text.startswith("#"):
            key, sep, value = text[1:].partition(":")
            if sep and key.strip():
                metadata[key.strip()] = value.strip()
            pos = nxt
            continue
        break

    header = text
    raw = next(csv.reader([header])) if '"' in header else header.split(",")
    fields = [f.strip() for f in raw]
    where = f"the header (line {line_no})"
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
    if "time" not in seen:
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
    groups = {}
    for kind, columns in (
        ("", quaternion_columns),
        (" gyroscope", gyro_columns),
        (" accelerometer", acc_columns),
    ):
        found = []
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
                found.append(sensor)
        groups[kind] = found
    sensors, gyro_sensors, acc_sensors = groups[""], groups[" gyroscope"], groups[" accelerometer"]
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
    path: str | os.PathLike, rec: Recording, comments: Mapping[str, object] | None = None
) -> None:
    """Write ``rec`` in the recording CSV contract (gzip-compressed when ``path`` ends in .gz).

    Comment lines: ``# sample_rate_hz: ...`` (from the times), then ``rec.metadata``, then
    ``comments`` (which win over metadata of the same key). Columns: ``time`` (6 decimals),
    then per sensor in :data:`SENSORS` order its quaternion (7 decimals), gyroscope
    ``_gx.._gz`` (rad/s, 6 decimals) and accelerometer ``_ax.._az`` (m/s², 5 decimals)
    columns, each when present; then the extra columns (shortest exact representation).
    No sign canonicalisation. The file is written under a temporary name in the same
    folder and renamed when complete, so a failure never leaves a partial recording.
    """
    meta: dict[str, str] = {}
    rate = rec.sample_rate_hz
    if np.isfinite(rate):
        meta["sample_rate_hz"] = f"{rate:.10g}"
    for source in (rec.metadata, comments or {}):
        for key, value in source.items():
            key = str(key).strip()
            if key == "sample_rate_hz" and "sample_rate_hz" in meta and source is rec.metadata:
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
    _write(path, columns, decimals, 4, preamble, atomic=True)


def write_table(
    path: str | os.PathLike,
    columns: Mapping[str, np.ndarray | Sequence],
    decimals: Mapping[str, int | None] | int = 4,
) -> None:
    """Write a CSV table fast: a header row, then one row per index of the column arrays.

    ``columns`` maps names to equal-length arrays or lists. Float columns are written with
    ``decimals`` fixed decimals (one int for all, or a per-column dict; columns missing from
    the dict get 4; ``None`` means the shortest text that reads back exactly, e.g. ``97``
    or ``0.1``: slower, a Python loop); integer columns as
    integers; anything else as text (quoted when it holds a comma, quote or newline). NaN,
    None and empty strings are written as empty cells; infinities as ``inf``/``-inf``;
    ``-0`` as ``0``. The digits are those of Python's ``f"{value:.{decimals}f}"`` (correctly
    rounded, ties to even). A path ending in ``.gz`` is gzip-compressed.
    """
    if isinstance(decimals, Mapping):
        _write(path, columns, decimals, 4, "")
    else:
        _write(path, columns, {}, decimals, "")


#: rows formatted per block: the block's temporaries stay in the CPU cache
_BLOCK_ROWS = 16384
#: the fast formatter needs |value| * 10**decimals well inside a double's exact integers (ties,
#: see _NumberPlan.words) and < 10**8 before the point
_MAX_SCALED = 2.0**48
_MAX_INT_PART = 10**8
_MAX_FAST_DECIMALS = 12


def _write(
    path,
    columns,
    decimals: Mapping,
    default: int | None,
    preamble: str,
    separators: Mapping[str, bytes] | None = None,
    header: str | None = None,
    atomic: bool = False,
) -> None:
    """Write the rows of ``columns`` after ``preamble`` and a header row.

    ``separators`` gives the byte that follows a column's cells (default ``,``; the last
    column always ends the line); ``header`` replaces the comma-joined column names;
    ``atomic`` writes a temporary file next to ``path`` and renames it when complete.
    """
    if not columns:
        raise ValueError("write_table needs at least one column")
    names = [str(n) for n in columns]
    arrays = [np.asarray(v) for v in columns.values()]
    n = arrays[0].shape[0]
    for name, a in zip(names, arrays):
        if a.shape != (n,):
            raise ValueError(f"column {name!r} has shape {a.shape}, expected ({n},)")
    plans = []
    separators = separators or {}
    for j, (name, a) in enumerate(zip(names, arrays)):
        sep = b"\n" if j == len(arrays) - 1 else separators.get(name, b",")
        d = decimals.get(name, default)
        if d is not None and (not isinstance(d, (int, np.integer)) or d < 0):
            raise ValueError(f"decimals for column {name!r} must be a non-negative int or None")
        plans.append(_plan(a, None if d is None else int(d), sep))
    if header is None:
        header = ",".join(_quote(n) for n in names) + "\n"

    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp") if atomic else target
    opener = gzip.open if str(path).endswith(".gz") else open
    try:
        with opener(tmp, "wb") as f:
            f.write((preamble + header).encode("utf-8"))
            for lo in range(0, n, _BLOCK_ROWS):
                hi = min(n, lo + _BLOCK_ROWS)
                words = [w for p in plans for w in p.words(lo, hi)]
                block = np.empty((hi - lo, len(words)), dtype=np.uint64)
                for k, w in enumerate(words):
                    block[:, k] = w
                # every cell is its bytes padded with NULs to whole words: drop the padding
                f.write(block.tobytes().translate(None, b"\x00"))
        if atomic:
            os.replace(tmp, target)
    except BaseException:
        if atomic:
            tmp.unlink(missing_ok=True)
        raise


def _quote(text: str) -> str:
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _pack(texts: Sequence[bytes]) -> np.ndarray:
    """Byte strings (<= 8 bytes each) as one uint64 word each, padded with NUL bytes."""
    return np.frombuffer(b"".join(t.ljust(8, b"\x00") for t in texts), dtype=np.uint64)


@cache
def _lut(kind: str, digits: int, sep: bytes) -> np.ndarray:
    """Packed words for every value of a digit group (NUL bytes are dropped on output).

    ``s``: 0..9999 then -0..-9999 (index + 10000), no leading zeros; ``z``: zero-padded to
    ``digits``; ``f``: ``'.'`` + zero-padded to ``digits``. ``sep`` (0 or 1 byte) follows.
    """
    width = 4 if kind == "s" else digits
    values = np.arange(10**width)
    table = np.zeros((values.size, 8), dtype=np.uint8)
    first = 0 if kind == "z" else 1  # column 0: '.' for f, the sign for s
    for j in range(width):
        table[:, first + j] = values // 10 ** (width - 1 - j) % 10 + ord("0")
    if kind == "f":
        table[:, 0] = ord(".")
    if sep:
        table[:, first + width] = sep[0]
    if kind == "s":  # blank the leading zeros (the last digit stays: 0 is '0'), add the sign
        for j in range(width - 1):
            table[values < 10 ** (width - 1 - j), first + j] = 0
        negative = table.copy()
        negative[:, 0] = ord("-")
        table = np.concatenate([table, negative])
    return table.view(np.uint64).ravel()


def _word(text: bytes) -> np.uint64:
    return _pack([text])[0]


class _TextPlan:
    """A column formatted in Python (text, or numbers the fast path cannot take).

    A block of cells becomes a NUL-padded fixed-width byte array viewed as words; the width
    is that of the block's longest cell, so one long text costs memory in its block only.
    """

    def __init__(self, cells: list[str], sep: bytes):
        self._cells = [c.replace("\x00", "").encode("utf-8") + sep for c in cells]

    def words(self, lo: int, hi: int):
        cells = self._cells[lo:hi]
        n_words = max(1, -(-max(map(len, cells)) // 8))
        arr = np.array(cells, dtype=f"S{n_words * 8}").view(np.uint64).reshape(-1, n_words)
        return [arr[:, i] for i in range(n_words)]


class _NumberPlan:
    """A float column with fixed decimals, or an integer column (``decimals`` 0, ``ints``)."""

    def __init__(
        self,
        decimals: int,
        int_groups: int,
        sep: bytes,
        values: np.ndarray,
        ints: bool,
        top: float = 0.0,
    ):
        self.d = decimals
        # |x * 10**d - nearest integer| above this may be a tie that the product's rounding
        # (<= half an ulp of the largest scaled value) decided: see words()
        self.tie = 0.5 - max(top * 10.0**decimals, 1.0) * 2.0**-51
        self.values = values
        self.ints = ints
        self.int_groups = int_groups  # digit groups of 4 before the point: 1 or 2
        # digits after the point: a first group of up to 4 with the '.', then groups of 4
        groups = [min(decimals, 4)] if decimals else []
        rest = decimals - 4
        while rest > 0:
            groups.append(min(rest, 4))
            rest -= 4
        self.frac_groups = groups
        self.sep = sep
        self.n_words = int_groups + len(groups)
        last_is_int = not groups
        self.signed = _lut("s", 0, sep if (last_is_int and int_groups == 1) else b"")
        self.signed_last = _lut("s", 0, sep if last_is_int else b"")
        self.zero4 = _lut("z", 4, sep if last_is_int else b"")
        self.frac = [
            _lut("f" if i == 0 else "z", g, sep if i == len(groups) - 1 else b"")
            for i, g in enumerate(groups)
        ]
        self.sep_word = _word(sep)
        self.inf_words = (
            _word(b"inf" + (sep if self.n_words == 1 else b"")),
            _word(b"-inf" + (sep if self.n_words == 1 else b"")),
        )

    def words(self, lo: int, hi: int):
        x = self.values[lo:hi]
        if self.ints:
            neg = x < 0
            a = np.abs(x).astype(np.intp)
            finite = None
        else:
            finite = np.isfinite(x)
            all_finite = bool(finite.all())
            s = x * (10.0**self.d)
            if not all_finite:
                s[~finite] = 0.0
            r = np.rint(s)
            # x * 10**d is itself rounded: where it lands within an ulp of a tie (..5), the
            # direction is unsure; take those few from Python's correctly rounded '%.{d}f'.
            unsure = np.abs(s - r, out=s) > self.tie
            if unsure.any():
                for i in np.flatnonzero(unsure).tolist():
                    text = f"{x[i]:.{self.d}f}"
                    r[i] = float(text.replace(".", "")) if text.strip("-0.") else 0.0
            neg = r < 0
            a = np.abs(r, out=r)
            if all_finite:
                finite = None
        offset = neg.astype(np.intp) * 10000
        out = []
        if self.d:
            p = 10.0**self.d
            ip = np.floor(a / p)
            fp = a - ip * p
            low = fp < 0  # a division rounded up to the next integer
            if low.any():
                ip[low] -= 1
                fp[low] += p
            ipi = ip.astype(np.intp)
        else:
            ipi = a if self.ints else a.astype(np.intp)
            fp = None
        if self.int_groups == 1:
            out.append(self.signed[ipi + offset])
        else:
            high = ipi // 10000
            low4 = ipi - high * 10000
            has_high = high > 0
            out.append(np.where(has_high, self.signed[high + offset], np.uint64(0)))
            out.append(np.where(has_high, self.zero4[low4], self.signed_last[low4 + offset]))
        if fp is not None:
            rest = self.d
            for g, lut in zip(self.frac_groups, self.frac):
                rest -= g
                if rest:
                    scale = 10.0**rest
                    q = np.floor(fp / scale)
                    fp = fp - q * scale
                    out.append(lut[q.astype(np.intp)])
                else:
                    out.append(lut[fp.astype(np.intp)])
        if finite is not None:  # empty cells for NaN, 'inf' / '-inf' for infinities
            bad = ~finite
            xb = x[bad]
            for w in out:
                w[bad] = 0
            out[-1][bad] = self.sep_word
            infs = np.isinf(xb)
            if infs.any():
                first = out[0][bad]
                first[infs] = np.where(xb[infs] > 0, self.inf_words[0], self.inf_words[1])
                if len(out) == 1:
                    first[~infs] = self.sep_word
                out[0][bad] = first
        return out


def _plan(a: np.ndarray, decimals: int | None, sep: bytes):
    """How to format one column: the packed-word fast path when it can, else Python."""
    kind = a.dtype.kind
    if kind in "iu":
        top = max(int(a.max()), -int(a.min())) if a.size else 0
        if top < _MAX_INT_PART:
            groups = 2 if top >= 10000 else 1
            return _NumberPlan(0, groups, sep, a.astype(np.int64, copy=False), ints=True)
        return _TextPlan([str(v) for v in a.tolist()], sep)
    if kind == "f":
        x = a.astype(np.float64, copy=False)
        if decimals is not None and decimals <= _MAX_FAST_DECIMALS:
            finite = x[np.isfinite(x)]
            top = float(np.abs(finite).max()) if finite.size else 0.0
            if top * 10.0**decimals < _MAX_SCALED and top < _MAX_INT_PART - 1:
                groups = 2 if top >= 9999 else 1  # (rounding may carry 9999.99.. to 10000)
                return _NumberPlan(decimals, groups, sep, x, ints=False, top=top)
        return _TextPlan([_format_float(v, decimals) for v in x.tolist()], sep)
    if kind == "b":
        return _TextPlan([str(bool(v)) for v in a.tolist()], sep)
    return _TextPlan([_format_cell(v, decimals) for v in a.tolist()], sep)


def _format_float(v: float, decimals: int | None) -> str:
    if math.isnan(v):
        return ""
    if v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    if decimals is None:
        text = repr(v)  # the shortest text that reads back as the same double
        text = text.removesuffix(".0")
    else:
        text = f"{v:.{decimals}f}"
    if text.startswith("-") and not text.strip("-0."):
        text = text[1:]  # no '-0.0000'
    return text


def _format_cell(v, decimals: int | None) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return _format_float(float(v), decimals)
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, bytes):
        v = v.decode("utf-8", "replace")
    return _quote(str(v))
