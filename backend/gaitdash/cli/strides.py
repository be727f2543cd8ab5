"""``strides.csv`` for ``gaitdash analyze`` and ``gaitdash events`` (not a command itself).

Written when at least one analysed foot has gyroscope and accelerometer columns; otherwise
no file and one line saying why. See :mod:`gaitdash.core.trajectory` for the method and
``docs/formats.md`` for the file.
"""

from __future__ import annotations

from pathlib import Path


def write_stride_file(strides: dict, why: dict, cycles: dict, out_dir: Path) -> str:
    """Write the accepted strides' parameters to ``out_dir/strides.csv``; the line to print.

    ``strides`` side -> ``StrideParameters`` of every candidate cycle; ``why`` side -> the
    reason a side has none; ``cycles`` side -> ``Cycles`` (only the accepted are written).
    """
    from ..formats.strides import write_strides

    if not strides:
        reasons = "; ".join(why.values()) or "no foot sensor was analysed"
        return f"no strides.csv: stride length needs foot gyroscope and accelerometer ({reasons})"
    accepted = {s: sp.select(cycles[s].accepted) for s, sp in strides.items()}
    path = Path(out_dir) / "strides.csv"
    n = write_strides(path, accepted)
    line = f"strides in {path.resolve()} ({n} strides: " + ", ".join(
        f"{s} {len(sp)}" for s, sp in accepted.items()
    )
    line += ")"
    if why:
        line += "; left out: " + "; ".join(why.values())
    return line
