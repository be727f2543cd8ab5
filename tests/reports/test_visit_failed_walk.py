"""A walk whose analysis fails: the visit says why in words, pools the other walks, and does
not analyse the same samples again on every request."""

from __future__ import annotations

import logging

import numpy as np
from gaitdash.services.session_pool import pooled_session
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import TrialRepo
from gaitdash.testing.reportdata import session_with_trials


def test_a_walk_that_cannot_be_analysed_says_why_once(tmp_path, caplog):
    b, (good,) = session_with_trials(tmp_path, [dict(preset="normal", seconds=12)])
    sid = b.session_ids[0]
    with unit_of_work(b.factory) as s:  # a walk stored without its calibration
        tr = TrialRepo(s).create(sid, sensors=["pelvis"], sampling_rate_hz=100.0)
        t = 20 + np.arange(0, 10, 0.01)
        TrialRepo(s).append_chunk(tr.id, 0, t, {"pelvis": np.tile([1.0, 0, 0, 0], (t.size, 1))})
        TrialRepo(s).stop(tr.id)
        bad = tr.id

    with caplog.at_level(logging.WARNING, logger="gaitdash.services.session_pool"):
        first = pooled_session(b.read_factory, sid, factory=b.factory)
        second = pooled_session(b.read_factory, sid, factory=b.factory)
    tried = [r for r in caplog.records if "could not be analysed" in r.getMessage()]
    assert len(tried) == 1  # analysed (and failed) once, not on every request
    for v in (first, second):
        by_id = {w.trial_id: w for w in v.trials}
        assert by_id[good].included and by_id[good].problem is None
        assert not by_id[bad].included
        assert by_id[bad].problem == (
            "could not be analysed: the trial has no calibration samples to analyse it with"
        )
    assert first.n_cycles == second.n_cycles and first.n_cycles["right"] > 0
