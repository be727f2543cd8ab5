"""One name per thing for the clinician. The walk's PDF and the visit's PDF
have different file names (before, both were ``..._session-<id>_<date>.pdf``)."""

from __future__ import annotations

import pytest
from gaitdash.services.reports.data import load_session_report, report_filename
from gaitdash.testing.reportdata import build


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return build(tmp_path_factory.mktemp("names"), n_trials=2, trial_s=15.0, identifier="MRN-5")


@pytest.mark.parametrize(
    ("choice", "scope"),
    [
        ({}, "visit"),
        ({"trial_numbers": "2"}, "walk-2"),
        ({"trial_numbers": "1,2"}, "walks-1-2"),
        ({"trial_id": 1}, "walk-1"),  # by trial id, as the walk's results page asks
    ],
)
def test_each_report_has_its_own_file_name(built, choice, scope):
    sid = built.session_ids[0]
    if "trial_id" in choice:
        choice = {"trial_id": built.trial_ids[0][choice["trial_id"] - 1]}
    data = load_session_report(built.read_factory, sid, **choice)
    assert report_filename(data) == f"gaitdash_MRN-5_session-{sid}-{scope}_2026-01-10.pdf"
