"""The default pool of a visit: a walk with an unresolved probable sensor swap
and a 2.5 s false start are left out by default (tickable, the reason in words), walks pool
per condition with the condition most walks have first, and a walk whose mean curves differ
from the rest of its condition's pool is flagged. Walks simulated and stored through the
real storage layer (SQLite built by the migrations), analysed by SessionStore."""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.core.pooling import DIFFERS_RATIO
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services import session_pool
from gaitdash.services.reports.data import load_session_report
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.services.store import SessionStore
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AuditRepo
from gaitdash.testing import reportdata

from tests.helpers.table6 import table6_reference

from .test_reports import needs_poppler, pdftotext

BAREFOOT = {"footwear": "barefoot", "speed": "self-selected"}
ORTHOSIS = {"footwear": "orthosis", "speed": "self-selected", "note": "right AFO"}
THIGHS = (("right_thigh", "left_thigh"),)
#: walk number -> what it is (seed = its place - 1, as reportdata.session_with_trials gives them)
WALKS = [
    dict(preset="normal", seconds=20, condition=BAREFOOT),  # 1
    dict(preset="normal", seconds=20, condition=BAREFOOT),  # 2
    dict(preset="normal", seconds=2.5, condition=BAREFOOT),  # 3: a false start
    dict(preset="stiff_knee", seconds=20, condition=ORTHOSIS),  # 4
    dict(preset="normal", seconds=20, condition=BAREFOOT, swap=THIGHS),  # 5: thighs swapped
    dict(preset="normal", seconds=20, condition=BAREFOOT),  # 6
]


@pytest.fixture(scope="module")
def clinic(tmp_path_factory):
    b, ids = reportdata.session_with_trials(tmp_path_factory.mktemp("clinic"), WALKS)
    return b, ids


def _session_trials(v):
    return {w.number: w for w in v.trials}


def test_default_pool_leaves_out_the_swap_and_the_false_start_and_pools_per_condition(clinic):
    b, _ids = clinic
    sid = b.session_ids[0]
    v = session_pool.pooled_session(b.read_factory, sid, factory=b.factory)
    w = _session_trials(v)
    assert v.selection_is_default
    assert [n for n in w if w[n].included] == [1, 2, 4, 6]
    # the swapped walk: found by its analysis, out of the default, tickable, in words
    assert w[5].swap_suspected and not w[5].included
    assert w[5].default_reason == "sensors probably swapped — resolve or tick to include"
    # the false start: fewer than 3 accepted cycles a side
    fs = w[3]
    assert not fs.included and min(c["used"] for c in fs.cycles.values()) < 3
    side, n = min(((s, c["used"]) for s, c in fs.cycles.items()), key=lambda x: x[1])
    if n == 0:
        assert fs.default_reason == "no accepted cycle"
    else:
        assert f"only {n} accepted cycle" in fs.default_reason
        assert f"on the {side}" in fs.default_reason and "(needs 3)" in fs.default_reason
    # too short for the swap check, and said so
    assert fs.swap_note == "not checked for swapped sensors (needs 4 strides)"
    assert all(w[k].swap_note is None for k in (1, 2, 4, 5, 6))
    # per condition: barefoot (3 walks) first, orthosis beside it
    assert [p.label for p in v.pools] == ["barefoot · self-selected", "orthosis · self-selected"]
    assert [x.number for x in v.pools[0].trials] == [1, 2, 6]
    assert [x.number for x in v.pools[1].trials] == [4]
    assert v.summary is v.pools[0].summary and v.curves is v.pools[0].curves
    assert v.caption.startswith("barefoot · self-selected: walks 1, 2, 6; ")
    # the stiff knee is not averaged into the normal walks
    kfe3 = {p.label: p.summary.sides["right"].table6["KFE3"].mean for p in v.pools}
    assert kfe3["barefoot · self-selected"] > 55 and kfe3["orthosis · self-selected"] < 40
    # no normal walk differs from the others of its condition
    for k in (1, 2, 6):
        assert w[k].consistency is not None and not w[k].differs
        assert w[k].consistency["ratio"] < DIFFERS_RATIO / 2
    assert w[4].consistency is None  # alone in its condition: nothing to compare with


def test_pooled_kfe_of_the_normal_condition_is_the_simulator_truth(clinic):
    b, _ = clinic
    v = session_pool.pooled_session(b.read_factory, b.session_ids[0], factory=b.factory)
    for side in ("right", "left"):
        truth: dict[str, list[float]] = {}
        for number in (1, 2, 6):
            walk = simulate_walk(duration_s=25.0, seed=number - 1, preset="normal")
            hs = walk.events[side]["heel_strike"]
            hs = hs[hs > 5.0]  # the walk is stored from 5 s (the calibration before)
            ref = table6_reference(walk.time_s, walk.angles, side, hs, walk.events[side]["toe_off"])
            for k, vals in ref.items():
                truth.setdefault(k, []).extend(vals)
        got = v.summary.sides[side].table6
        for k in ("KFE1", "KFE2", "KFE3"):
            # the event bias moves phase boundaries by a few samples: a couple of degrees
            assert got[k].mean == pytest.approx(np.mean(truth[k]), abs=2.5), (side, k)


def test_ticking_the_swapped_walk_includes_it_and_resolving_it_brings_it_back(clinic, tmp_path):
    b, ids = clinic
    sid = b.session_ids[0]
    swapped = ids[4]
    try:
        session_pool.set_report_trials(b.factory, sid, [ids[0], ids[1], ids[5], swapped])
        v = session_pool.pooled_session(b.read_factory, sid)
        w = _session_trials(v)
        assert w[5].included and not v.selection_is_default
        # still marked: it is in the pool by the clinician's choice
        assert w[5].default_reason.startswith("sensors probably swapped")
        assert [x.number for x in v.pools[0].trials] == [1, 2, 5, 6]
    finally:
        session_pool.set_report_trials(b.factory, sid, None)
    # "swap and recompute" resolves it: the default takes it again
    finding = _session_trials(session_pool.pooled_session(b.read_factory, sid))[5]
    assert finding.swap_suspected
    SessionStore(b.factory).analyse_trial(swapped, swap=[list(p) for p in THIGHS])
    try:
        w = _session_trials(session_pool.pooled_session(b.read_factory, sid, factory=b.factory))
        assert not w[5].swap_suspected and w[5].default_reason is None and w[5].included
    finally:
        SessionStore(b.factory).analyse_trial(swapped, reset_swaps=True)
    assert _session_trials(session_pool.pooled_session(b.read_factory, sid, factory=b.factory))[
        5
    ].swap_suspected


def test_a_stiff_knee_walk_among_normal_walks_of_one_condition_differs(tmp_path):
    b, _ids = reportdata.session_with_trials(
        tmp_path,
        [dict(preset="normal", seconds=20)] * 3 + [dict(preset="stiff_knee", seconds=20)],
    )
    v = session_pool.pooled_session(b.read_factory, b.session_ids[0], factory=b.factory)
    w = _session_trials(v)
    assert len(v.pools) == 1 and v.pools[0].label == "condition not given"
    assert [n for n in w if w[n].included] == [1, 2, 3, 4]  # flagged, not taken out
    stiff = w[4].consistency
    assert stiff["differs"] and stiff["ratio"] > 2 * DIFFERS_RATIO
    assert (stiff["side"], stiff["angle"]) == ("right", "knee_flexion")
    for k in (1, 2, 3):
        assert not w[k].differs and w[k].consistency["ratio"] < DIFFERS_RATIO
    payload = session_pool.session_analysis_payload(b.read_factory, b.session_ids[0])
    assert payload["conditions"][0]["differs"] == [4]
    assert [t["differs"] for t in payload["trials"]] == [False, False, False, True]


def test_the_condition_is_checked_stored_and_audited(clinic):
    b, ids = clinic
    out = session_pool.update_trial(
        b.factory, ids[1], {"condition": {"footwear": "shoes", "walking_aid": "stick"}}
    )
    try:
        assert out["condition_label"] == "shoes · stick"
        with unit_of_work(b.read_factory) as s:
            entry = AuditRepo(s).list(action="trial.update")[0]
        assert entry.detail["condition"]["old"] == BAREFOOT | {"walking_aid": None, "note": None}
        assert entry.detail["condition"]["new"]["walking_aid"] == "stick"
        v = session_pool.pooled_session(b.read_factory, b.session_ids[0])
        # one walk each: the tie goes to the earlier walk (walk 2 before walk 4)
        assert [p.label for p in v.pools] == [
            "barefoot · self-selected",
            "shoes · stick",
            "orthosis · self-selected",
        ]
        from gaitdash.storage.errors import InvalidValue

        with pytest.raises(InvalidValue, match="footwear must be one of barefoot, shoes, orthosis"):
            session_pool.update_trial(b.factory, ids[1], {"condition": {"footwear": "slippers"}})
    finally:
        session_pool.update_trial(b.factory, ids[1], {"condition": BAREFOOT})


@needs_poppler
def test_the_pdf_shows_the_conditions_side_by_side_and_the_marks(clinic, tmp_path):
    b, _ = clinic
    data = load_session_report(b.read_factory, b.session_ids[0], factory=b.factory)
    text = pdftotext(session_pdf(data), tmp_path, layout=True)
    flat = " ".join(text.split())
    assert "left out: sensors probably swapped — resolve or tick to include" in flat
    assert "not checked for swapped sensors (needs 4 strides)" in flat
    main, other = data.pooled.pools
    assert (
        f"pools the accepted cycles of {main.label}: {main.caption}, and {other.label}: "
        f"{other.caption} (each condition on its own)" in flat
    )
    assert "Conditions: barefoot · self-selected: walks 1, 2, 6 (main); orthosis" in flat
    # both conditions' KFE3 in the parameter table
    kfe3 = [p.summary.sides["right"].table6["KFE3"] for p in data.pooled.pools]
    line = next(x for x in text.splitlines() if x.strip().startswith("KFE3"))
    for m in kfe3:
        assert f"{m.mean:.1f} ({m.sd:.1f})" in line
