"""``gaitdash validate-joint``: the paper's rigid two-segment joint experiment in simulation.

Prints Tables 8 (RMSE), 9 (CCC) and 7 (test-retest ICC(A,1)) of the paper's Section 5.2 for
the simulated rig with realistic sensor errors (``gaitdash.lab.validation``), and with
``--out DIR`` writes ``rmse.csv``, ``ccc.csv``, ``icc.csv`` and ``tables.txt`` there.
Undefined statistics are ``nan`` in the CSV files and ``-`` in the text.

Also the reader of the dfjimu two-IMU recordings (:func:`load_dfjimu_mat`), the file side of
``gaitdash.lab.validation.two_imu_recording``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ANGLE_LABELS = {"alpha": "α", "beta": "β", "gamma": "γ"}
MAX_SESSIONS = 10
MAX_TRIALS = 1000


# --- dfjimu .mat files ---------------------------------------------------------------------
def load_dfjimu_mat(path):
    """Read a dfjimu ``data_*.mat`` file into a ``TwoImuRecording``.

    Raises ``OSError`` when the file cannot be opened and ``DataFileError`` (a ``CoreError``)
    when it is not a MATLAB v5 file or lacks the expected ``data`` struct.
    """
    import scipy.io

    from ..lab.validation import DataFileError, two_imu_recording

    path = Path(path)
    with open(path, "rb") as fh:  # OSError (missing, unreadable) propagates as is
        head = fh.read(128)
    if head[:8] == b"\x89HDF\r\n\x1a\n" or b"MATLAB 7.3" in head:
        raise DataFileError(
            f"{path}: MATLAB v7.3 (HDF5) files are not supported; save it with -v7 or earlier"
        )
    try:
        mat = scipy.io.loadmat(path)
    except Exception as exc:  # loadmat raises many types on garbage
        raise DataFileError(
            f"{path}: not a readable MATLAB .mat file ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else 'no detail'})"
        ) from None
    return two_imu_recording(mat, str(path))


# --- options -------------------------------------------------------------------------------
def _whole(text: str, name: str, low: int, high: int | None = None) -> int:
    from . import UsageError

    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a whole number, got '{text}'") from None
    if value < low or (high is not None and value > high):
        span = f"between {low} and {high}" if high is not None else f">= {low}"
        raise UsageError(f"{name} must be {span}, got {value}")
    return value


def _one_line_errors(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make argparse's own errors (unknown option, missing value) one ``error:`` line."""

    def error(message: str):
        print(f"error: {p.prog.split()[-1]}: {message}", file=sys.stderr)
        sys.exit(2)

    parse_known = p.parse_known_args

    def strict(args=None, namespace=None):
        ns, extras = parse_known(args, namespace)
        if extras:
            error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras

    # this one sub-parser's instance only (argparse builds it, so no subclass can be chosen)
    p.error = error  # type: ignore[method-assign]
    p.parse_known_args = strict  # type: ignore[method-assign]
    return p


# --- rendering -----------------------------------------------------------------------------
def _fmt(v: float, digits: int = 2) -> str:
    return "-" if not np.isfinite(v) else f"{v:.{digits}f}"


def _posture_header(postures) -> list[str]:
    return [f"{p:g}" for p in postures]


def _text_table(title: str, header: list[str], rows: list[list[str]], notes=()) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def line(r: list[str]) -> str:
        cells = enumerate(zip(r, widths, strict=True))
        return "  ".join(c.rjust(w) if i > 1 else c.ljust(w) for i, (c, w) in cells)

    out = [title, line(header), "-" * len(line(header))]
    out += [line(r) for r in rows]
    out += [f"  {n}" for n in notes]
    return "\n".join(out)


def _angle_rows(reps, values, extra, digits: int = 2) -> list[list[str]]:
    """Rows J x angle: per-posture values then extra columns (each a (4, 3) array)."""
    from ..lab.validation import ANGLES

    rows = []
    for j, rep in enumerate(reps):
        for k, a in enumerate(ANGLES):
            rows.append(
                [
                    rep if k == 0 else "",
                    ANGLE_LABELS[a],
                    *(_fmt(v, digits) for v in values[j, k]),
                    *(_fmt(e[j, k], digits) for e in extra),
                ]
            )
    return rows


def render(v) -> str:
    """The three tables of a ``JointValidation`` as text (Tables 8, 9 and 7 layouts)."""
    r, c, i = v.rmse, v.ccc, v.icc
    posts = _posture_header(r.postures_deg)
    n = ", ".join(f"{j} {k}" for j, k in r.n_trials.items())
    m = v.model
    kind = "ideal (no sensor error)" if m.is_ideal else "default" if m == type(m)() else "custom"
    head = (
        f"Rigid two-segment joint, simulated: {v.n_sessions} session(s) x {v.n_trials} "
        f"trials, seed {v.seed}; sensor error model: {kind}"
    )
    parts = [head]
    parts.append(
        _text_table(
            f"Table 8 - RMSE (deg) against the goniometer, session {r.session + 1} "
            f"(trials per representation: {n})",
            ["Joint", "Angle", *posts, "Max"],
            _angle_rows(r.representations, r.values, [r.maximum]),
        )
    )
    parts.append(
        _text_table(
            f"Table 9 - Lin's CCC against the goniometer, session {c.session + 1} "
            "(posture p: trials at 0 deg and at p)",
            ["Joint", "Angle", *posts, "All", "Min"],
            _angle_rows(c.representations, c.values, [c.overall, c.minimum], digits=3),
            notes=v.notes[:2],
        )
    )
    if i is None:
        parts.append("Table 7 - test-retest ICC(A,1): needs --sessions 2 or more.")
    else:
        from ..lab.validation import ANGLES

        rows = []
        for j, rep in enumerate(i.representations):
            cells = [rep]
            for k, _ in enumerate(ANGLES):
                ci = (
                    f"{_fmt(i.ci_low[j, k], 3)} to {_fmt(i.ci_high[j, k], 3)}"
                    if np.isfinite(i.ci_low[j, k])
                    else "-"
                )
                cells += [_fmt(i.icc[j, k], 3), ci]
            rows.append(cells)
        header = ["Joint", "α", "95% CI", "β", "95% CI", "γ", "95% CI"]
        subj = ", ".join(f"{j} {k}" for j, k in i.n_subjects.items())
        parts.append(
            _text_table(
                f"Table 7 - test-retest ICC(A,1), {i.n_sessions} sessions (subjects: {subj})",
                header,
                rows,
                notes=v.notes[2:],
            )
        )
    return "\n\n".join(parts) + "\n"


def _write_csv(path: Path, header: list[str], rows: list[list]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow(
                [
                    ("nan" if not np.isfinite(x) else f"{x:.6g}") if isinstance(x, float) else x
                    for x in row
                ]
            )


def write_tables(v, out: Path) -> dict[str, Path]:
    """Write rmse.csv, ccc.csv, icc.csv (when there are 2+ sessions) and tables.txt."""
    from ..lab.validation import ANGLES

    out.mkdir(parents=True, exist_ok=True)
    files = {}
    r, c, i = v.rmse, v.ccc, v.icc
    posts = _posture_header(r.postures_deg)
    rows = [
        [rep, a, *map(float, r.values[j, k]), float(r.maximum[j, k])]
        for j, rep in enumerate(r.representations)
        for k, a in enumerate(ANGLES)
    ]
    files["rmse"] = out / "rmse.csv"
    _write_csv(files["rmse"], ["representation", "angle", *posts, "max"], rows)
    rows = [
        [rep, a, *map(float, c.values[j, k]), float(c.overall[j, k]), float(c.minimum[j, k])]
        for j, rep in enumerate(c.representations)
        for k, a in enumerate(ANGLES)
    ]
    files["ccc"] = out / "ccc.csv"
    _write_csv(files["ccc"], ["representation", "angle", *posts, "all", "min"], rows)
    if i is not None:
        rows = [
            [
                rep,
                a,
                float(i.icc[j, k]),
                float(i.ci_low[j, k]),
                float(i.ci_high[j, k]),
                i.n_subjects[rep],
                i.n_sessions,
            ]
            for j, rep in enumerate(i.representations)
            for k, a in enumerate(ANGLES)
        ]
        files["icc"] = out / "icc.csv"
        _write_csv(
            files["icc"],
            ["representation", "angle", "icc", "ci_low", "ci_high", "n_subjects", "n_sessions"],
            rows,
        )
    files["text"] = out / "tables.txt"
    files["text"].write_text(render(v), encoding="utf-8")
    return files


# --- command -------------------------------------------------------------------------------
def cmd_validate_joint(args) -> int:
    from ..lab.validation import SensorErrorModel, validate_joint

    sessions = _whole(args.sessions, "--sessions", 1, MAX_SESSIONS)
    trials = _whole(args.trials, "--trials", 2, MAX_TRIALS)
    seed = _whole(args.seed, "--seed", 0)
    model = SensorErrorModel.ideal() if args.ideal else SensorErrorModel()
    result = validate_joint(sessions, trials, seed, model)
    sys.stdout.write(render(result))
    if args.out:
        files = write_tables(result, Path(args.out))
        print(f"wrote {', '.join(p.name for p in files.values())} to {Path(args.out).resolve()}")
    return 0


def register(sub) -> None:
    """Add this module's commands to the ``gaitdash`` parser."""
    p = sub.add_parser(
        "validate-joint",
        help="simulate the paper's rigid-joint experiment; print its RMSE, CCC and ICC tables",
        description=__doc__.splitlines()[0].split(": ", 1)[1],
    )
    p.add_argument("--sessions", default="2", help="sessions (days) for the test-retest ICC")
    p.add_argument("--trials", default="20", help="trials per session (IMUs 3/4 swap holders)")
    p.add_argument("--seed", default="0", help="seed of the rig, the devices and the noise")
    p.add_argument("--out", default=None, help="folder for rmse.csv, ccc.csv, icc.csv, tables.txt")
    p.add_argument(
        "--ideal", action="store_true", help="no sensor error (the paper's Section 5.1 simulation)"
    )
    p.set_defaults(func=cmd_validate_joint)
    _one_line_errors(p)
