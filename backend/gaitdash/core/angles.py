"""Joint angles of hip, knee and ankle (paper Tables 2-4, Grood & Suntay / ISB JCS).

All functions take body-frame orientations (after calibration) as Rotations of equal
length and return degrees. The Table 3 formulas use ``asin`` and are limited to ±90°;
here α and γ use the full-range ``atan2`` form against the JCS reference axes of Table 2,
which equals Table 3 inside ±90°. β is ``acos(·) − π/2`` written as ``−asin(·)``
(identical, better conditioned). Right-leg signs as the formulas give; the left leg uses
the same formulas, then β and γ are negated (method.md).

Ankle internal rotation (not in the paper) is our documented extension: rotation about
the foot's z axis, ``γ = atan2(e2 · x_FT, e2 · y_FT)``, positive when the toes turn medially.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import AnalysisError
from .rotations import axes
from .segments import PELVIS, angle_columns, leg_sensors


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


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


def hip_angles(pelvis: Rotation, thigh: Rotation):
    """Hip flexion, abduction, internal rotation (deg), right-leg signs."""
    x_pv, y_pv, z_pv = axes(pelvis)
    x_th, y_th, z_th = axes(thigh)
    e2 = _unit(np.cross(x_th, -y_pv))  # Eq. 8
    return _jcs(-y_pv, x_th, e2, x_pv, -z_pv, z_th, -y_th)


def knee_angles(thigh: Rotation, shank: Rotation):
    """Knee flexion, abduction, internal rotation (deg), right-leg signs."""
    x_th, y_th, z_th = axes(thigh)
    x_sh, y_sh, z_sh = axes(shank)
    e2 = _unit(np.cross(x_sh, z_th))  # Eq. 8 (Table 2: x_SH × z_TH)
    return _jcs(z_th, x_sh, e2, x_th, -y_th, z_sh, -y_sh, alpha_sign=-1.0)


def ankle_angles(shank: Rotation, foot: Rotation):
    """Ankle dorsiflexion, eversion, internal rotation (deg), right-leg signs."""
    x_sh, y_sh, z_sh = axes(shank)
    x_ft, y_ft, z_ft = axes(foot)
    e2 = _unit(np.cross(z_ft, z_sh))  # Eq. 8
    return _jcs(z_sh, z_ft, e2, x_sh, -y_sh, x_ft, y_ft)


def leg_angles(side: str, pelvis: Rotation, thigh: Rotation, shank: Rotation, foot: Rotation):
    """All nine angles of one leg as a dict ``{column name: (n,) deg}``, side signs applied."""
    if side not in ("right", "left"):
        raise AnalysisError(f"unknown side '{side}'")
    mirror = -1.0 if side == "left" else 1.0
    values = []
    for a, b, g in (hip_angles(pelvis, thigh), knee_angles(thigh, shank), ankle_angles(shank, foot)):
        values += [a, mirror * b, mirror * g]
    return dict(zip(angle_columns(side), values))


def joint_angles(body: dict[str, Rotation], sides) -> dict[str, np.ndarray]:
    """Angles of every requested side from body-frame orientations (deg)."""
    out: dict[str, np.ndarray] = {}
    for side in sides:
        th, sh, ft = (body[s] for s in leg_sensors(side))
        out.update(leg_angles(side, body[PELVIS], th, sh, ft))
    return out
