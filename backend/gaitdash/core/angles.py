"""Joint angles of hip, knee and ankle (paper Tables 2-4, Grood & Suntay / ISB JCS).

All functions take body-frame orientations (after calibration) as Rotations, or as (n, 4)
unit scalar-first quaternion arrays (the fast path for long recordings), of equal length,
and return degrees. The Table 3 formulas use ``asin`` and are limited to ±90°;
here α and γ use the full-range ``atan2`` form against the JCS reference axes of Table 2,
which equals Table 3 inside ±90°. β is ``acos(·) − π/2`` written as ``−asin(·)``
(identical, better conditioned). Right-leg signs as the formulas give; the left leg uses
the same formulas, then β and γ are negated (method.md).

Ankle internal rotation (not in the paper) is our documented extension: rotation about
the foot's z axis, ``γ = atan2(e2 · x_FT, e2 · y_FT)``, positive when the toes turn medially.
"""

from __future__ import annotations

import numpy as np

from .errors import AnalysisError
from .rotations import as_wxyz_array, frame_axes
from .segments import PELVIS, angle_columns, leg_sensors

# Vectors are (x, y, z) tuples of 1-D arrays (see rotations.frame_axes).


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _neg(a):
    return (-a[0], -a[1], -a[2])


def _unit_cross(a, b):
    c = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    n = np.sqrt(_dot(c, c))
    with np.errstate(invalid="ignore", divide="ignore"):
        return (c[0] / n, c[1] / n, c[2] / n)


def _jcs(e1, e3, e2, up_prox, fwd_prox, side_dist, fwd_dist, alpha_sign=1.0):
    """Grood & Suntay angles (deg) from the JCS axes.

    ``e1`` fixed proximal axis, ``e3`` distal long axis, ``e2`` floating axis (unit);
    ``up_prox``/``fwd_prox`` the proximal axes that give sin/cos of α; ``side_dist``/
    ``fwd_dist`` the distal axes that give sin/cos of γ.
    """
    alpha = alpha_sign * np.arctan2(_dot(e2, up_prox), _dot(e2, fwd_prox))
    beta = -np.arcsin(np.clip(_dot(e1, e3), -1.0, 1.0))
    gamma = np.arctan2(_dot(e2, side_dist), _dot(e2, fwd_dist))
    return np.degrees(alpha), np.degrees(beta), np.degrees(gamma)


def _hip(pv, th):
    (x_pv, y_pv, z_pv), (x_th, y_th, z_th) = pv, th
    e2 = _unit_cross(x_th, _neg(y_pv))  # Eq. 8
    return _jcs(_neg(y_pv), x_th, e2, x_pv, _neg(z_pv), z_th, _neg(y_th))


def _knee(th, sh):
    (x_th, y_th, z_th), (x_sh, y_sh, z_sh) = th, sh
    e2 = _unit_cross(x_sh, z_th)  # Eq. 8 (Table 2: x_SH × z_TH)
    return _jcs(z_th, x_sh, e2, x_th, _neg(y_th), z_sh, _neg(y_sh), alpha_sign=-1.0)


def _ankle(sh, ft):
    (x_sh, y_sh, z_sh), (x_ft, y_ft, z_ft) = sh, ft
    e2 = _unit_cross(z_ft, z_sh)  # Eq. 8
    return _jcs(z_sh, z_ft, e2, x_sh, _neg(y_sh), x_ft, y_ft)


def hip_angles(pelvis, thigh):
    """Hip flexion, abduction, internal rotation (deg), right-leg signs."""
    return _hip(frame_axes(pelvis), frame_axes(thigh))


def knee_angles(thigh, shank):
    """Knee flexion, abduction, internal rotation (deg), right-leg signs."""
    return _knee(frame_axes(thigh), frame_axes(shank))


def ankle_angles(shank, foot):
    """Ankle dorsiflexion, eversion, internal rotation (deg), right-leg signs."""
    return _ankle(frame_axes(shank), frame_axes(foot))


def leg_angles(side: str, pelvis, thigh, shank, foot) -> dict[str, np.ndarray]:
    """All nine angles of one leg as a dict ``{column name: (n,) deg}``, side signs applied."""
    if side not in ("right", "left"):
        raise AnalysisError(f"unknown side '{side}'")
    return _leg_from_axes(side, *(frame_axes(r) for r in (pelvis, thigh, shank, foot)))


def _leg_from_axes(side: str, pv, th, sh, ft) -> dict[str, np.ndarray]:
    mirror = -1.0 if side == "left" else 1.0
    values = []
    for a, b, g in (_hip(pv, th), _knee(th, sh), _ankle(sh, ft)):
        values += [a, mirror * b, mirror * g]
    return dict(zip(angle_columns(side), values, strict=True))


#: samples per block: the ~60 temporaries of a block stay in the CPU cache, which makes
#: long recordings ~2x faster than whole-array arithmetic (the loop is over blocks).
BLOCK = 8192


def joint_angles(body: dict, sides) -> dict[str, np.ndarray]:
    """Angles of every requested side from body-frame orientations (deg).

    Both legs go through one pass (the right leg's rows, then the left's, with the left's
    mirror signs applied after): half the numpy calls, which is what short live batches
    pay for.
    """
    quats = {k: as_wxyz_array(v) for k, v in body.items()}
    sides = list(sides)
    segments = {side: (PELVIS, *leg_sensors(side)) for side in sides}
    if quats[PELVIS].ndim == 1:
        out: dict[str, np.ndarray] = {}
        for side in sides:
            out.update(leg_angles(side, *(quats[s] for s in segments[side])))
        return out
    n = quats[PELVIS].shape[0]
    step = BLOCK // max(1, len(sides))
    # one block (every live batch): the block's own arrays are the result, no copy
    out = {} if n <= step else {c: np.empty(n) for side in sides for c in angle_columns(side)}
    right_columns = angle_columns("right")
    for a in range(0, n, step):
        b = min(n, a + step)
        m = b - a
        # rows: pelvis, thigh, shank, foot, each with one part per side; one frame_axes call
        stacked = np.concatenate(
            [quats[segments[side][i]][a:b] for i in range(4) for side in sides]
        )
        rows = len(sides) * m
        all_axes = frame_axes(stacked)
        axes = [
            tuple(tuple(c[i * rows : (i + 1) * rows] for c in v) for v in all_axes)
            for i in range(4)
        ]
        block = _leg_from_axes("right", *axes)
        for j, side in enumerate(sides):
            for k, (c_right, c) in enumerate(zip(right_columns, angle_columns(side), strict=True)):
                v = block[c_right][j * m : (j + 1) * m]
                # abduction and rotation (2nd and 3rd of each joint) change sign on the left
                v = -v if side == "left" and k % 3 else v
                if n <= step:
                    out[c] = v
                else:
                    out[c][a:b] = v
    return out
