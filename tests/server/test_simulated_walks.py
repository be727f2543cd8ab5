"""The simulator per walk: ``POST /api/sessions/{id}/trials`` with a
``simulation`` object sets that walk's gait preset, speed, turns and sensor swap, in one
session with one calibration, against a real ``gaitdash serve`` (sessions in their own
processes). Compared with the simulator's truth: a stiff-knee walk's right knee flexion
peak is the preset's, far below the normal walk's; a thighs-swapped walk's analysis finds
the swap; a walk with turns has them. Other devices refuse the object in words."""

from __future__ import annotations

import time

import httpx
import pytest
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import gait_pattern, simulate_walk
from gaitdash.testing.procs import Server
from gaitdash.testing.sessions import calibrate, login, open_session

WALK_S = 16.0
SIM = {"driver": "simulator", "seed": 7, "noise_deg": 0.1}


@pytest.fixture()
def server(tmp_path):
    data = tmp_path / "data"
    (data / "recordings").mkdir(parents=True)
    write_recording(
        data / "recordings" / "walk.csv", simulate_walk(duration_s=3.0, seed=1).recording()
    )
    s = Server(data).start()
    yield s
    s.stop()


def _peak(preset: str, side: str) -> float:
    """The simulator's true knee flexion peak (deg) of ``preset`` on ``side``."""
    return float(gait_pattern(preset).curves[side]["knee_flexion"].max())


def _walk(c, h, sid, simulation: dict | None) -> tuple[dict, dict]:
    """Record one walk started with ``simulation``: (start answer, its analysis)."""
    body = {} if simulation is None else {"simulation": simulation}
    r = c.post(f"/api/sessions/{sid}/trials", json=body, headers=h)
    assert r.status_code == 201, r.text
    started = r.json()
    time.sleep(WALK_S)
    r = c.post(f"/api/trials/{started['id']}/stop", headers=h)
    assert r.status_code == 200, r.text
    a = c.get(f"/api/trials/{started['id']}/analysis", headers=h)
    assert a.status_code == 200, a.text
    # the walker comes to rest (1.5 s) before the next walk's settings apply: a walk started
    # sooner begins with the end of this one (a fast machine answered the analysis sooner,
    # and the walk after the swapped one began with swapped strides)
    time.sleep(2.0)
    return started, a.json()


def _kfe3(a: dict, side: str) -> float:
    return a["sides"][side]["parameters"]["KFE3"]["mean"]


def test_each_walk_has_its_own_simulation(server):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    sid = open_session(c, SIM, h)["id"]
    calibrate(c, sid, h)

    # bad settings are refused in words before any trial exists
    for bad, words in (
        ({"swap": "arms"}, "unknown sensor swap"),
        ({"preset": "limp"}, "unknown gait preset"),
        ({"walking_speed_m_s": 9.0}, "walking_speed_m_s"),
    ):
        r = c.post(f"/api/sessions/{sid}/trials", json={"simulation": bad}, headers=h)
        assert r.status_code == 422 and words in r.text, r.text
    assert c.get(f"/api/sessions/{sid}", headers=h).json()["trials"] == []

    normal, a_normal = _walk(c, h, sid, {"preset": "normal", "walking_speed_m_s": 1.2})
    assert normal["simulation"] == {
        "preset": "normal",
        "walking_speed_m_s": 1.2,
        "turns": False,
        "swap": "none",
    }
    stiff, a_stiff = _walk(c, h, sid, {"preset": "stiff_knee"})
    assert stiff["simulation"]["preset"] == "stiff_knee"
    swapped, a_swapped = _walk(c, h, sid, {"swap": "thighs"})
    assert swapped["simulation"]["swap"] == "thighs"
    live = c.get(f"/api/sessions/{sid}", headers=h).json()["live"]
    assert live["simulation"] == swapped["simulation"]

    print(
        "KFE3 right/left (deg): normal",
        [round(_kfe3(a_normal, s), 1) for s in ("right", "left")],
        "stiff knee",
        [round(_kfe3(a_stiff, s), 1) for s in ("right", "left")],
        "truth",
        [round(_peak(p, "right"), 1) for p in ("normal", "stiff_knee")],
        "swap finding",
        a_swapped["sensor_swaps"]["findings"],
    )
    # the normal walk: as its truth; the stiff knee: the preset's peak, on the right only
    for side in ("right", "left"):
        assert _kfe3(a_normal, side) == pytest.approx(_peak("normal", side), abs=5), side
    assert _peak("normal", "right") - _peak("stiff_knee", "right") > 20  # what is tested
    assert _kfe3(a_stiff, "right") == pytest.approx(_peak("stiff_knee", "right"), abs=5)
    assert _kfe3(a_stiff, "right") < _kfe3(a_normal, "right") - 20
    assert _kfe3(a_stiff, "left") == pytest.approx(_kfe3(a_normal, "left"), abs=5)
    spt = a_normal["sides"]["right"]["spatiotemporal"]
    assert spt["speed_m_s"]["mean"] == pytest.approx(1.2, abs=0.08), spt

    # the swapped thighs: found in the walk's analysis; the walks before had no finding
    assert not a_normal["sensor_swaps"]["findings"] and not a_stiff["sensor_swaps"]["findings"]
    (finding,) = a_swapped["sensor_swaps"]["findings"]
    assert set(finding["sensors"]) == {"right_thigh", "left_thigh"}, finding

    # a walk without the object: the session's gait again, no swap
    _, a_again = _walk(c, h, sid, None)
    assert not a_again["sensor_swaps"]["findings"]
    assert _kfe3(a_again, "right") == pytest.approx(_kfe3(a_normal, "right"), abs=5)
    assert c.post(f"/api/sessions/{sid}/close", headers=h).status_code == 200


def test_a_walk_with_turns_has_them(server):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    sid = open_session(c, SIM, h)["id"]
    calibrate(c, sid, h)
    started, a = _walk(c, h, sid, {"turns": True})
    assert started["simulation"]["turns"] is True
    turns = a["turns"]
    assert len(turns) >= 1, a.get("turns")
    assert all(abs(abs(t["angle_deg"]) - 180) < 30 for t in turns), turns
    assert c.post(f"/api/sessions/{sid}/close", headers=h).status_code == 200


def test_other_devices_refuse_a_simulation(server):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    sid = open_session(c, {"driver": "replay", "recording": "walk.csv", "loop": True}, h)["id"]
    r = c.post(f"/api/sessions/{sid}/trials", json={"simulation": {"turns": True}}, headers=h)
    assert r.status_code == 400, r.text
    assert "for the simulator only" in r.json()["detail"]
    assert "replay" in r.json()["detail"]
    assert c.get(f"/api/sessions/{sid}", headers=h).json()["trials"] == []
    assert c.post(f"/api/sessions/{sid}/close", headers=h).status_code == 200
