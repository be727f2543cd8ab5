"""A replayed recording on the server is bounded like an import: a ``.csv.gz`` that inflates
past the server's limit, or a plain file larger than it, is refused in words without being
inflated whole (a 20 MB gzip bomb used to inflate to 2.9 GB on the API's event loop), and a
client cannot raise the limit with its own option."""

from __future__ import annotations

import gzip

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk

PASSWORD = "correct horse"
LIMIT = 1_000_000


@pytest.fixture()
def c(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False, max_inflated_bytes=LIMIT)
    with TestClient(create_app(settings)) as client:
        assert (
            client.post(
                "/api/auth/setup", json={"username": "admin", "password": PASSWORD}
            ).status_code
            == 201
        )
        tok = client.post(
            "/api/auth/token", data={"username": "admin", "password": PASSWORD}
        ).json()["access_token"]
        client.headers["Authorization"] = f"Bearer {tok}"
        pid = client.post("/api/patients", json={"name": "Test Patient"}).json()["id"]
        client.new_session = lambda device: client.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "replay", **device}}
        )
        (tmp_path / "recordings").mkdir(exist_ok=True)
        client.recordings = tmp_path / "recordings"
        yield client


@pytest.fixture(scope="module")
def big_csv(tmp_path_factory) -> bytes:
    """A valid recording CSV of a few MB (more than LIMIT), as bytes."""
    path = tmp_path_factory.mktemp("rec") / "long.csv"
    write_recording(path, simulate_walk(duration_s=40.0, seed=2).recording())
    data = path.read_bytes()
    assert len(data) > 2 * LIMIT
    return data


def _refused(r):
    assert r.status_code == 400, r.text
    assert "larger than the 1,000,000 bytes this server replays" in r.json()["detail"]


def test_a_gzip_that_inflates_past_the_limit_is_refused(c, big_csv):
    # a valid start, then 50 MB of one row repeated: tiny on disk, only inflating shows it
    head, _, _ = big_csv.partition(b"\n0.0")
    row = big_csv.splitlines(keepends=True)[-1]
    packed = gzip.compress(head + row * (50_000_000 // len(row)))
    assert len(packed) < LIMIT / 2
    (c.recordings / "bomb.csv.gz").write_bytes(packed)
    _refused(c.new_session({"recording": "bomb.csv.gz"}))
    # the client's own limit does not count
    _refused(c.new_session({"recording": "bomb.csv.gz", "max_bytes": 10**12}))


def test_a_plain_file_larger_than_the_limit_is_refused(c, big_csv):
    (c.recordings / "long.csv").write_bytes(big_csv)
    _refused(c.new_session({"recording": "long.csv"}))


def test_a_recording_within_the_limit_replays(c, tmp_path):
    write_recording(c.recordings / "short.csv", simulate_walk(duration_s=2.0, seed=1).recording())
    r = c.new_session({"recording": "short.csv"})
    assert r.status_code == 201, r.text
    assert c.post(f"/api/sessions/{r.json()['id']}/close").status_code == 200
