"""Shared fixtures: where the shared data lives, and a quick simulated walk."""

import os
from pathlib import Path

import pytest

# the in-process test client calls the server "testserver": a name it must be told it has,
# as a deployment behind a proxy is (real servers in the tests are reached by address)
os.environ.setdefault("GAITDASH_ALLOWED_HOSTS", '["testserver"]')

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is not present on this machine")
    return SHARED_DATA


@pytest.fixture
def steady_heap():
    """For tests that run a device emulator, a serial reader and the session engine in this
    one process: collect the garbage of the tests before, then freeze what is left so the
    cyclic collector does not rescan it during the test.

    Late in the suite this process holds about half a million objects, and a full collection
    takes 200-300 ms with the GIL held: longer than a pty buffers (20 kB, about 0.1 s of
    seven sensors' text lines), so the emulator's bytes were dropped and a calibration saw
    12 % of a sensor missing. A clinic's session process has its own small heap and the sensors
    are separate hardware; the pause is the test process's, not the product's."""
    import gc

    gc.collect()
    gc.freeze()
    yield
    gc.unfreeze()
