"""A flood of logins with made-up, huge user names cannot grow the server's
memory. The form's fields are capped as the JSON login's are (a 1 MB name is refused before
it is counted), and the limiter's table is bounded: expired keys are removed and never
recreated, and at most ``max_keys`` are held (the least recently used go first)."""

from __future__ import annotations

import sys

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.services import security
from gaitdash.services.errors import TooManyRequests
from gaitdash.services.security import LIMITER_KEY_CHARS, LoginLimiter


def test_a_megabyte_user_name_is_refused_and_not_counted(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, session_processes=False))
    with TestClient(app) as c:
        limiter = app.state.gaitdash.limiter
        for k in range(20):
            name = f"{k}" + "x" * 1_000_000  # just under the 1 MiB body limit
            r = c.post("/api/auth/token", data={"username": name, "password": "p"})
            assert r.status_code == 422, r.text[:300]
            r = c.post("/api/auth/login", json={"username": name, "password": "p"})
            assert r.status_code == 422
        assert len(limiter) == 0  # nothing was counted for them
        # an ordinary wrong login still counts (one key for the name, one for the address)
        r = c.post("/api/auth/token", data={"username": "nobody", "password": "p"})
        assert r.status_code == 401
        assert len(limiter) == 2


def test_a_refused_or_expired_key_is_not_kept(monkeypatch):
    """The old limiter recreated every key it looked at (a defaultdict), so a name refused
    with 429 stayed in the table for good."""
    clock = [1000.0]
    monkeypatch.setattr(security.time, "monotonic", lambda: clock[0])
    lim = LoginLimiter(per_minute=1)
    lim.begin("user:a", "addr:1.2.3.4")
    for k in range(100):
        with pytest.raises(TooManyRequests):
            lim.begin(f"user:b{k}", "addr:1.2.3.4")  # the address is at its limit
    assert set(lim._attempts) == {"user:a", "addr:1.2.3.4"}
    clock[0] += 61.0
    lim.begin("user:c", "addr:5.6.7.8")
    lim.begin("user:a", "addr:1.2.3.4")  # expired: counted afresh
    assert len(lim._attempts["user:a"]) == 1 and len(lim) == 4


def test_the_table_is_bounded_whatever_the_flood(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(security.time, "monotonic", lambda: clock[0])
    lim = LoginLimiter(per_minute=5, max_keys=1000)
    before = sys.getsizeof(lim._attempts)
    for k in range(20_000):
        clock[0] += 0.001  # all within one minute: nothing expires
        try:
            lim.begin(f"user:{'n' * 500}{k}", f"addr:10.0.{k % 250}.1")
        except TooManyRequests:
            pass
    assert len(lim) <= 1000
    assert all(len(k) <= LIMITER_KEY_CHARS for k in lim._attempts)
    assert sys.getsizeof(lim._attempts) < before * 200  # no unbounded growth of the table


def test_a_busy_address_is_still_refused_when_the_table_is_full(monkeypatch):
    """Pushing names out of the table does not let one address past its own limit: its key
    is the most recently used."""
    clock = [0.0]
    monkeypatch.setattr(security.time, "monotonic", lambda: clock[0])
    lim = LoginLimiter(per_minute=5, max_keys=50)
    refused = 0
    for k in range(500):
        clock[0] += 0.01
        try:
            lim.begin(f"user:made-up-{k}", "addr:6.6.6.6")
        except TooManyRequests:
            refused += 1
    assert refused == 495
