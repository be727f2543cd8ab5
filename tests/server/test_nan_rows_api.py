"""A walk with NaN rows (a sensor that dropped out, the host that dropped
samples) is analysed and exported; its analysis, export.zip, export.c3d and cycle choice
never answer 500 (TestClient, real SQLite built by the migrations, stored samples)."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.lab.simulate import simulate_walk
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import TrialRepo
from gaitdash.testing.reportdata import sample_rows, session_with_trials, store_calibration

PASSWORD = "correct horse battery"


def _store_walk(b, sid, mutate, seed=0):
    rec = simulate_walk(duration_s=25.0, seed=seed).recording()
    t = rec.time_s
    q, g, a = sample_rows(rec, np.ones(t.size, bool))
    mutate(t, q, g, a)
    with unit_of_work(b.factory) as s:
        cal_id = store_calibration(s, sid, rec)
        tr = TrialRepo(s).create(
            sid, sensors=list(rec.sensors), sampling_rate_hz=100.0, calibration_id=cal_id
        )
        for seq, c in enumerate(np.arange(5.0, 25.0, 1.0)):
            m = (t > c) & (t <= c + 1.0)
            TrialRepo(s).append_chunk(
                tr.id, seq, t[m], *({k: v[m] for k, v in d.items()} for d in (q, g, a))
            )
        TrialRepo(s).stop(tr.id)
        return tr.id


def _dropout(sensor, lo, hi):
    def mutate(t, q, g, a):
        m = (t > lo) & (t < hi)
        for d in (q, g, a):
            d[sensor][m] = np.nan

    return mutate


def _scattered(t, q, g, a):
    rng = np.random.default_rng(1)
    m = (t > 5.0) & (rng.random(t.size) < 0.05)  # 5 % of the walk's rows, every sensor
    for d in (q, g, a):
        for s in d:
            d[s][m] = np.nan


def _all_after(t, q, g, a):
    m = t > 5.0  # no row of the walk has numbers
    for d in (q, g, a):
        for s in d:
            d[s][m] = np.nan


@pytest.fixture(scope="module")
def app_nan(tmp_path_factory):
    d = tmp_path_factory.mktemp("nan")
    b, _ = session_with_trials(d, [], password=PASSWORD)
    sid = b.session_ids[0]
    ids = {
        "foot dropout": _store_walk(b, sid, _dropout("right_foot", 12.0, 14.0)),
        "scattered": _store_walk(b, sid, _scattered, seed=1),
        "nothing after": _store_walk(b, sid, _all_after, seed=2),
    }
    with TestClient(create_app(Settings(data_dir=d)), raise_server_exceptions=False) as c:
        tok = c.post("/api/auth/token", data={"username": "dr_who", "password": PASSWORD})
        c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
        yield c, ids


@pytest.mark.parametrize("case", ["foot dropout", "scattered"])
def test_a_walk_with_nan_rows_is_analysed_and_exported(app_nan, case):
    c, ids = app_nan
    tid = ids[case]
    r = c.get(f"/api/trials/{tid}/analysis")
    assert r.status_code == 200, r.text
    a = r.json()
    for side in ("right", "left"):
        assert a["sides"][side]["cycles"] >= 8, (case, side, a["sides"][side]["cycles"])
    for path in ("export.zip", "export.c3d", "recording.csv"):
        r = c.get(f"/api/trials/{tid}/{path}")
        assert r.status_code == 200, (path, r.text[:300])
    n = len(a["sides"]["right"]["cycle_list"])
    r = c.post(f"/api/trials/{tid}/cycles", json={"keep": {"right": [True] * (n - 1) + [False]}})
    assert r.status_code == 200, r.text


def test_a_walk_with_no_usable_rows_says_why(app_nan):
    c, ids = app_nan
    tid = ids["nothing after"]
    for method, path in (
        ("GET", "analysis"),
        ("GET", "export.zip"),
        ("GET", "export.c3d"),
        ("POST", "analysis"),
    ):
        r = c.request(method, f"/api/trials/{tid}/{path}")
        assert r.status_code < 500, (path, r.status_code, r.text[:300])
        assert r.status_code in (409, 422), (path, r.status_code, r.text[:300])
        assert r.json()["detail"], r.text
