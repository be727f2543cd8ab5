"""Joint angles: documented signs per anatomical motion, truth under random mountings,
an independent scipy Cardan cross-check, and Table 3's asin form."""

import numpy as np
import pytest
from gaitdash.core.analysis import analyze
from gaitdash.core.angles import ankle_angles, hip_angles, joint_angles, knee_angles
from gaitdash.core.calibration import calibrate
from gaitdash.core.recording import Recording
from gaitdash.core.rotations import axes, from_wxyz, to_wxyz
from gaitdash.core.segments import SIDES, angle_columns, leg_sensors
from gaitdash.lab.simulate import body_orientations_from_angles, random_mountings
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

E, N, U = np.eye(3)  # world: x right of the subject, y anterior, z up


def _frame(x, y, z) -> Rotation:
    return Rotation.from_matrix(np.column_stack([x, y, z]))


# Neutral body frames straight from Table 1's description, independent of the code.
NEUTRAL = {
    "pelvis": _frame(U, -E, -N),
    "thigh": _frame(U, -N, E),
    "shank": _frame(U, -N, E),
    "foot": _frame(E, N, U),
}


def _rot(axis, deg):
    return Rotation.from_rotvec(np.radians(deg) * np.asarray(axis, float))


def _posed(side: str, joint: str, world_rotation: Rotation) -> dict[str, Rotation]:
    """Body frames with every segment distal to ``joint`` turned by ``world_rotation``."""
    distal = {"hip": ("thigh", "shank", "foot"), "knee": ("shank", "foot"), "ankle": ("foot",)}[
        joint
    ]
    frames = {"pelvis": NEUTRAL["pelvis"]}
    for seg in ("thigh", "shank", "foot"):
        r = NEUTRAL[seg]
        frames[f"{side}_{seg}"] = world_rotation * r if seg in distal else r
    return frames


# (joint, angle, world axis of the motion for the right leg); the left leg mirrors the
# frontal (about N) and transverse (about U) motions across the sagittal plane.
MOTIONS = [
    ("hip", "flexion", E, +1),  # knee moves forward
    ("hip", "abduction", N, -1),  # knee moves laterally
    ("hip", "internal_rotation", U, +1),  # front of the thigh turns medially
    ("knee", "flexion", E, -1),  # ankle moves backwards
    ("knee", "abduction", N, -1),  # ankle moves laterally (varus)
    ("knee", "internal_rotation", U, +1),
    ("ankle", "dorsiflexion", E, +1),  # toes up
    ("ankle", "eversion", N, -1),  # sole turns outwards
    ("ankle", "internal_rotation", U, +1),  # toes turn medially
]


@pytest.mark.parametrize("side", SIDES)
@pytest.mark.parametrize("joint,name,axis,sign", MOTIONS)
@pytest.mark.parametrize("deg", [-35.0, 25.0])
def test_each_anatomical_motion_alone_gives_its_documented_sign(side, joint, name, axis, sign, deg):
    mirror = -1 if (side == "left" and axis is not E) else 1
    frames = _posed(side, joint, _rot(axis, sign * mirror * deg))
    angles = joint_angles(frames, [side])
    target = f"{side}_{joint}_{name}"
    assert angles[target] == pytest.approx(deg, abs=1e-9)
    others = {k: v for k, v in angles.items() if k != target}
    assert max(abs(float(v)) for v in others.values()) < 1e-9, others


def _cardan_reference(prox: Rotation, dist: Rotation, c_prox, c_dist) -> np.ndarray:
    """Intrinsic E-N-U (scipy 'XYZ') Cardan angles of the distal anatomical frame."""
    a_p = prox * Rotation.from_matrix(c_prox)
    a_d = dist * Rotation.from_matrix(c_dist)
    return (a_p.inv() * a_d).as_euler("XYZ", degrees=True)


# anatomical axes (E, N, U at rest) expressed in each body frame: columns
C_PELVIS = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)
C_LEG = np.array([[0, 0, 1], [0, -1, 0], [1, 0, 0]], float)
C_FOOT = np.eye(3)


def test_formulas_equal_an_independent_scipy_cardan_decomposition():
    rng = np.random.default_rng(7)
    n = 2000
    prox = Rotation.random(n, rng=rng)
    dist = Rotation.random(n, rng=rng)
    cases = [
        (hip_angles, C_PELVIS, C_LEG, (1, -1, 1)),
        (knee_angles, C_LEG, C_LEG, (-1, -1, 1)),
        (ankle_angles, C_LEG, C_FOOT, (1, -1, 1)),
    ]
    for func, cp, cd, signs in cases:
        ours = np.column_stack(func(prox, dist))
        ref = _cardan_reference(prox, dist, cp, cd) * np.array(signs)
        ok = np.abs(ref[:, 1]) < 80  # away from gimbal lock
        diff = (ours[ok] - ref[ok] + 180) % 360 - 180
        assert np.abs(diff).max() < 1e-7, func.__name__


def test_full_range_form_equals_table3_asin_form_inside_90_degrees():
    rng = np.random.default_rng(3)
    pv = Rotation.random(3000, rng=rng)
    th = Rotation.random(3000, rng=rng)
    x_pv, y_pv, _ = axes(pv)
    x_th, _, z_th = axes(th)
    e2 = np.cross(x_th, -y_pv)
    e2 /= np.linalg.norm(e2, axis=1, keepdims=True)

    def dot(a, b):
        return np.einsum("ij,ij->i", a, b)

    alpha = np.degrees(np.arcsin(dot(e2, x_pv)))  # Table 3
    beta = np.degrees(np.arccos(dot(-y_pv, x_th)) - np.pi / 2)
    gamma = np.degrees(np.arcsin(dot(e2, z_th)))
    a, b, g = hip_angles(pv, th)
    inside = (np.abs(a) < 89) & (np.abs(g) < 89)
    assert inside.sum() > 500
    np.testing.assert_allclose(a[inside], alpha[inside], atol=1e-7)
    np.testing.assert_allclose(g[inside], gamma[inside], atol=1e-7)
    np.testing.assert_allclose(b, beta, atol=1e-6)


pose = st.floats(-50, 50)
knee = st.floats(0, 100)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    hip=st.tuples(st.floats(-30, 80), pose, pose),
    kn=st.tuples(knee, st.floats(-20, 20), pose),
    ank=st.tuples(st.floats(-40, 40), st.floats(-30, 30), pose),
    heading=st.floats(-180, 180),
    tilt=st.tuples(st.floats(-20, 20), st.floats(-20, 20)),
)
def test_random_mountings_and_poses_of_both_legs_give_the_true_angles(
    seed, hip, kn, ank, heading, tilt
):
    rng = np.random.default_rng(seed)
    mount = random_mountings(rng, max_pelvis_tilt_deg=40)
    # sample 0: standing still (calibration); sample 1: the pose; pelvis moved too
    truth = {}
    for side in SIDES:
        for col, v in zip(angle_columns(side), (*hip, *kn, *ank), strict=True):
            truth[col] = np.array([0.0, v])
    pelvis = _rot(U, heading) * Rotation.from_euler(
        "XYZ", [[0, 0, 0], [tilt[0], tilt[1], 10]], degrees=True
    )
    body = body_orientations_from_angles(pelvis, truth)
    imus = {s: r * mount[s] for s, r in body.items()}
    # sign flips on the way in and out must not matter
    imus = {s: from_wxyz(-to_wxyz(r)) for s, r in imus.items()}
    still = np.zeros(21, dtype=int)
    cal = calibrate(np.linspace(0.0, 2.0, 21), {s: r[still] for s, r in imus.items()}, (0.0, 2.0))
    got = joint_angles(cal.body_orientations(imus), SIDES)
    for col, v in truth.items():
        assert got[col][1] == pytest.approx(v[1], abs=1e-6), col


def test_analyze_reproduces_simulated_angles_exactly_without_noise():
    from gaitdash.lab.simulate import simulate_walk

    walk = simulate_walk(duration_s=20, noise_deg=0.0, seed=11)
    result = analyze(walk.recording())
    for col, truth in walk.angles.items():
        np.testing.assert_allclose(result.angles[col], truth, atol=1e-6, err_msg=col)


def test_recording_with_one_leg_is_analysed_for_that_leg_only():
    from gaitdash.lab.simulate import simulate_walk

    walk = simulate_walk(duration_s=20, noise_deg=0.0, seed=2, sides=("left",))
    rec = walk.recording()
    assert set(rec.sensors) == {"pelvis", *leg_sensors("left")}
    result = analyze(Recording(rec.time_s, rec.quaternions))
    assert set(result.sides) == {"left"}
    np.testing.assert_allclose(
        result.angles["left_knee_flexion"], walk.angles["left_knee_flexion"], atol=1e-6
    )
