"""Schemathesis against the server's own OpenAPI schema (to find the next input bug first):
requests generated from every operation's declared parameters and bodies, valid and
invalid, sent as a logged-in administrator. No answer may be a 500, and every error answer
has the one error shape ``{"error", "detail"}`` in words.

Operations that start or stop acquisition (a device per session) or end the login are left
out: they are covered by the server and browser tests, and generated data would only open
simulators. Each operation gets ``EXAMPLES`` generated requests (Hypothesis, derandomised so a
failure reproduces).
"""

import pytest
import schemathesis
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

EXAMPLES = 25
LEFT_OUT = {
    ("POST", "/api/auth/logout"),  # would end this test's own login
    ("POST", "/api/patients/{patient_id}/sessions"),  # opens a device
    ("POST", "/api/sessions/{session_id}/calibration"),
    ("POST", "/api/sessions/{session_id}/trials"),
    ("POST", "/api/sessions/{session_id}/close"),
    ("POST", "/api/trials/{trial_id}/stop"),
}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    settings_ = Settings(data_dir=tmp_path_factory.mktemp("fuzz"), login_attempts_per_minute=1000)
    app = create_app(settings_)
    with TestClient(app) as c:
        r = c.post("/api/auth/setup", json={"username": "admin", "password": "correct horse"})
        assert r.status_code == 201, r.text
        tok = c.post(
            "/api/auth/token", data={"username": "admin", "password": "correct horse"}
        ).json()["access_token"]
        c.headers["Authorization"] = f"Bearer {tok}"
        # something to find: a patient with a session (no live device: it is closed)
        pid = c.post("/api/patients", json={"name": "Fuzz Patient"}).json()["id"]
        sid = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}
        ).json()["id"]
        assert c.post(f"/api/sessions/{sid}/close").status_code == 200
        yield c, schemathesis.openapi.from_dict(app.openapi())


def _operations():
    app = create_app(Settings(data_dir="/nonexistent-never-started"))
    schema = schemathesis.openapi.from_dict(app.openapi())
    out = []
    for result in schema.get_all_operations():
        op = result.ok()
        key = (op.method.upper(), op.path)
        if key not in LEFT_OUT:
            out.append(key)
    return out


@pytest.mark.parametrize(("method", "path"), _operations(), ids=lambda v: str(v))
def test_no_operation_answers_500(server, method, path):
    client, schema = server
    operation = schema[path][method]

    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(data=st.data())
    def run(data):
        case = data.draw(operation.as_strategy())
        kwargs = case.as_transport_kwargs(base_url=str(client.base_url))
        kwargs.pop("cookies", None)
        headers = {**client.headers, **{k: v for k, v in kwargs.pop("headers").items()}}
        headers.pop("Connection", None)
        r = client.request(headers=headers, **kwargs)
        assert r.status_code < 500, (method, path, kwargs, r.status_code, r.text[:500])
        if r.status_code >= 400 and r.headers.get("content-type", "").startswith(
            "application/json"
        ):
            body = r.json()
            assert set(body) == {"error", "detail"}, (method, path, kwargs, body)
            assert isinstance(body["detail"], str) and body["detail"], body

    run()
