"""A fast CSV table writer: numbers formatted without a per-value Python loop.

Each value is rounded to a scaled integer, its digit groups are looked up in small tables
of packed 8-byte words, the words of all columns are laid out in one ``uint64`` matrix and
the padding bytes are deleted in one ``bytes.translate`` pass. The digits are those of
Python's ``f"{value:.{decimals}f}"``.

:func:`write_table` writes a plain table; :func:`write_rows` adds what the file formats on
top of it need (a preamble, other separators, a custom header, an atomic rename), e.g. the
recording CSV (``recording_csv``), the OpenSim ``.sto`` (``opensim``) and the export CSVs
(``exports``).
"""

from __future__ import annotations

import gzip
import math
import os
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path

import numpy as np

from .files import Target, write_to

__all__ = ["write_rows", "write_table"]


def write_table(
    path: Target,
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
    rounded, ties to even). A path ending in ``.gz`` is gzip-compressed; a file object
    (binary or text) gets the table as it is, from its current position.
    """
    if isinstance(decimals, Mapping):
        write_rows(path, columns, decimals, 4, "")
    else:
        write_rows(path, columns, {}, decimals, "")


#: rows formatted per block: the block's temporaries stay in the CPU cache
_BLOCK_ROWS = 16384
#: the fast formatter needs |value| * 10**decimals well inside a double's exact integers (ties,
#: see _NumberPlan.words) and < 10**8 before the point
_MAX_SCALED = 2.0**48
_MAX_INT_PART = 10**8
_MAX_FAST_DECIMALS = 12


def write_rows(
    path: Target,
    columns: Mapping[str, np.ndarray | Sequence],
    decimals: Mapping[str, int | None],
    default: int | None,
    preamble: str,
    separators: Mapping[str, bytes] | None = None,
    header: str | None = None,
    atomic: bool = False,
) -> None:
    """Write the rows of ``columns`` after ``preamble`` and a header row.

    ``decimals`` per column as in :func:`write_table`, ``default`` for the columns it does
    not name (``None``: the shortest exact text). ``separators`` gives the byte that follows
    a column's cells (default ``,``; the last column always ends the line); ``header``
    replaces the comma-joined column names; ``atomic`` writes a temporary file next to
    ``path`` and renames it when complete (a file object is written directly).
    """
    if not columns:
        raise ValueError("write_table needs at least one column")
    names = [str(n) for n in columns]
    arrays = [np.asarray(v) for v in columns.values()]
    n = arrays[0].shape[0]
    for name, a in zip(names, arrays, strict=True):
        if a.shape != (n,):
            raise ValueError(f"column {name!r} has shape {a.shape}, expected ({n},)")
    plans = []
    separators = separators or {}
    for j, (name, a) in enumerate(zip(names, arrays, strict=True)):
        sep = b"\n" if j == len(arrays) - 1 else separators.get(name, b",")
        d = decimals.get(name, default)
        if d is not None and (not isinstance(d, (int, np.integer)) or d < 0):
            raise ValueError(f"decimals for column {name!r} must be a non-negative int or None")
        plans.append(_plan(a, None if d is None else int(d), sep))
    if header is None:
        header = ",".join(_quote(n) for n in names) + "\n"

    def emit(f) -> None:
        f.write((preamble + header).encode("utf-8"))
        for lo in range(0, n, _BLOCK_ROWS):
            hi = min(n, lo + _BLOCK_ROWS)
            words = [w for p in plans for w in p.words(lo, hi)]
            block = np.empty((hi - lo, len(words)), dtype=np.uint64)
            for k, w in enumerate(words):
                block[:, k] = w
            # every cell is its bytes padded with NULs to whole words: drop the padding
            f.write(block.tobytes().translate(None, b"\x00"))

    if not isinstance(path, (str, os.PathLike)):
        emit(write_to(path))
        return
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp") if atomic else target
    opener = gzip.open if str(path).endswith(".gz") else open
    try:
        with opener(tmp, "wb") as f:
            emit(f)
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
        # (<= half an ulp of the largest scaled value) decided: see _magnitudes()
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
        """The packed text words of rows ``lo:hi``: one uint64 array per word of the cell."""
        x = self.values[lo:hi]
        neg, a, finite = self._magnitudes(x)
        offset = neg.astype(np.intp) * 10000
        ipi, fp = self._split(a)
        out = self._int_words(ipi, offset)
        if fp is not None:
            out += self._frac_words(fp)
        if finite is not None:
            self._mark_non_finite(out, x, finite)
        return out

    def _magnitudes(self, x: np.ndarray):
        """Sign, magnitude (integers: the value; floats: the value × 10**d, rounded) and
        where the value is finite (None when every value is)."""
        if self.ints:
            return x < 0, np.abs(x).astype(np.intp), None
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
        return neg, np.abs(r, out=r), None if all_finite else finite

    def _split(self, a: np.ndarray):
        """The magnitude's integer part (intp) and its fraction × 10**d (None without
        decimals)."""
        if not self.d:
            return (a if self.ints else a.astype(np.intp)), None
        p = 10.0**self.d
        ip = np.floor(a / p)
        fp = a - ip * p
        low = fp < 0  # a division rounded up to the next integer
        if low.any():
            ip[low] -= 1
            fp[low] += p
        return ip.astype(np.intp), fp

    def _int_words(self, ipi: np.ndarray, offset: np.ndarray) -> list:
        """The signed integer part: one word, or two when it has more than four digits."""
        if self.int_groups == 1:
            return [self.signed[ipi + offset]]
        high = ipi // 10000
        low4 = ipi - high * 10000
        has_high = high > 0
        return [
            np.where(has_high, self.signed[high + offset], np.uint64(0)),
            np.where(has_high, self.zero4[low4], self.signed_last[low4 + offset]),
        ]

    def _frac_words(self, fp: np.ndarray) -> list:
        """The decimals, in groups of up to four digits."""
        out = []
        rest = self.d
        for g, lut in zip(self.frac_groups, self.frac, strict=True):
            rest -= g
            if rest:
                scale = 10.0**rest
                q = np.floor(fp / scale)
                fp = fp - q * scale
                out.append(lut[q.astype(np.intp)])
            else:
                out.append(lut[fp.astype(np.intp)])
        return out

    def _mark_non_finite(self, out: list, x: np.ndarray, finite: np.ndarray) -> None:
        """Empty cells for NaN, 'inf' / '-inf' for infinities (in place)."""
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


def _plan(a: np.ndarray, decimals: int | None, sep: bytes):
    """How to format one column: the packed-word fast path when it can, else Python."""
    kind = a.dtype.kind
    if kind in "iu":
        top: float = max(int(a.max()), -int(a.min())) if a.size else 0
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
