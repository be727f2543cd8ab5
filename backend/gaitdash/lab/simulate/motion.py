"""Forward kinematics of the walk: the pose of every sample, its velocities, the pelvis.

Joint angles from the pattern's curves at the drive's phase and amplitude, world anatomical
frames with the heading, the stance foot laid flat in mid-stance, the leg chain's points,
velocities by central differences of the continuous motion, and the pelvis carried by the
feet rolling without slipping on their soles (blended across double support).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.rotations import axis_angle
from ...core.segments import SIDES, angle_columns
from .body import BodyDimensions, anatomical_frames_from_angles, chain_points
from .drive import _smoothstep
from .patterns import _N_HARMONICS, GaitPattern


def _trig(phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    arg = 2.0 * np.pi * np.multiply.outer(phase, np.arange(_N_HARMONICS + 1))
    return np.cos(arg), np.sin(arg)


def _frames(
    pattern: GaitPattern, coef: dict, phase_r: np.ndarray, env: np.ndarray, heading_rad
) -> tuple[dict[str, np.ndarray], dict[str, Rotation]]:
    """True joint angles (deg) and world anatomical frames of both legs and the pelvis for
    right-leg phases, walking amplitudes and headings (rad)."""
    phases = {"right": phase_r, "left": phase_r + 0.5}
    angles: dict[str, np.ndarray] = {}
    for side in SIDES:
        c, s = _trig(pattern.curve_phase(side, phases[side]))
        for col in angle_columns(side):
            angles[col] = env * (c @ coef[col][0] + s @ coef[col][1])
    c, s = _trig(pattern.curve_phase("right", phase_r))
    tilt, obl, rot = (
        env * (c @ coef[k][0] + s @ coef[k][1])
        for k in ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation")
    )
    heading = axis_angle([0, 0, 1], np.broadcast_to(heading_rad, phase_r.shape))
    # Pelvis in the world: anterior tilt about -E, right side up about -N, right forward about U.
    pelvis_anat = heading * Rotation.from_euler(
        "XYZ", np.column_stack([-tilt, -obl, rot]), degrees=True
    )
    frames = anatomical_frames_from_angles(pelvis_anat, angles, SIDES)
    for side in SIDES:
        _flat_foot(side, phases[side], env, frames, angles)
    return angles, frames


#: foot flat (own phase): the stance foot is laid flat from FLAT[0]..FLAT[1] on and lifted
#: again over FLAT[2]..FLAT[3] (quintic smoothsteps)
FOOT_FLAT_PHASES = (0.03, 0.12, 0.3, 0.36)
#: ... and only where the walking amplitude is above FLAT_FOOT_AMPLITUDE[0], fully from [1]
FLAT_FOOT_AMPLITUDE = (0.85, 0.99)


def _flat_foot(side: str, phase: np.ndarray, env, frames: dict, angles: dict) -> None:
    """Lay the stance foot flat on the floor in mid-stance, in place.

    The typical curves, put together, tilt the stance foot by a few degrees (pitch and roll
    rates up to 0.2 rad/s) in mid-stance, where a real foot lies still on the floor. Its
    tilt (the rotation beyond its heading) is scaled by ``1 - s`` with ``s`` 1 from
    :data:`FOOT_FLAT_PHASES` [1] to [2]; the heading is kept (the foot turns about the
    vertical through its contact point); fully only where the walking amplitude is at least
    :data:`FLAT_FOOT_AMPLITUDE` [1], not at all below [0]. The ankle angles are recomputed
    from the shank and the new foot frame, so the truth stays that of the orientations.
    """
    a0, a1, b0, b1 = FOOT_FLAT_PHASES
    q = phase % 1.0
    s = _smoothstep((q - a0) / (a1 - a0), 5)[0] * (1.0 - _smoothstep((q - b0) / (b1 - b0), 5)[0])
    # only in established walking: the slow first and last steps keep the curves' own foot
    s = (
        s
        * _smoothstep((np.asarray(env) - FLAT_FOOT_AMPLITUDE[0]) / np.ptp(FLAT_FOOT_AMPLITUDE), 5)[
            0
        ]
    )
    k = np.flatnonzero(s > 0)
    if k.size == 0:
        return
    name = f"{side}_foot"
    foot = frames[name]
    fwd = foot[k].apply([0.0, 1.0, 0.0])
    yaw = axis_angle([0, 0, 1], np.arctan2(-fwd[:, 0], fwd[:, 1]))
    tilt = (yaw.inv() * foot[k]).as_rotvec()
    new = yaw * Rotation.from_rotvec((1.0 - s[k])[:, None] * tilt)
    q_all = foot.as_quat()
    q_all[k] = new.as_quat()
    frames[name] = Rotation.from_quat(q_all)
    rel = frames[f"{side}_shank"][k].inv() * new
    e = rel.as_euler("XYZ", degrees=True)  # joint_rotation("ankle", ...) inverted
    cols = angle_columns(side)[6:9]
    for col, v in zip(
        cols,
        (
            e[:, 0],
            -e[:, 1] if side == "right" else e[:, 1],
            e[:, 2] if side == "right" else -e[:, 2],
        ),
        strict=True,
    ):
        angles[col] = angles[col].copy()
        angles[col][k] = v


#: time step of the central differences that give velocities, s
_STENCIL_S = 5e-4


@dataclass(frozen=True)
class _Motion:
    """The pose of every sample and its time derivatives (world frame)."""

    angles: dict[str, np.ndarray]
    frames: dict[str, Rotation]  #: sensor -> anatomical frame
    omega: dict[str, np.ndarray]  #: sensor -> (n, 3) angular velocity, rad/s
    points: dict[str, np.ndarray]  #: chain_points
    velocity: dict[str, np.ndarray]  #: their time derivatives


def _motion(pattern: GaitPattern, coef: dict, dims: BodyDimensions, drive: np.ndarray) -> _Motion:
    """Pose and velocities from ``drive`` (3, 3, n): phase, amplitude and heading (rad), each
    with its first two time derivatives.

    Every quantity is a smooth function of the three; it is evaluated at ``t`` and
    ``t -/+`` :data:`_STENCIL_S` with the inputs continued by their Taylor polynomials, and
    differentiated by central differences (errors ~1e-7 relative). So velocities are those
    of the continuous motion at each sample: no dependence on the sampling or on where a
    chunk starts.
    """
    h = _STENCIL_S
    n = drive.shape[2]
    d = np.repeat([-h, 0.0, h], n)  # the three instants, one evaluation (fewer small calls)
    x = (
        np.tile(drive[:, 0], 3)
        + d * np.tile(drive[:, 1], 3)
        + 0.5 * d * d * np.tile(drive[:, 2], 3)
    )
    all_angles, all_frames = _frames(pattern, coef, x[0], x[1], x[2])
    all_points = chain_points(all_frames, dims)
    before, now, after = slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n)
    angles = {c: v[now] for c, v in all_angles.items()}
    frames = {s: r[now] for s, r in all_frames.items()}
    om = {s: (r[after] * r[before].inv()).as_rotvec() / (2 * h) for s, r in all_frames.items()}
    points = {p: v[now] for p, v in all_points.items()}
    vel = {p: (v[after] - v[before]) / (2 * h) for p, v in all_points.items()}
    return _Motion(angles, frames, om, points, vel)


def _support_weight(pattern: GaitPattern, drive_phase: np.ndarray) -> np.ndarray:
    """(3, n) share (0..1) of the body the right foot carries, and its time derivatives.

    1 in right single support, 0 in right swing, a quintic smoothstep across each double
    support (left heel strike .. right toe off and right heel strike .. left toe off), so
    that the pelvis acceleration stays continuous. ``drive_phase`` (3, n): the right phase
    and its derivatives.
    """
    p, dp, ddp = drive_phase
    q = p % 1.0
    a = pattern.toe_off_fraction["left"] - 0.5  # left toe off, in right phase
    b = pattern.toe_off_fraction["right"] - 0.5  # right toe off after left heel strike
    s_up, d_up, dd_up = _smoothstep(q / a, 5)
    s_dn, d_dn, dd_dn = _smoothstep((q - 0.5) / b, 5)
    up, down = q < a, (q >= 0.5) & (q < 0.5 + b)
    w = np.where(up, s_up, np.where(q < 0.5, 1.0, np.where(down, 1.0 - s_dn, 0.0)))
    dw = np.where(up, d_up / a, np.where(down, -d_dn / b, 0.0))  # per phase
    ddw = np.where(up, dd_up / a**2, np.where(down, -dd_dn / b**2, 0.0))
    return np.stack([w, dw * dp, ddw * dp * dp + dw * ddp])


@dataclass
class _Support:
    """The pelvis drive's state: where each foot's sole touches the floor."""

    anchor: dict[str, np.ndarray] = field(default_factory=dict)  #: side -> (3,) m, G - rolled
    rolled: dict[str, np.ndarray] = field(default_factory=dict)  #: side -> (3,) m so far
    roll_velocity: dict[str, np.ndarray] = field(default_factory=dict)  #: last sample's
    #: sensor -> (velocity (3,), scalar-first orientation (4,)) half a sample after the last
    half: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    phase: float | None = None  #: right phase of the last sample


def _drive_pelvis(
    state: _Support,
    pattern: GaitPattern,
    motion: _Motion,
    drive_phase: np.ndarray,
    dt: float,
) -> np.ndarray:
    """(2, n, 3) position and velocity of the hip-centre midpoint, m and m/s.

    Each foot rolls without slipping on its sole (:meth:`BodyDimensions.sole_contact_m`):
    the contact point ``G`` on the floor moves with ``u' - omega x u`` (``u`` the contact
    point from the ankle in the world, ``omega`` the foot's angular velocity), which is zero
    when the foot pivots about a fixed point of its sole. A foot is planted at its heel
    strike where the leg chain puts it (height set to the floor); the pelvis is then
    ``G - r_G`` (``r_G`` the chain from the pelvis to the contact point) of the foot in
    stance, blended across double support with :func:`_support_weight`. Updates ``state``,
    so the walk carries on across calls.
    """
    n = drive_phase.shape[1]
    phase = drive_phase[0]
    weight = _support_weight(pattern, drive_phase)
    w = {"right": weight, "left": np.stack([1.0 - weight[0], -weight[1], -weight[2]])}
    first = state.phase is None
    pos, vel, roll_v, rolled = {}, {}, {}, {}
    for s in SIDES:
        ankle, contact = f"{s}_ankle", f"{s}_contact"
        om = motion.omega[f"{s}_foot"]
        u = motion.points[contact] - motion.points[ankle]
        du = motion.velocity[contact] - motion.velocity[ankle]
        roll_v[s] = du - np.cross(om, u)
        pos[s] = motion.points[contact]
        vel[s] = -(motion.velocity[ankle] + np.cross(om, u))
        inc = np.empty((n, 3))
        inc[0] = 0.0 if first else 0.5 * (state.roll_velocity[s] + roll_v[s][0]) * dt
        inc[1:] = 0.5 * (roll_v[s][1:] + roll_v[s][:-1]) * dt
        rolled[s] = (np.zeros(3) if first else state.rolled[s]) + np.cumsum(inc, axis=0)
    if first:  # standing: both feet on the floor, the hip centres above the origin
        p0 = np.array([0.0, 0.0, -pos["right"][0, 2]])
        for s in SIDES:
            g = p0 + pos[s][0]
            g[2] = 0.0
            state.anchor[s] = g - rolled[s][0]
    anchor = {s: np.broadcast_to(state.anchor[s], (n, 3)).copy() for s in SIDES}
    before = np.concatenate([[phase[0] if first else state.phase], phase[:-1]])
    plants = []
    for s, off in (("right", 0.0), ("left", 0.5)):
        idx = np.flatnonzero(np.floor(phase + off) > np.floor(before + off))
        plants += [(int(i), s) for i in idx]
    for i, s in sorted(plants):
        o = "left" if s == "right" else "right"
        pelvis = anchor[o][i] + rolled[o][i] - pos[o][i]
        new = pelvis + pos[s][i]
        new[2] = 0.0
        anchor[s][i:] = new - rolled[s][i]
    out = np.zeros((2, n, 3))
    for s in SIDES:
        ws, dws = (x[:, None] for x in w[s][:2])
        from_foot = anchor[s] + rolled[s] - pos[s]
        out[0] += ws * from_foot
        out[1] += dws * from_foot + ws * vel[s]
        state.anchor[s] = anchor[s][-1].copy()
        state.rolled[s] = rolled[s][-1].copy()
        state.roll_velocity[s] = roll_v[s][-1].copy()
    state.phase = float(phase[-1])
    return out
