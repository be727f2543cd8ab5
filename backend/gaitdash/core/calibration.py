"""Sensor-to-body calibration from a static upright posture (paper Section 2.1, method.md).

Steps (mirrored by comments in :func:`calibrate`):

1. Markley average of each sensor's orientation over the window (sign-safe).
2. Quality verdict: every sensor present without gaps, still (RMS spread), pelvis upright.
3. Pelvis gravity correction, Eqs. 2-6 (Eq. 3's sign typo fixed).
4. Body frames of Table 1 at the calibration pose.
5. Sensor-to-body offsets, Eq. 7.

Later, :meth:`Calibration.body_orientations` applies ``q_BF(t) = q_IMU(t) ⊗ (q_IMU^BF)*``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import CalibrationError
from .recording import GAP_S
from .rotations import as_wxyz_array, axis_angle, from_wxyz, quat_multiply, to_wxyz
from .segments import PELVIS, SENSORS

#: length of the guided standing calibration, seconds: the live session records this long,
#: and an analysis, the CLI and an imported recording default to the window 0 to this
CALIBRATION_WINDOW_S = 5.0
Z_GLOBAL = np.array([0.0, 0.0, 1.0])
#: Table 1: thigh = pelvis ⊗ rot(90°, x); foot = shank ⊗ rot(180°, (√2/2, 0, √2/2)).
ROT_THIGH = axis_angle([1.0, 0.0, 0.0], np.pi / 2)
ROT_FOOT = axis_angle([np.sqrt(0.5), 0.0, np.sqrt(0.5)], np.pi)


@dataclass(frozen=True)
class CalibrationSettings:
    """Thresholds of the calibration verdict."""

    max_spread_deg: float = 2.0  #: RMS angular distance from the window mean, per sensor
    max_pelvis_tilt_deg: float = 45.0  #: pelvis sensor x axis from vertical
    min_duration_s: float = 1.0  #: shortest acceptable window
    max_gap_s: float = GAP_S  #: longest pause between samples inside the window


@dataclass(frozen=True)
class Calibration:
    """Result of a calibration: per-sensor offsets ``q_IMU^BF`` and the quality figures.

    ``offsets`` map sensor name -> Rotation (sensor frame relative to its body frame);
    ``body_frames_0`` the body frames at the calibration pose; ``spread_deg`` the RMS
    angular distance of each sensor's samples from its mean over the window, degrees;
    ``pelvis_tilt_deg`` the angle between the pelvis sensor's x axis and vertical.
    """

    offsets: dict[str, Rotation]
    body_frames_0: dict[str, Rotation]
    spread_deg: dict[str, float]
    pelvis_tilt_deg: float
    window_s: tuple[float, float]
    n_samples: int
    warnings: list[str] = field(default_factory=list)

    @property
    def sensors(self) -> list[str]:
        return [s for s in SENSORS if s in self.offsets]

    def body_orientation(self, sensor: str, q_imu):
        """Body-frame orientation of one segment over time, ``q_IMU(t) ⊗ (q_IMU^BF)*``.

        Takes and returns a Rotation, or (n, 4) scalar-first arrays (the fast path).
        """
        off = self._offset_conjugates()[sensor]
        q = quat_multiply(as_wxyz_array(q_imu), off)
        return from_wxyz(q) if isinstance(q_imu, Rotation) else q

    def body_orientations(self, imus: dict) -> dict:
        """Body-frame orientations of every calibrated sensor found in ``imus``."""
        return {s: self.body_orientation(s, r) for s, r in imus.items() if s in self.offsets}

    def body_quaternion_stack(self, sensors: list[str], q_imu: np.ndarray) -> np.ndarray:
        """``body_orientation`` of several sensors at once: ``q_imu`` is (len(sensors), n, 4)
        scalar-first, so is the result (one product for all, for short live batches)."""
        cache = self.__dict__.setdefault("_right", {})  # frozen dataclass: cache by hand
        key = tuple(sensors)
        right = cache.get(key)
        if right is None:
            # p ⊗ c is linear in p: p @ R(c), one batched product for every sensor
            conj = self._offset_conjugates()
            right = cache[key] = np.stack([quat_multiply(np.eye(4), conj[s]) for s in key])
        return np.matmul(np.asarray(q_imu, float), right)

    def _offset_conjugates(self) -> dict[str, np.ndarray]:
        cache = self.__dict__.get("_conj")
        if cache is None:  # frozen dataclass: cache by hand, offsets never change
            cache = self.__dict__["_conj"] = {
                s: to_wxyz(r.inv(), canonical=False) for s, r in self.offsets.items()
            }
        return cache


def pelvis_gravity_correction(q_pelvis: Rotation) -> tuple[Rotation, float]:
    """Correction ``qc`` bringing the pelvis sensor's x axis onto global z (Eqs. 2-6).

    Returns ``(qc, theta_deg)``; ``qc`` is the identity when x is already vertical.
    """
    q0, q1, q2, q3 = to_wxyz(q_pelvis, canonical=False)
    # Eq. 2: x axis of the pelvis sensor in the global frame (first column of M(q)).
    x = q_pelvis.apply([1.0, 0.0, 0.0])
    # Eq. 3, corrected: z component of x is 2(q1 q3 - q0 q2) (the paper prints + q0 q2).
    cos_theta = np.clip(2.0 * (q1 * q3 - q0 * q2), -1.0, 1.0)
    theta = float(np.arccos(cos_theta))
    # Eq. 4: rotation axis orthogonal to x and ZG.
    n1 = np.cross(x, Z_GLOBAL)
    norm = np.linalg.norm(n1)
    if norm < 1e-12:
        return Rotation.identity(), np.degrees(theta)
    # Eq. 5: qc = (cos θ/2, n1 sin θ/2).
    return axis_angle(n1 / norm, theta), np.degrees(theta)


def body_frames_at_rest(pv0: Rotation, sensors) -> dict[str, Rotation]:
    """Table 1 body frames of every sensor given the corrected pelvis frame ``PV0``."""
    th0 = pv0 * ROT_THIGH
    ft0 = th0 * ROT_FOOT  # SH0 = TH0
    frames = {}
    for s in sensors:
        if s == PELVIS:
            frames[s] = pv0
        elif s.endswith("_foot"):
            frames[s] = ft0
        else:
            frames[s] = th0
    return frames


def orientation_spread_deg(r: Rotation, mean: Rotation) -> float:
    """RMS angular distance of samples ``r`` from ``mean``, degrees."""
    d = (mean.inv() * r).magnitude()
    return float(np.degrees(np.sqrt(np.mean(d**2))))


def calibrate(
    time_s: np.ndarray,
    imus: dict[str, Rotation],
    window_s: tuple[float, float],
    settings: CalibrationSettings | None = None,
) -> Calibration:
    """Calibrate every sensor in ``imus`` from the samples with ``window_s[0] <= t <= window_s[1]``.

    ``time_s`` is (n,) s; ``imus`` maps sensor name -> Rotation of length n (sensor to global)
    or an (n, 4) scalar-first quaternion array.
    Raises :class:`CalibrationError` naming the sensor and the figure that failed.
    """
    cfg = settings or CalibrationSettings()
    t = np.asarray(time_s, dtype=float)
    start, end = float(window_s[0]), float(window_s[1])
    if PELVIS not in imus:
        raise CalibrationError("the pelvis sensor is required for calibration")
    sel = np.flatnonzero((t >= start) & (t <= end))
    if end - start < cfg.min_duration_s or sel.size < 2:
        raise CalibrationError(
            f"calibration window {start:g}-{end:g} s is too short: it needs at least "
            f"{cfg.min_duration_s:g} s of samples (the guided calibration uses "
            f"{CALIBRATION_WINDOW_S:g} s)"
        )
    tw = t[sel]
    covered = tw[-1] - tw[0]
    if (
        covered < cfg.min_duration_s
        or tw[0] - start > cfg.max_gap_s
        or end - tw[-1] > cfg.max_gap_s
    ):
        raise CalibrationError(
            f"calibration window {start:g}-{end:g} s holds samples only from "
            f"{tw[0]:g} to {tw[-1]:g} s"
        )
    gaps = np.flatnonzero(np.diff(tw) > cfg.max_gap_s)
    if gaps.size:
        g = gaps[0]
        raise CalibrationError(
            f"calibration window has a gap of {tw[g + 1] - tw[g]:.2f} s without samples "
            f"at {tw[g]:.2f} s; repeat the calibration"
        )

    # 1. Markley average per sensor; 2. spread (stillness) and missing samples.
    means: dict[str, Rotation] = {}
    spread: dict[str, float] = {}
    for name, r in imus.items():
        q = as_wxyz_array(r[sel])
        if not np.isfinite(q).all():
            raise CalibrationError(f"sensor {name} has missing samples in the calibration window")
        rw = from_wxyz(q)
        means[name] = rw.mean()
        spread[name] = orientation_spread_deg(rw, means[name])
    moving = {s: v for s, v in spread.items() if v > cfg.max_spread_deg}
    if moving:
        worst = max(moving, key=lambda s: moving[s])
        raise CalibrationError(
            f"the subject moved during calibration: sensor {worst} moved {moving[worst]:.1f}° RMS "
            f"(limit {cfg.max_spread_deg:g}°); ask the patient to stand still and repeat",
            spread_deg=spread,
        )

    # 3. Pelvis gravity correction (Eqs. 2-6) and the upright check.
    qc, tilt_deg = pelvis_gravity_correction(means[PELVIS])
    if tilt_deg > cfg.max_pelvis_tilt_deg:
        raise CalibrationError(
            f"the pelvis sensor's x axis is {tilt_deg:.0f}° from vertical (limit "
            f"{cfg.max_pelvis_tilt_deg:g}°): mount it on the sacrum with x pointing up",
            spread_deg=spread,
        )
    pv0 = qc * means[PELVIS]  # Eq. 6

    # 4. Table 1 body frames; 5. Eq. 7 offsets q_IMU^BF = BF0* ⊗ q_IMU.
    frames = body_frames_at_rest(pv0, means)
    offsets = {s: frames[s].inv() * means[s] for s in means}
    warnings = []
    if tilt_deg > 20:
        warnings.append(f"pelvis sensor tilted {tilt_deg:.0f}° from vertical; check its mounting")
    return Calibration(
        offsets=offsets,
        body_frames_0=frames,
        spread_deg=spread,
        pelvis_tilt_deg=tilt_deg,
        window_s=(start, end),
        n_samples=int(sel.size),
        warnings=warnings,
    )
