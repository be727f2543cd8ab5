"""Export files of a trial: CSV tables with a metadata header, an OpenSim ``.mot`` of the
joint angles, and the zip that holds them (with the quaternion ``.sto`` of ``opensim.py``).

CSV files here start with ``# key: value`` lines (the metadata), then one header row whose
names carry their unit (``time_s``, ``right_knee_flexion_deg``, ``stance_percent``), then
the rows. Cells that hold user text (patient identifier, notes, ...) are neutralised against
CSV/formula injection: text starting with ``=``, ``+``, ``-``, ``@``, a tab or a carriage
return gets a leading ``'`` so that a spreadsheet shows it as text instead of evaluating it.
Numbers are never neutralised (``-12.5`` stays a number).
"""

from __future__ import annotations

import csv
import io
import re
import unicodedata
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from datetime import date
from typing import Any

import numpy as np

__all__ = [
    "csv_bytes",
    "metadata_header",
    "mot_bytes",
    "neutralise",
    "read_mot",
    "safe_filename",
    "slug",
    "zip_bytes",
]

#: one column of a table: a numpy array or a list (numbers, text, None for empty cells)
Column = np.ndarray | Sequence[Any]

_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def neutralise(value) -> str:
    """User text as a harmless CSV cell: a leading ``'`` when it could start a formula."""
    text = "" if value is None else str(value)
    return "'" + text if text.startswith(_FORMULA_START) else text


def _one_line(value) -> str:
    return " ".join(("" if value is None else str(value)).split())


def _header_value(value) -> str:
    """A header value on one line in which no spreadsheet cell can start a formula: a
    spreadsheet splits the line at ``,`` and ``;``, so every piece that starts (after spaces)
    with a formula character or a quote gets the leading ``'``."""
    text = neutralise(_one_line(value))
    pieces = re.split(r"([,;])", text)
    for i in range(0, len(pieces), 2):
        piece = pieces[i]
        body = piece.lstrip()
        if i and body.startswith((*_FORMULA_START, '"')):
            pieces[i] = piece[: len(piece) - len(body)] + "'" + body
    return "".join(pieces)


def metadata_header(meta: Mapping[str, object]) -> str:
    """``# key: value`` lines; values on one line and neutralised (they may be user text),
    every comma- or semicolon-separated piece included (``A,=HYPERLINK(..)`` would start a
    cell with ``=``)."""
    out = []
    for key, value in meta.items():
        k = re.sub(r"[^a-z0-9_]", "_", str(key).lower())
        out.append(f"# {k}: {_header_value(value)}\n")
    return "".join(out)


def _fmt_column(values, decimals: int | None) -> list[str]:
    a = np.asarray(values)
    if a.dtype.kind in "fc":
        d = 4 if decimals is None else decimals
        return ["" if not np.isfinite(v) else f"{v:.{d}f}" for v in a.astype(float)]
    if a.dtype.kind in "iub":
        return [str(int(v)) for v in a]
    return ["" if v is None else str(v) for v in a]


def csv_bytes(
    meta: Mapping[str, object],
    columns: Mapping[str, Column],
    decimals: Mapping[str, int] | None = None,
    user_text: Iterable[str] = (),
) -> bytes:
    """A CSV table: metadata header, header row, rows. ``user_text`` names the columns that
    hold user-entered text (neutralised); other text columns are written as they are."""
    decimals = decimals or {}
    user = set(user_text)
    if not user:  # the fast formatter of the recording CSV writer (same digits as f"{v:.Nf}")
        return _fast_csv(metadata_header(meta), columns, decimals)
    names = list(columns)
    cols = [_fmt_column(columns[n], decimals.get(n)) for n in names]
    cols = [
        [neutralise(v) for v in c] if n in user else c for n, c in zip(names, cols, strict=True)
    ]
    n_rows = len(cols[0]) if cols else 0
    if any(len(c) != n_rows for c in cols):
        raise ValueError("columns of different lengths")
    buf = io.StringIO()
    buf.write(metadata_header(meta))
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    w.writerows(zip(*cols, strict=True))  # lengths checked above
    return buf.getvalue().encode("utf-8")


def _fast_csv(preamble: str, columns: Mapping[str, Column], decimals: Mapping[str, int]) -> bytes:
    from .table import write_rows

    cols = {
        k: (
            np.asarray(v, dtype=object)
            if not isinstance(v, np.ndarray) and len(v) and isinstance(v[0], str)
            else np.asarray(v)
        )
        for k, v in columns.items()
    }
    buf = io.BytesIO()
    write_rows(buf, cols, decimals, 4, preamble)
    return buf.getvalue()


def mot_bytes(
    name: str, time_s: np.ndarray, columns: Mapping[str, np.ndarray], decimals: int = 6
) -> bytes:
    """An OpenSim motion file (``.mot``, Storage version 1) of angles in degrees.

    Header: the name, ``version=1``, ``nRows``, ``nColumns`` (time included),
    ``inDegrees=yes``, ``endheader``; then a tab-separated row of column labels starting
    with ``time`` and one row per sample. NaN is written ``NaN`` (OpenSim reads it).
    """
    t = np.asarray(time_s, float)
    labels = list(columns)
    for lab in labels:
        if not lab or any(ch in lab for ch in "\t\r\n "):
            raise ValueError(f"bad .mot column label {lab!r}")
    data = np.column_stack([t] + [np.asarray(columns[k], float) for k in labels])
    title = re.sub(r"[\r\n]", " ", name) or "angles"
    head = (
        f"{title}\nversion=1\nnRows={data.shape[0]}\nnColumns={data.shape[1]}\n"
        "inDegrees=yes\nendheader\n" + "\t".join(["time", *labels]) + "\n"
    )
    buf = io.BytesIO()
    np.savetxt(buf, data, fmt=f"%.{decimals}f", delimiter="\t")
    body = buf.getvalue().replace(b"nan", b"NaN")
    return head.encode("utf-8") + body


def read_mot(data: bytes) -> tuple[dict[str, str], np.ndarray, dict[str, np.ndarray]]:
    """Parse a ``.mot`` (as written by :func:`mot_bytes`): header, time, columns."""
    text = data.decode("utf-8")
    head, _, rest = text.partition("endheader\n")
    header = {}
    for i, line in enumerate(head.splitlines()):
        k, sep, v = line.partition("=")
        header[k.strip() if sep else ("name" if i == 0 else line)] = v.strip() if sep else line
    lines = rest.splitlines()
    labels = lines[0].split("\t")
    arr = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter="\t", ndmin=2)
    return header, arr[:, 0], {lab: arr[:, j] for j, lab in enumerate(labels) if j > 0}


def slug(text: str | None, max_len: int = 40) -> str:
    """ASCII letters, digits and single hyphens only (never a path character)."""
    t = unicodedata.normalize("NFKD", text or "").encode("ascii", "ignore").decode("ascii")
    t = re.sub(r"[^A-Za-z0-9]+", "-", t).strip("-").lower()
    return t[:max_len].strip("-")


def safe_filename(*parts: str | int | None, ext: str) -> str:
    """``gaitdash-<slug>-<ids>.<ext>``: the parts slugged, empty ones dropped."""
    words = ["gaitdash"] + [s for s in (slug(str(p)) for p in parts if p is not None) if s]
    ext = slug(ext) or "bin"
    return "-".join(words)[:120] + "." + ext


def file_word(text: str | None, max_len: int = 40) -> str:
    """One word of a file name: ASCII letters (case kept), digits and single hyphens."""
    t = unicodedata.normalize("NFKD", text or "").encode("ascii", "ignore").decode("ascii")
    t = re.sub(r"[^A-Za-z0-9]+", "-", t).strip("-")
    return t[:max_len].strip("-")


def dated_filename(identifier: str | None, what: str, day: date | None, ext: str) -> str:
    """``gaitdash_<identifier>_<what>_<YYYY-MM-DD>.<ext>``, e.g.
    ``gaitdash_MRN-123_session-4_2026-12-17.pdf``: the identifier's case is kept, every
    character unsafe in a file name (path separators, quotes, dots, control characters,
    spaces) becomes a hyphen; an empty word is left out."""
    words = ["gaitdash", file_word(identifier), file_word(what)]
    if day is not None:
        words.append(day.isoformat())
    return "_".join(w for w in words if w) + "." + (slug(ext) or "bin")


def zip_bytes(files: Mapping[str, bytes]) -> bytes:
    """A deflated zip of ``name -> content`` (names are ours: no user text in them)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for name, content in files.items():
            if "/" in name or "\\" in name or name.startswith("."):
                raise ValueError(f"bad member name {name!r}")
            info = zipfile.ZipInfo(name, date_time=(2000, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, content, compresslevel=1)  # fast; the size is mostly digits
    return buf.getvalue()
