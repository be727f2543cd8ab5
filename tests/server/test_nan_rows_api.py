"""A walk with NaN rows (a sensor that dropped out, the host that dropped
samples) is analysed and exported; its analysis, export.zip, export.c3d and cycle choice
never answer 500 (TestClient, real SQLite built by the migrations, stored samples)."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.testing.reportdata import add_walk_with_gaps, dropout, session_with_trials

PASSWORD = "correct horse battery"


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
        "foot dropout": add_walk_with_gaps(b, sid, dropout("right_foot", 12.0, 14.0)),
        "scattered": add_walk_with_gaps(b, sid, _scattered, seed=1),
        "nothing after": add_walk_with_gaps(b, sid, _all_after, seed=2),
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
    # the analysis says how much was missing and what is the likely cause
    (words,) = [w for w in a["warnings"] if "had a sensor missing" in w]
    if case == "foot dropout":
        assert "(right_foot 2.0 s)" in words and "battery" in words, words
    else:
        assert "every sensor at once" in words and "computer" in words, words
        assert "battery" not in words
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
