"""One word per thing in the browser: the calibration's length and the angles' names and signs
come from the server (GET /api/parameters), so frontend/js holds no copy of them."""

from __future__ import annotations

import re
from pathlib import Path

JS = Path(__file__).resolve().parents[1] / "frontend" / "js"


def _sources() -> dict[str, str]:
    return {str(p.relative_to(JS)): p.read_text(encoding="utf-8") for p in JS.rglob("*.js")}


def test_the_calibration_length_is_the_servers():
    """No hard-coded calibration seconds ("5 s", "5 seconds", a constant of 5): the step
    counts down calibration_window_s as the server serves it."""
    src = _sources()
    cal = src["screens/session-calibration.js"]
    assert "calibration_window_s" in cal
    assert not re.search(r"CALIBRATION_S\s*=\s*\d", cal)
    for name, text in src.items():
        for line in text.splitlines():
            if re.search(r"calibrat|countdown|hold still", line, re.IGNORECASE):
                assert not re.search(r"(?<![\d.])5(\.0)?\s*(s\b|sec|seconds)", line), (name, line)
                assert not re.search(r'["\']5["\']', line), (name, line)


def test_the_angle_signs_are_the_servers():
    """The charts' captions are the angle catalogue's ``signs``; no file spells a sign
    convention of its own ("abduction +", "valgus (+)")."""
    src = _sources()
    assert "angleById" in src["parameters.js"] and ".signs" in src["charts.js"]
    assert ".short" in src["charts.js"] and "GVS_LABELS" not in src["charts.js"]
    for name, text in src.items():
        assert not re.search(
            r"(flexion|abduction|adduction|eversion|internal|valgus|varus)\s*\(?\+", text
        ), name
        assert not re.search(r"(flex/ext|ab/add|dorsi/plantar|ev/inv)", text), name
