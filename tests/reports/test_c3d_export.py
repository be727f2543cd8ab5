"""A trial as C3D (formats/c3dfile.py): the angles as Plug-in Gait points, the
events as C3D events, round-tripped through the ``c3d`` reader; in the zip, from the API."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.core.segments import JOINT_ANGLES
from gaitdash.formats.c3dfile import (
    PIG_SIGN,
    PLANES,
    POINT_NAMES,
    C3DEvent,
    read_c3d_angles,
    write_c3d_angles,
)
from gaitdash.formats.exports import read_mot
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AuditRepo
from gaitdash.testing.reportdata import build

pytest.importorskip("c3d")


def _angles(n: int, sides=("right", "left")) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    return {f"{side}_{j}_{a}": rng.normal(0, 25, n) for side in sides for j, a in JOINT_ANGLES}


def _expected(angles, side, joint):
    return np.column_stack(
        [angles[f"{side}_{a}"] * s for a, s in zip(PLANES[joint], PIG_SIGN, strict=True)]
    )


def test_round_trip_points_labels_rate_and_events():
    ang = _angles(523)
    ang["left_knee_flexion"][10] = np.nan  # an invalid sample
    events = [
        C3DEvent("Right", "Foot Strike", 0.41),
        C3DEvent("Left", "Foot Off", 0.873),
        C3DEvent("Left", "Foot Strike", 1.5),
        C3DEvent("Right", "Foot Off", 61.25),  # past a minute: seconds, not (min, s) folded
    ]
    data = write_c3d_angles(ang, 102.4, events)
    rate, points, back = read_c3d_angles(data)
    assert rate == pytest.approx(102.4, rel=1e-7)
    assert list(points) == [
        "LHipAngles",
        "LKneeAngles",
        "LAnkleAngles",
        "RHipAngles",
        "RKneeAngles",
        "RAnkleAngles",
    ]
    for (side, joint), label in POINT_NAMES.items():
        want = _expected(ang, side, joint)
        got = points[label]
        assert got.shape == (523, 3)
        if label == "LKneeAngles":
            assert np.isnan(got[10]).all()  # written invalid (residual -1)
            want, got = np.delete(want, 10, 0), np.delete(got, 10, 0)
        # float32 storage: equal to float32 precision
        np.testing.assert_array_equal(got, want.astype(np.float32).astype(np.float64))
    # Plug-in Gait signs: frontal negated, sagittal and transverse kept
    np.testing.assert_allclose(points["RHipAngles"][:, 1], -ang["right_hip_abduction"], rtol=1e-6)
    np.testing.assert_allclose(points["RHipAngles"][:, 0], ang["right_hip_flexion"], rtol=1e-6)
    np.testing.assert_allclose(
        points["RAnkleAngles"][:, 2], ang["right_ankle_internal_rotation"], rtol=1e-6
    )
    assert [(e.context, e.label) for e in back] == [(e.context, e.label) for e in events]
    np.testing.assert_allclose(
        [e.time_s for e in back], [e.time_s for e in events], rtol=1e-7, atol=1e-5
    )


def test_parameters_as_plug_in_gait_files_have_them():
    import c3d

    data = write_c3d_angles(
        _angles(50, sides=("right",)), 100.0, [C3DEvent("Right", "Foot Strike", 0.1)]
    )
    with pytest.warns(UserWarning, match="analog"):  # none written: c3d says so
        r = c3d.Reader(io.BytesIO(data))
    assert r.analog_used == 0
    assert [s.strip() for s in r.point_labels] == ["RHipAngles", "RKneeAngles", "RAnkleAngles"]
    assert [s.strip() for s in r.get("POINT:ANGLES").string_array] == [
        "RHipAngles",
        "RKneeAngles",
        "RAnkleAngles",
    ]
    assert r.get("POINT:ANGLE_UNITS").string_value.strip() == "deg"
    assert r.get("EVENT:USED").int16_value == 1
    assert r.frame_count == 50 and r.first_frame == 1


def test_the_header_states_each_components_sign_as_the_catalogue_does():
    """POINT:ANGLE_SIGNS (read with ezc3d) says, per point and component, what a positive
    value means: the catalogue's Plug-in Gait words, and where gaitdash's sign is negated."""
    ezc3d = pytest.importorskip("ezc3d")
    from gaitdash.core.angle_catalogue import ANGLES

    data = write_c3d_angles(_angles(20), 100.0)
    c = _ezc3d(ezc3d, data)
    labels = [s.strip() for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    signs = [s.strip() for s in c["parameters"]["POINT"]["ANGLE_SIGNS"]["value"]]
    expected = [
        f"{a.pig_point(side)} {a.pig_component}: {a.pig_positive} + "
        f"(gaitdash {a.id} {'negated' if a.pig_sign < 0 else 'as is'})"
        for side in ("left", "right")
        for a in ANGLES
    ]
    assert signs == expected
    assert labels == list(dict.fromkeys(s.split()[0] for s in signs))
    assert "RKneeAngles Y: adduction (varus) + (gaitdash knee_abduction negated)" in signs
    assert "RKneeAngles X: flexion + (gaitdash knee_flexion as is)" in signs


def _ezc3d(ezc3d, data: bytes):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "a.c3d"
        f.write_bytes(data)
        return ezc3d.c3d(str(f))


def test_a_walk_of_known_angles_reads_with_the_signs_the_header_states():
    """A simulated right and left leg with known joint angles (knee valgus, hip abduction,
    flexion, internal rotation, eversion, each with its own sign over time), through the
    core's angle computation and the writer, read back with ezc3d: every component is the
    known angle times the catalogue's Plug-in Gait sign, so a valgus knee reads negative in
    RKneeAngles Y (adduction/varus positive), as the header says."""
    ezc3d = pytest.importorskip("ezc3d")
    from gaitdash.core.angle_catalogue import ANGLES
    from gaitdash.core.angles import joint_angles
    from gaitdash.lab.simulate import body_orientations_from_angles
    from scipy.spatial.transform import Rotation

    n = 200
    phase = np.linspace(0.0, 2.0 * np.pi, n)
    truth = {}
    for side in ("right", "left"):
        for k, a in enumerate(ANGLES):
            amp = {"sagittal": 30.0, "frontal": 8.0, "transverse": 10.0}[a.plane]
            truth[f"{side}_{a.id}"] = 2.0 + amp * np.sin(phase + 0.4 * k)
    body = body_orientations_from_angles(Rotation.identity(n), truth)
    computed = joint_angles(body, ("right", "left"))
    for name, v in truth.items():  # the core reports the known angles with their signs
        np.testing.assert_allclose(computed[name], v, atol=1e-6)
    c = _ezc3d(ezc3d, write_c3d_angles(computed, 100.0))
    labels = [s.strip() for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    points = c["data"]["points"]  # (4, n points, n frames)
    signs = [s.strip() for s in c["parameters"]["POINT"]["ANGLE_SIGNS"]["value"]]
    for side in ("right", "left"):
        for a in ANGLES:
            label = a.pig_point(side)
            j, comp = labels.index(label), "XYZ".index(a.pig_component)
            np.testing.assert_allclose(
                points[comp, j, :], a.pig_sign * truth[f"{side}_{a.id}"], atol=1e-3
            )
            stated = next(s for s in signs if s.startswith(f"{label} {a.pig_component}:"))
            assert stated.endswith("negated)") == (a.pig_sign < 0)
    # the frontal plane is the one Plug-in Gait signs the other way
    assert {a.plane for a in ANGLES if a.pig_sign < 0} == {"frontal"}


def test_incomplete_or_empty_input_is_refused():
    with pytest.raises(ValueError):
        write_c3d_angles({"right_knee_flexion": np.zeros(5)}, 100.0)
    ang = _angles(5)
    ang["left_hip_flexion"] = np.zeros(4)
    with pytest.raises(ValueError):
        write_c3d_angles(ang, 100.0)


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    d = tmp_path_factory.mktemp("c3dapi")
    with TestClient(create_app(Settings(data_dir=d))) as c:
        assert (
            c.post(
                "/api/auth/setup", json={"username": "admin", "password": "long password"}
            ).status_code
            == 201
        )
        tok = c.post(
            "/api/auth/token", data={"username": "admin", "password": "long password"}
        ).json()
        c.headers.update({"Authorization": f"Bearer {tok['access_token']}"})
        c.built = build(d, sessions=1, n_trials=2, name="C3D Patient", identifier="MRN 55/x")
        yield c


def test_trial_c3d_agrees_with_the_zip_and_the_api(api):
    b = api.built
    tid, sid = b.trial_ids[0][0], b.session_ids[0]
    z = zipfile.ZipFile(io.BytesIO(api.get(f"/api/trials/{tid}/export.zip").content))
    _, t, cols = read_mot(z.read("angles.mot"))
    rate, points, events = read_c3d_angles(z.read("trial.c3d"))
    # the same angles as the .mot (which has 8 decimals): sample for sample from the walk's
    # first sample (time 0 in both; the .mot's calibration rows before it), Plug-in Gait signs
    assert rate == pytest.approx(1.0 / np.median(np.diff(t)), rel=1e-6)
    walk = t >= 0
    frame = np.rint(t[walk] * rate).astype(int)
    assert frame[0] == 0 and np.all(np.diff(frame) > 0)
    for side in ("right", "left"):
        for joint in ("hip", "knee", "ankle"):
            want = np.column_stack(
                [cols[f"{side}_{a}"] * s for a, s in zip(PLANES[joint], PIG_SIGN, strict=True)]
            )[walk]
            got = points[POINT_NAMES[(side, joint)]]
            assert got.shape[0] == frame[-1] + 1
            got = got[frame]
            ok = np.isfinite(want).all(axis=1)
            assert ok.mean() > 0.9
            np.testing.assert_allclose(got[ok], want[ok], atol=1e-4)
    # the events as events.csv has them (both count from the walk's first sample)
    lines = [x for x in z.read("events.csv").decode().splitlines() if not x.startswith("#")]
    rows = [x.split(",") for x in lines[1:]]
    names = {"heel_strike": "Foot Strike", "toe_off": "Foot Off"}
    want_ev = [(side.capitalize(), names[ev], float(ts)) for side, ev, ts, _ in rows]
    assert len(events) == len(want_ev) > 10
    assert {e.label for e in events} == {"Foot Strike", "Foot Off"}
    assert {e.context for e in events} == {"Left", "Right"}
    got_ev = sorted((e.context, e.label, round(e.time_s, 4)) for e in events)
    assert got_ev == sorted((c, lab, round(x, 4)) for c, lab, x in want_ev)
    # the C3D alone, from the API: same bytes as in the zip, a dated safe file name, audited
    r = api.get(f"/api/trials/{tid}/export.c3d")
    assert r.status_code == 200 and r.content == z.read("trial.c3d")
    name = r.headers["content-disposition"].split('filename="')[1].rstrip('"')
    assert name == f"gaitdash_MRN-55-x_session-{sid}-trial-{tid}_2026-01-10.c3d"
    with unit_of_work(b.read_factory) as s:
        assert any(
            e.detail.get("format") == "c3d" for e in AuditRepo(s).list(action="trial.export")
        )
    assert api.get("/api/trials/99999/export.c3d").status_code == 404


def test_cli_export_c3d(tmp_path, monkeypatch, capsys):
    from gaitdash.cli import main

    b = build(tmp_path / "d", name="Cli Patient", identifier="MRN-9")
    tid, sid = b.trial_ids[0][0], b.session_ids[0]
    monkeypatch.chdir(tmp_path)
    assert main(["export-c3d", str(tid), "--data-dir", str(tmp_path / "d")]) == 0
    f = tmp_path / f"gaitdash_MRN-9_session-{sid}-trial-{tid}_2026-01-10.c3d"
    rate, points, events = read_c3d_angles(f.read_bytes())
    assert rate > 0 and "RKneeAngles" in points and events
    with unit_of_work(b.read_factory) as s:
        assert AuditRepo(s).list(action="trial.export")[0].detail == {
            "format": "c3d",
            "via": "command line",
        }
    assert main(["export-c3d", "999", "--data-dir", str(tmp_path / "d")]) == 2
    assert "error:" in capsys.readouterr().err


def test_session_c3d_is_the_pooled_mean_cycle(api):
    """The pooled session as C3D: each point is the pooled mean curve that
    ``GET /api/sessions/{id}/analysis`` gives (Plug-in Gait signs), 101 frames at 100 Hz,
    Foot Strike at 0 and 100 %, Foot Off at the pooled stance %; walks chosen by number."""
    sid = api.built.session_ids[0]
    pooled = api.get(f"/api/sessions/{sid}/analysis").json()
    r = api.get(f"/api/sessions/{sid}/export.c3d")
    assert r.status_code == 200, r.text
    name = r.headers["content-disposition"].split('filename="')[1].rstrip('"')
    assert name == f"gaitdash_MRN-55-x_session-{sid}-pooled_2026-01-10.c3d"
    rate, points, events = read_c3d_angles(r.content)
    assert rate == 100.0
    curves = pooled["curves"]
    for side in ("right", "left"):
        for joint in ("hip", "knee", "ankle"):
            want = np.column_stack(
                [
                    np.array(curves[side][a]["mean"], dtype=float) * s
                    for a, s in zip(PLANES[joint], PIG_SIGN, strict=True)
                ]
            )
            got = points[POINT_NAMES[(side, joint)]]
            assert got.shape == (101, 3)
            np.testing.assert_allclose(got, want, atol=1e-3)
        ev = sorted((e.label, round(e.time_s, 4)) for e in events if e.context == side.title())
        stance = curves[side]["_toe_off_percent"]
        assert 55 < stance < 68, stance
        assert ev == [
            ("Foot Off", round(stance / 100, 4)),
            ("Foot Strike", 0.0),
            ("Foot Strike", 1.0),
        ]
    # one walk by number: its own mean, not the pool's
    walks = [t for t in pooled["trials"] if t["included"]]
    assert len(walks) == 2, pooled["trials"]
    one = api.get(f"/api/sessions/{sid}/export.c3d?trials={walks[0]['number']}")
    assert one.status_code == 200
    assert one.content != r.content
    assert api.get(f"/api/sessions/{sid}/export.c3d?trials=99").status_code == 422
    assert api.get("/api/sessions/99999/export.c3d").status_code == 404
    with unit_of_work(api.built.read_factory) as s:
        assert any(
            e.detail.get("format") == "c3d" for e in AuditRepo(s).list(action="session.export")
        )
