"""The calibration decision and the swap request are strict: a string or a
number where a yes/no belongs is refused with 422 in the one error shape (before anything
is looked up), as every other body is."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.testing.reportdata import session_with_trials

PASSWORD = "correct horse battery"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    d = tmp_path_factory.mktemp("strict")
    b, (tid,) = session_with_trials(d, [dict(preset="normal", seconds=8)], password=PASSWORD)
    with TestClient(create_app(Settings(data_dir=d))) as c:
        tok = c.post("/api/auth/token", data={"username": "dr_who", "password": PASSWORD})
        c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
        yield c, b.session_ids[0], tid


@pytest.mark.parametrize("accept", ["yes", 1, "true", None])
def test_a_decision_must_be_true_or_false(client, accept):
    c, sid, _ = client
    r = c.post(f"/api/sessions/{sid}/calibrations/1/decision", json={"accept": accept})
    assert r.status_code == 422, r.text
    assert r.json()["error"] == "validation_error"


@pytest.mark.parametrize("body", [{"reset": "yes"}, {"reset": 1}, {"pairs": "thighs"}])
def test_a_swap_request_is_strict(client, body):
    c, _, tid = client
    r = c.post(f"/api/trials/{tid}/swap", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["error"] == "validation_error"
