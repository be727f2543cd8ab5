"""Fixtures for device tests (helpers in tests/helpers/devtest.py)."""

import pytest
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk

from tests.helpers.devtest import Sink


@pytest.fixture
def sink():
    return Sink()


@pytest.fixture(scope="session")
def recording_csv(tmp_path_factory):
    """A 3 s, 100 Hz, seven-sensor recording CSV."""
    walk = simulate_walk(duration_s=3.0, sampling_rate_hz=100.0, seed=3)
    path = tmp_path_factory.mktemp("replay") / "walk.csv"
    write_recording(path, walk.recording())
    return path
