"""OpenSense's Xsens MTw example walk (``../shared/data/opensense_example``: 7 sensors, ~5 s
standing, then walking) as a gaitdash recording CSV, and the ``gaitdash`` command run to
success."""

from __future__ import annotations

import subprocess
from pathlib import Path

from gaitdash.testing.procs import gaitdash

#: the example's sensor ids -> gaitdash segments (its torso sensor, 00B42268, is left out)
MAP = (
    "00B42279=pelvis,00B4227C=right_thigh,00B4227D=right_shank,00B421EF=right_foot,"
    "00B421EE=left_thigh,00B421ED=left_shank,00B421E6=left_foot"
)


def run(*args) -> subprocess.CompletedProcess[str]:
    """``gaitdash ARGS`` (up to 300 s), which must succeed."""
    proc = gaitdash(*args, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc


def opensense_walk(shared_data: Path, out: Path) -> Path:
    """The example walk converted (``gaitdash convert xsens``) to the recording CSV ``out``:
    the seven gaitdash sensors (the torso is not a gaitdash segment), the pelvis sensor
    facing forward along z (OpenSense: ``base_heading_axis = z``). Returns ``out``."""
    files = sorted((shared_data / "opensense_example" / "IMUData").glob("*.txt"))
    files = [f for f in files if not f.stem.endswith("00B42268")]
    run("convert", "xsens", *files, "--map", MAP, "--out", out, "--pelvis-forward", "z")
    return out
