"""Fixtures for the report tests."""

import pytest
from gaitdash.testing.reportdata import build


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Two sessions (normal, then stiff right knee), one 30 s trial each."""
    return build(tmp_path_factory.mktemp("reports"), sessions=2)
