"""A stored walk analysed again from its export: the recording CSV a server exports, run
through ``gaitdash analyze`` with the calibration window the export names."""

from __future__ import annotations

import json
from pathlib import Path

from gaitdash.testing.procs import gaitdash


def analyze_export(csv_text: str, work_dir: Path) -> dict:
    """Write ``csv_text`` (``GET /api/trials/{id}/recording.csv``) to ``work_dir/t.csv``,
    run ``gaitdash analyze`` on it with its ``# calibration_window_s`` (seconds) into
    ``work_dir/o`` (up to 120 s) and return the ``summary.json`` it writes."""
    work_dir = Path(work_dir)
    (work_dir / "t.csv").write_text(csv_text)
    window = next(ln.split(": ")[1] for ln in csv_text.splitlines() if "calibration_window_s" in ln)
    proc = gaitdash(
        "analyze", work_dir / "t.csv", "--out", work_dir / "o", "--calibration", window, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads((work_dir / "o" / "summary.json").read_text())
