"""The server tests' real ``gaitdash serve``: ``server``, one for the test in
``tmp_path / "data"``, stopped after it (a module with other needs defines its own)."""

import pytest
from gaitdash.testing.procs import Server


@pytest.fixture()
def server(tmp_path):
    s = Server(tmp_path / "data").start()
    yield s
    s.stop()
