"""The default cap on live sessions: from cores and memory, and the setting."""

import pytest
from gaitdash.config import Settings
from gaitdash.services import capacity
from pydantic import ValidationError

GIB = 1024**3


@pytest.mark.parametrize(
    ("cores", "memory", "cap"),
    [
        (2, 2 * GIB, 6),  # the 2 GiB cgroup where 22 sessions brought the OOM killer
        (2, 1 * GIB, 3),  # memory decides: at most half of it for sessions
        (2, 24 * GIB, 6),  # cores decide
        (16, 64 * GIB, 34),
        (1, 256 * 1024**2, 1),  # never below one
    ],
)
def test_default_cap_from_cores_and_memory(cores, memory, cap):
    assert capacity.default_max_live_sessions(cores, memory) == cap


def test_sessions_at_the_default_cap_take_at_most_half_the_memory():
    for gib in (1, 2, 4, 8):
        n = capacity.default_max_live_sessions(64, gib * GIB)
        per = capacity.SESSION_RSS_BYTES
        assert n * per <= gib * GIB / 2 < (n + 1) * per


def test_this_machine_is_read():
    assert capacity.cores() >= 1
    assert 0 < capacity.memory_bytes() <= 2**60


def test_the_setting(monkeypatch):
    monkeypatch.setenv("GAITDASH_MAX_LIVE_SESSIONS", "2")
    assert Settings().live_session_cap == 2
    monkeypatch.delenv("GAITDASH_MAX_LIVE_SESSIONS")
    assert Settings().live_session_cap == capacity.default_max_live_sessions()
    monkeypatch.setenv("GAITDASH_MAX_LIVE_SESSIONS", "0")
    with pytest.raises(ValidationError):
        Settings()
