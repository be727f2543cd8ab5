"""Device options through the API: the serial drivers' object and list options (``ports``,
``map``, ``sensors``) are accepted as the drivers ask for them (they were refused as "must
be a number, text or true/false"), and a serial port that is not a serial device of this
computer is refused in one sentence whatever it is, so the answer tells nothing about the
server's files (it said "not found" for a missing file and something else for an existing
one) and never makes the server open a network URL."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.devices.emulators import DeviceEmulator, driver_options, make_ports

PASSWORD = "correct horse"


@pytest.fixture()
def c(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False)
    with TestClient(create_app(settings)) as client:
        r = client.post("/api/auth/setup", json={"username": "admin", "password": PASSWORD})
        assert r.status_code == 201, r.text
        tok = client.post(
            "/api/auth/token", data={"username": "admin", "password": PASSWORD}
        ).json()["access_token"]
        client.headers["Authorization"] = f"Bearer {tok}"
        pid = client.post("/api/patients", json={"name": "Test Patient"}).json()["id"]
        client.new_session = lambda device: client.post(
            f"/api/patients/{pid}/sessions", json={"device": device}
        )
        client.data_dir = tmp_path
        client.pid = pid
        yield client


def _close(c, r) -> None:
    assert r.status_code == 201, r.text
    assert c.post(f"/api/sessions/{r.json()['id']}/close").status_code == 200


@pytest.mark.parametrize("protocol", ["xsens-mti", "witmotion"])
def test_ports_as_the_object_the_driver_asks_for(c, tmp_path, protocol):
    sensors = ["pelvis", "right_thigh", "right_shank"]
    ports = make_ports(protocol, sensors, link_dir=tmp_path)
    emu = DeviceEmulator(
        protocol, ports, sensors=sensors, seed=1, walking=False, sampling_rate_hz=100.0
    )
    emu.start()
    try:
        r = c.new_session({"driver": protocol, **driver_options(protocol, ports)})
        assert r.status_code == 201, r.text
        assert r.json()["sensors"] == sensors
        _close(c, r)
    finally:
        emu.close()


def test_serial_text_map_and_sensors(c, tmp_path):
    ports = make_ports("serial-text", link_dir=tmp_path)
    emu = DeviceEmulator("serial-text", ports, seed=1, walking=False, sampling_rate_hz=100.0)
    emu.start()
    try:
        device = {
            "driver": "serial-text",
            **driver_options("serial-text", ports),
            "map": {"0": "pelvis", "1": "right_thigh", "2": "right_shank", "3": "right_foot"},
            "sensors": ["pelvis", "right_thigh", "right_shank", "right_foot"],
        }
        r = c.new_session(device)
        assert r.json()["sensors"] == device["sensors"], r.text
        _close(c, r)
    finally:
        emu.close()


@pytest.mark.parametrize(
    "value",
    [
        {"pelvis": {"nested": "/dev/ttyUSB0"}},
        {f"k{i}": "/dev/ttyUSB0" for i in range(17)},
        ["a"] * 17,
        [["nested"]],
    ],
)
def test_nested_or_long_options_are_refused_in_words(c, value):
    r = c.new_session({"driver": "xsens-mti", "ports": value})
    assert r.status_code in (400, 422), r.text
    assert "device option 'ports'" in r.text and "Traceback" not in r.text


def test_a_port_that_is_no_serial_device_is_refused_alike(c, tmp_path):
    (tmp_path / "notes.txt").write_text("private\n")
    paths = [
        "/etc/passwd",  # exists, a file
        "/nonexistent/ttyUSB9",  # does not exist
        str(tmp_path),  # a folder
        str(c.data_dir / "gaitdash.db"),  # the server's own database
        str(tmp_path / "notes.txt"),
        "ttyUSB0",  # not a path
        "socket://127.0.0.1:22",  # a network URL pyserial would open
        "rfc2217://127.0.0.1:7000",
        "loop://",
    ]
    answers = set()
    for path in paths:
        for device in (
            {"driver": "serial-text", "port": path},
            {"driver": "xsens-mti", "ports": {"pelvis": path}},
        ):
            r = c.new_session(device)
            assert r.status_code == 400, r.text
            detail = r.json()["detail"]
            assert "private" not in detail and "root:" not in detail
            answers.add(detail.replace(repr(path.strip()[:80]), "<port>"))
    assert answers == {
        "<port> is not a serial port of this computer: choose one from the list of serial "
        "ports (a path such as /dev/ttyUSB0)"
    }
    # nothing was left behind: no session for the refused devices
    assert c.get(f"/api/patients/{c.pid}/sessions").json() == []
