"""Migration 0004 (the pooled visit) on a database that already holds a visit: the rows are
kept, the new columns take their defaults, and the old analysis, stored without cycles, gets
them recomputed from its stored samples the first time the pooled analysis needs them."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest
from gaitdash.core.analysis import analyze
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services.session_pool import pooled_session
from gaitdash.services.stored_analysis import curves_payload
from gaitdash.storage import migrate, sqlite_url
from gaitdash.storage.arrays import to_blob
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import AnalysisRepo

NOW = "2026-03-01 10:00:00.000000"


def _old_visit(path):
    """A database at revision 0003 with one analysed walk, written with plain SQL (the models
    of today have columns 0003 does not)."""
    url = sqlite_url(path)
    migrate.upgrade(url, "0003")
    rec = simulate_walk(duration_s=25, seed=7).recording(imu=False)  # 0003 stored quaternions only
    t, q, sensors = rec.time_s, rec.quaternions, list(rec.sensors)
    cal = t <= 5.0
    result = analyze(rec)
    with sqlite3.connect(path) as c:
        c.execute(
            "INSERT INTO users (id, username, password_hash, role, active, created_at, "
            "token_version) VALUES (1, 'ann', 'x', 'clinician', 1, ?, 0)",
            (NOW,),
        )
        c.execute(
            "INSERT INTO patients (id, name, name_folded, created_at, updated_at) "
            "VALUES (1, 'Old', 'old', ?, ?)",
            (NOW, NOW),
        )
        c.execute(
            "INSERT INTO sessions (id, patient_id, clinician_id, started_at, device_driver, "
            "device_options, sensor_placement, notes, state) "
            "VALUES (1, 1, 1, ?, 'simulator', '{}', '{}', 'old notes', 'closed')",
            (NOW,),
        )
        c.execute(
            "INSERT INTO calibrations (id, session_id, window_start_s, window_end_s, offsets, "
            "spread_deg, verdict, created_at) VALUES (1, 1, ?, ?, '{}', '{}', 'accepted', ?)",
            (float(t[0]), float(t[cal][-1]), NOW),
        )

        def chunk(trial_id, cal_id, mask):
            """One chunk of the masked samples, owned by a trial or a calibration."""
            quats = np.stack([q[name][mask] for name in sensors], axis=1)
            c.execute(
                "INSERT INTO sample_chunks (trial_id, calibration_id, seq, t_start_s, t_end_s, "
                "n, sensors, time_s, quats) VALUES (?, ?, 0, ?, ?, ?, ?, ?, ?)",
                (
                    trial_id,
                    cal_id,
                    float(t[mask][0]),
                    float(t[mask][-1]),
                    int(mask.sum()),
                    json.dumps(sensors),
                    to_blob(t[mask]),
                    to_blob(quats),
                ),
            )

        chunk(None, 1, cal)
        walk = ~cal
        c.execute(
            "INSERT INTO trials (id, session_id, calibration_id, started_at, stopped_at, state, "
            "sample_rate_hz, sensors, n_samples, notes) VALUES (1, 1, 1, ?, ?, 'stopped', 100, "
            "?, ?, 'first walk')",
            (NOW, NOW, json.dumps(sensors), int(walk.sum())),
        )
        chunk(1, None, walk)
        c.execute(
            "INSERT INTO analyses (id, trial_id, created_at, settings, summary, curves, "
            "software_version) VALUES (1, 1, ?, '{}', ?, ?, '0.9')",
            (NOW, json.dumps(result.summary().to_dict()), json.dumps(curves_payload(result))),
        )
    return url, result


def test_upgrade_keeps_the_visit_and_recomputes_its_cycles_on_first_use(tmp_path):
    path = tmp_path / "old.db"
    url, result = _old_visit(path)
    migrate.upgrade(url)
    assert migrate.current(url) == migrate.head()
    with sqlite3.connect(path) as c:
        assert c.execute(
            "SELECT notes, label, excluded_from_reports, excluded_reason FROM trials"
        ).fetchall() == [("first walk", None, 0, None)]
        assert c.execute("SELECT notes, report_trials FROM sessions").fetchall() == [
            ("old notes", None)
        ]
        assert c.execute("SELECT count(*) FROM analysis_cycles").fetchone() == (0,)
    engine = make_engine(url)
    factory, read = session_factory(engine), session_factory(engine, read_only=True)
    v = pooled_session(read, 1, factory=factory)  # first use: cycles recomputed and stored
    with unit_of_work(read) as s:
        assert AnalysisRepo(s).has_cycles(1)
        assert [a.id for a in AnalysisRepo(s).list_for_trial(1)] == [1]  # no new analysis
    assert [w.included for w in v.trials] == [True]
    for side, r in result.sides.items():
        assert v.n_cycles[side] == r.cycles.n_accepted > 10
        knee = r.curves[f"{side}_knee_flexion"]
        np.testing.assert_allclose(
            v.curves[side]["knee_flexion"]["mean"], knee.mean(axis=0), atol=1e-4
        )
        assert v.summary.sides[side].table6["KFE3"].mean == pytest.approx(
            float(np.mean(r.table6["KFE3"])), abs=1e-5
        )
    migrate.downgrade(url, "0003")  # and back: the visit is still there
    with sqlite3.connect(path) as c:
        assert c.execute("SELECT notes FROM trials").fetchall() == [("first walk",)]
