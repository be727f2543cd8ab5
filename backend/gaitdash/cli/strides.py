"""``strides.csv`` for ``gaitdash analyze`` and ``gaitdash events`` (not a command itself).

Written when at least one analysed foot has gyroscope and accelerometer columns; otherwise
no file and one line saying why. See :mod:`gaitdash.core.trajectory` for the method and
``docs/formats.md`` for the file.
"""

from __future__ import annotations

from pathlib import Path


def write_stride_file(recording, cycles: dict, toe_off_idx: dict, out_dir: Path) -> str:
    """Compute the accepted strides' parameters, write ``out_dir/strides.csv``; the line to print.

    ``cycles`` side -> ``Cycles`` (only the accepted ones are written); ``toe_off_idx``
    side -> every toe off of that foot (sample indices).
    """
    from ..core.trajectory import recording_strides
    from ..formats.strides import write_strides

    strides, why = recording_strides(recording, cycles, toe_off_idx)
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
