"""One word per thing in the browser: the calibration's length, the angles' names and signs and
the text field limits come from the server (GET /api/parameters), so frontend/js holds no copy
of them."""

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


def test_the_field_limits_are_the_servers():
    """No maxlength or minlength written as a number, and no password length of the page's
    own ("at least 8 characters", ``length < 8``): every field reads ``limitsNow()``, the
    ``limits`` the server serves (storage.limits)."""
    from gaitdash.storage import limits

    src = _sources()
    assert "limits" in src["parameters.js"] and "limitsNow" in src["screens/login.js"]
    html = "\n".join(p.read_text(encoding="utf-8") for p in JS.parent.glob("*.html"))
    for name, text in {**src, "html": html}.items():
        assert not re.search(r"(maxlength|minlength)[\"']?\s*[:=]\s*[\"']?\d", text, re.I), name
        assert not re.search(rf"\b{limits.PASSWORD_MIN}\s+characters", text), name
        for line in text.splitlines():
            if "password" in line.lower():
                assert not re.search(r"\.length\s*<=?\s*\d", line), (name, line)
