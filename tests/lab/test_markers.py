"""Segment frames from markers: a hand-built marker set with known frames gives back its
joint angles through the project's own joint-coordinate code."""

import numpy as np
import pytest
from gaitdash.core.angles import leg_angles
from gaitdash.core.errors import AnalysisError
from gaitdash.core.segments import SIDES, angle_columns, leg_sensors
from gaitdash.lab import markers as mk
from gaitdash.lab.simulate import body_orientations_from_angles
from scipy.spatial.transform import Rotation

RNG = np.random.default_rng(7)
N = 40


def _chosen_angles():
    """Angles over N frames, within the JCS's unambiguous range, both legs."""
    out = {}
    for side in SIDES:
        for i, c in enumerate(angle_columns(side)):
            amp = (40.0, 12.0, 15.0, 60.0, 8.0, 15.0, 20.0, 10.0, 15.0)[i]
            out[c] = amp * np.sin(np.linspace(0, 2 * np.pi, N) + RNG.uniform(0, 6)) + RNG.normal(
                0, 2, N
            )
    return out


def _markers_from_frames(body, origin_mm):
    """Place ISB landmarks so that the marker frames are exactly ``body``'s frames."""
    ax = {k: [np.asarray(c) for c in r.as_matrix().transpose(2, 0, 1)] for k, r in body.items()}
    # pelvis: x up, y left, z posterior
    _, left, post = ax["pelvis"]
    right, ant = -left, -post
    m = {
        "R_IAS": origin_mm + 125.0 * right,
        "L_IAS": origin_mm - 125.0 * right,
        "R_IPS": origin_mm - 160.0 * ant + 45.0 * right,
        "L_IPS": origin_mm - 160.0 * ant - 45.0 * right,
    }
    pel = [m[k] for k in ("R_IAS", "L_IAS", "R_IPS", "L_IPS")]
    for side, s in (("right", "R"), ("left", "L")):
        lat = 1.0 if side == "right" else -1.0  # lateral = +z (right) on the right leg
        hjc = mk.hip_joint_centre_mm(side, *pel)
        x_th, _, z_th = ax[f"{side}_thigh"]
        kjc = hjc - 420.0 * x_th
        m[f"{s}_FLE"], m[f"{s}_FME"] = kjc + lat * 48.0 * z_th, kjc - lat * 48.0 * z_th
        x_sh, _, z_sh = ax[f"{side}_shank"]
        ajc = kjc - 400.0 * x_sh
        m[f"{s}_FAL"], m[f"{s}_TAM"] = ajc + lat * 35.0 * z_sh, ajc - lat * 35.0 * z_sh
        x_ft, y_ft, z_ft = ax[f"{side}_foot"]
        fcc = ajc - 50.0 * z_ft - 40.0 * y_ft
        m[f"{s}_FCC"] = fcc
        m[f"{s}_FM2"] = fcc + 180.0 * y_ft
        m[f"{s}_FM1"] = fcc + 170.0 * y_ft - lat * 30.0 * x_ft
        m[f"{s}_FM5"] = fcc + 150.0 * y_ft + lat * 35.0 * x_ft
    return m


def test_hand_built_markers_give_back_their_angles():
    angles = _chosen_angles()
    # an arbitrary lab: pelvis tilted, turned and walking about
    pelvis = Rotation.from_euler(
        "zyx",
        np.column_stack([RNG.uniform(-180, 180, N), RNG.normal(0, 8, N), RNG.normal(0, 8, N)]),
        degrees=True,
    )
    body = body_orientations_from_angles(pelvis, angles)
    origin = np.column_stack(
        [np.linspace(0, 1500, N), RNG.normal(0, 20, N), 950 + RNG.normal(0, 10, N)]
    )
    frames = mk.segment_frames(_markers_from_frames(body, origin))
    for key, r in body.items():  # the frames themselves
        np.testing.assert_allclose(frames[key].as_matrix(), r.as_matrix(), atol=1e-9)
    for side in SIDES:
        got = leg_angles(side, frames["pelvis"], *(frames[s] for s in leg_sensors(side)))
        for c in angle_columns(side):
            np.testing.assert_allclose(got[c], angles[c], atol=1e-6, err_msg=c)


def test_hip_joint_centre_is_harrington_2007_in_the_pelvis_frame():
    pw, pd = 240.0, 160.0
    o = np.array([10.0, 20.0, 900.0])
    offsets = np.array([[0, -pw / 2, 0], [0, pw / 2, 0], [-pd, -40, 0], [-pd, 40, 0]])
    m = list(o + offsets)
    # lab: x anterior, y left, z up -> right = -y
    r = mk.hip_joint_centre_mm("right", *m)
    lft = mk.hip_joint_centre_mm("left", *m)
    np.testing.assert_allclose(
        r - o, [-0.24 * pd - 9.9, -(0.33 * pw + 7.3), -0.30 * pw - 10.9], atol=1e-9
    )
    np.testing.assert_allclose(lft - o, [-0.24 * pd - 9.9, 0.33 * pw + 7.3, -0.30 * pw - 10.9])
    # the pelvis frame of that lab: x up, y left, z posterior
    np.testing.assert_allclose(
        mk.pelvis_frame(*m).as_matrix(), [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-12
    )


def test_missing_or_coincident_markers_are_refused():
    pelvis = {
        "R_IAS": np.array([0.0, -120, 900]),
        "L_IAS": np.array([0.0, 120, 900]),
        "R_IPS": np.array([-160.0, -40, 900]),
        "L_IPS": np.array([-160.0, 40, 900]),
        "R_FLE": np.array([0.0, -150, 500]),
    }
    with pytest.raises(AnalysisError, match="R_FME"):
        mk.segment_frames(pelvis, ("right",))
    with pytest.raises(AnalysisError, match="coincident"):
        mk.thigh_frame("right", np.zeros(3), np.zeros(3), np.zeros(3))
