"""The server tests' fixtures (a module with other needs defines its own of the name):
``server``, a real ``gaitdash serve`` of the test's own in ``tmp_path / "data"``, stopped
after it; ``client``, the app in-process (TestClient) on ``tmp_path``."""

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.testing.procs import Server


@pytest.fixture()
def server(tmp_path):
    s = Server(tmp_path / "data").start()
    yield s
    s.stop()


@pytest.fixture()
def client(tmp_path):
    """The app in-process on ``tmp_path``; its settings as ``c.settings``."""
    settings = Settings(data_dir=tmp_path, max_body_bytes=2_000_000)
    with TestClient(create_app(settings)) as c:
        c.settings = settings
        yield c
