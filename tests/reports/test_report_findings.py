"""The PDF says, in words, which sensors were probably swapped and where the walk turned."""

from __future__ import annotations

import shutil

import pytest
from gaitdash.services.errors import Conflict
from gaitdash.services.reports.data import load_session_report
from gaitdash.services.reports.findings import swap_lines, turn_lines
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.testing.reportdata import add_session, build

from tests.helpers.pdf import pdftotext

needs_poppler = pytest.mark.skipif(not shutil.which("pdftotext"), reason="poppler not installed")


@pytest.fixture(scope="module")
def turned_swapped(tmp_path_factory):
    """A 40 s trial with a 180° turn at 20 s, recorded with the two thigh sensors swapped."""
    built = build(tmp_path_factory.mktemp("findings"), sessions=0)
    sid, _trials = add_session(
        built.factory,
        built.patient_id,
        built.user_id,
        trial_s=40.0,
        seed=3,
        turns=((20.0, 180.0, 2.5),),
        swap=(("right_thigh", "left_thigh"),),
    )
    # a walk with a probable swap is out of the default pool: the clinician
    # ticks it to have it reported, and the PDF must then say what was found
    with pytest.raises(Conflict, match="walk 1: sensors probably swapped — resolve"):
        load_session_report(built.read_factory, sid)
    data = load_session_report(built.read_factory, sid, trial_numbers="1")
    return data, session_pdf(data)


def _flat(text: str) -> str:
    return " ".join(text.split())


@needs_poppler
def test_pdf_names_the_swap_and_the_turn(turned_swapped, tmp_path):
    data, pdf = turned_swapped
    (summary,) = data.trial_summaries.values()  # the one walk's own analysis
    # the analysis found them (core/swaps.py, core/turns.py): the report must say so
    assert summary.sensor_swaps is not None and summary.sensor_swaps.findings
    assert len(summary.turns) == 1
    turn = summary.turns[0]
    text = _flat(pdftotext(pdf, tmp_path))
    assert "Sensor check and turns" in text
    assert "WARNING: sensors probably swapped: right thigh and left thigh" in text
    assert f"Turns: 1 (1: {abs(turn.angle_deg):.0f}°" in text
    assert f"{turn.start_s:.1f}–{turn.end_s:.1f} s" in text
    # the turn lies where it was simulated: 20 s on the simulator's clock, whose first 5 s
    # are the calibration, so 15 s on the walk's clock (time 0 = the walk's first sample, as
    # the report's times), about 180°
    assert 14.0 < turn.start_s < 16.0 and 150 < abs(turn.angle_deg) < 210
    n_turn = {
        side: sum(r.reason == "turn" for r in summary.sides[side].rejections)
        for side in ("right", "left")
    }
    assert sum(n_turn.values()) >= 1
    assert (
        f"Cycles rejected for overlapping a turn: right {n_turn['right']}, left {n_turn['left']}"
        in text
    )


def test_plain_walk_says_no_swap_and_no_turn(tmp_path):
    built = build(tmp_path / "plain", sessions=1)
    data = load_session_report(built.read_factory, built.session_ids[0])
    (summary,) = data.trial_summaries.values()
    assert swap_lines(summary) == ["Sensor check: no sign of swapped sensors."]
    assert turn_lines(summary)[0] == "Turns: none detected."


@needs_poppler
def test_each_pooled_walk_has_its_own_check(tmp_path):
    """A visit of two walks: the PDF names the check and the turns per walk, from each walk's
    own stored analysis (a pooled summary has no swap check of its own)."""
    built = build(tmp_path / "two", sessions=1, n_trials=2)
    data = load_session_report(built.read_factory, built.session_ids[0])
    assert sorted(data.trial_summaries) == sorted(built.trial_ids[0])
    text = _flat(pdftotext(session_pdf(data), tmp_path))
    for n in (1, 2):
        assert f"Walk {n}: Sensor check: no sign of swapped sensors." in text
        assert f"Walk {n}: Turns: none detected." in text
    assert "not done (this analysis was stored before" not in text


def test_the_recording_warnings_are_printed_and_the_swap_ones_once(turned_swapped):
    """The analysis's own warnings (samples missing and why) are printed as warnings in the
    findings; the swap warning of the same list is not printed a second time."""
    from dataclasses import replace

    from gaitdash.services.reports.findings import findings_story, recording_lines
    from gaitdash.services.reports.layout import styles

    data, _ = turned_swapped
    (summary,) = data.trial_summaries.values()
    missing = (
        "2.3 s of the walk (230 of 4000 samples) had a sensor missing (pelvis 2.3 s); the "
        "computer was the likely cause, not a sensor: close other programs"
    )
    with_gap = replace(summary, warnings=(*summary.warnings, missing))
    assert any(w.startswith("Sensors probably swapped") for w in with_gap.warnings)
    assert recording_lines(with_gap) == [f"WARNING: {missing}"]
    assert recording_lines(summary) == []
    story = findings_story([("Walk 1", with_gap)], styles())
    text = [getattr(p, "text", "") for p in story]
    assert sum(missing in t for t in text) == 1
    assert sum("sensors probably swapped" in t for t in text) == 1
