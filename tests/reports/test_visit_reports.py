"""The session PDF, the CLI and the comparison report on a pooled visit: the walks named with
their labels, notes and cycle counts, the visit notes, a choice of walks by number."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
from gaitdash.services import session_pool
from gaitdash.services.reports.compare_report import compare_pdf
from gaitdash.services.reports.data import load_session_report
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AuditRepo
from gaitdash.testing import reportdata

from .test_reports import needs_poppler, pdftotext


@pytest.fixture(scope="module")
def two_visits(tmp_path_factory):
    """Visit 1: walk 1 normal (barefoot), walk 2 stiff right knee, walk 3 a false start,
    walk 4 left out. Visit 2 (a month later): two stiff-knee walks."""
    d = tmp_path_factory.mktemp("visits")
    b, ids = reportdata.session_with_trials(
        d,
        [
            dict(preset="normal", seconds=20),
            dict(preset="stiff_knee", seconds=20, stride_time_s=1.3),
            dict(preset="normal", seconds=1.5),
            dict(preset="normal", seconds=10),
        ],
    )
    session_pool.update_trial(b.factory, ids[0], {"label": "barefoot", "notes": "No aid, steady."})
    session_pool.update_trial(b.factory, ids[1], {"label": "with orthosis"})
    session_pool.update_trial(
        b.factory, ids[3], {"excluded_from_reports": True, "excluded_reason": "phone call"}
    )
    sid2 = reportdata.new_session(b, started_at=dt.datetime(2026, 4, 10, 9, 30, tzinfo=dt.UTC))
    ids2 = [
        reportdata.add_trial(b.factory, sid2, preset="stiff_knee", seconds=20, seed=10 + k)
        for k in range(2)
    ]
    b.session_ids.append(sid2)
    b.trial_ids.append(ids2)
    return b


@needs_poppler
def test_session_pdf_names_the_pooled_walks(two_visits, tmp_path):
    b = two_visits
    data = load_session_report(b.read_factory, b.session_ids[0], factory=b.factory)
    text = pdftotext(session_pdf(data), tmp_path, layout=True)
    n = data.pooled.n_cycles
    assert data.caption == f"walks 1, 2; {n['left']} left and {n['right']} right cycles"
    flat = " ".join(text.split())
    assert f"pools the accepted cycles of {data.caption}" in flat
    lines = text.splitlines()
    row = {k: next(x for x in lines if x.strip().startswith(f"Walk {k} ")) for k in (1, 2, 3, 4)}
    w1 = data.trials[0]
    assert "barefoot" in row[1] and "yes" in row[1]
    assert f"{w1.cycles['right']['used']} / {w1.cycles['right']['rejected']}" in row[1]
    assert "with orthosis" in row[2] and "yes" in row[2]
    assert "no accepted cycle" in row[3]
    assert "left out: phone call" in row[4]
    assert "Walk 1 (barefoot): No aid, steady." in flat
    assert "Visit notes" in text and "walks with a stick outdoors" in flat
    # the Table 6 value printed is the pooled one
    kfe3 = data.pooled.summary.sides["right"].table6["KFE3"]
    line = next(x for x in lines if x.strip().startswith("KFE3"))
    assert f"{kfe3.mean:.1f} ({kfe3.sd:.1f})" in line


@needs_poppler
def test_walks_by_number_override_the_selection_in_the_pdf_and_the_cli(two_visits, tmp_path):
    from gaitdash.cli import main

    b = two_visits
    sid = b.session_ids[0]
    one = load_session_report(b.read_factory, sid, trial_numbers="1", factory=b.factory)
    both = load_session_report(b.read_factory, sid, factory=b.factory)
    assert one.caption.startswith("walk 1; ")
    r1, r12 = (d.pooled.summary.sides["right"].table6["KFE3"].mean for d in (one, both))
    assert r1 > r12 + 5  # the stiff knee of walk 2 lowers the pooled swing knee flexion
    with pytest.raises(session_pool.Unprocessable, match="left out"):
        load_session_report(b.read_factory, sid, trial_numbers="1,4")
    with pytest.raises(session_pool.Unprocessable, match="this session has walks 1, 2, 3, 4"):
        load_session_report(b.read_factory, sid, trial_numbers="7")
    out = tmp_path / "r.pdf"
    data_dir = b.url.removeprefix("sqlite:///").rsplit("/", 1)[0]
    args = ["report", str(sid), "--trials", "1", "--out", str(out), "--data-dir", data_dir]
    assert main(args) == 0
    text = " ".join(pdftotext(out.read_bytes(), tmp_path).split())
    assert f"pools the accepted cycles of {one.caption}" in text
    with unit_of_work(b.read_factory) as s:
        entry = AuditRepo(s).list(action="session.report")[0]
    assert entry.detail["walks"] == [1] and entry.detail["via"] == "command line"
    assert main([*args[:3], "9", *args[4:]]) == 2


@needs_poppler
def test_the_comparison_is_of_the_pooled_visits(two_visits, tmp_path):
    b = two_visits
    a = load_session_report(b.read_factory, b.session_ids[0], factory=b.factory)
    c = load_session_report(b.read_factory, b.session_ids[1], factory=b.factory)
    text = pdftotext(compare_pdf(a, c), tmp_path, layout=True)
    flat = " ".join(text.split())
    assert f"A pools {a.caption}; B pools {c.caption}" in flat
    assert c.caption.startswith("walks 1, 2")
    ka = a.pooled.summary.sides["right"].table6["KFE3"].mean
    kc = c.pooled.summary.sides["right"].table6["KFE3"].mean
    line = next(
        x for x in text.splitlines() if x.strip().startswith("KFE3") and " right " in f" {x} "
    )
    assert f"{kc - ka:+.1f}" in line
    # the pooled value is over both walks of visit 2: between the two walks' own values
    own = list(c.trials)
    assert len(own) == 2 and all(w.included for w in own)
    per_walk = []
    from gaitdash.core.summary import AnalysisSummary
    from gaitdash.storage.repositories import AnalysisRepo

    with unit_of_work(b.read_factory) as s:
        for w in own:
            summ = AnalysisSummary.from_dict(AnalysisRepo(s).latest_for_trial(w.trial_id).summary)
            per_walk.append(summ.sides["right"].table6["KFE3"].mean)
    assert min(per_walk) <= kc <= max(per_walk)
    weights = np.array([w.cycles["right"]["used"] for w in own], float)
    assert kc == pytest.approx(np.average(per_walk, weights=weights), abs=1e-4)
