"""What the simulated sensors add: their mountings on the segments and their errors.

Mountings (sensor frame in the segment's body frame): the paper's placement, arbitrary
ones, or identity. Errors: low-passed orientation noise, white gyroscope / accelerometer
noise and a constant bias per sensor (:data:`REALISTIC_IMU_NOISE` for the "realistic"
validation).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.errors import AnalysisError
from ...core.rotations import axis_angle
from ...core.segments import PELVIS, SIDES, leg_sensors


# --- mountings ------------------------------------------------------------------------------
def paper_mountings() -> dict[str, Rotation]:
    """Sensor-in-body-frame rotations of the paper's placement (Section 4.1).

    Pelvis x cranial, z posterior; thigh and shank x cranial, z lateral; foot z cranial,
    x posterior.
    """
    m = {PELVIS: Rotation.identity()}
    for side in SIDES:
        lateral = Rotation.identity() if side == "right" else axis_angle([1, 0, 0], np.pi)
        m[f"{side}_thigh"] = lateral
        m[f"{side}_shank"] = lateral
        m[f"{side}_foot"] = axis_angle([0, 0, 1], -np.pi / 2)
    return m


def random_mountings(
    rng: np.random.Generator, max_pelvis_tilt_deg: float = 30.0
) -> dict[str, Rotation]:
    """Arbitrary leg-sensor mountings; the pelvis sensor only tilted (heading aligned)."""
    m = {}
    phi = rng.uniform(0, 2 * np.pi)
    tilt_axis = np.array([0.0, np.cos(phi), np.sin(phi)])  # in the pelvis BF's y-z plane
    m[PELVIS] = axis_angle(tilt_axis, np.radians(rng.uniform(0, max_pelvis_tilt_deg)))
    for side in SIDES:
        for s in leg_sensors(side):
            m[s] = Rotation.random(rng=rng)
    return m


def _mountings(kind: str, rng: np.random.Generator) -> dict[str, Rotation]:
    if kind == "random":
        return random_mountings(rng)
    if kind == "paper":
        return paper_mountings()
    if kind == "identity":
        return {
            s: Rotation.identity() for s in (PELVIS, *leg_sensors("right"), *leg_sensors("left"))
        }
    raise AnalysisError(f"unknown mountings '{kind}'; choose random, paper or identity")


#: gyroscope and accelerometer noise of the "realistic" validation (per axis, per sensor):
#: white noise RMS per sample and a constant bias drawn once per sensor with this SD.
#: Uncalibrated consumer MEMS at 100 Hz: gyro 0.5 deg/s noise and bias, acc 0.02 m/s²
#: noise and 0.1 m/s² (10 mg) bias.
REALISTIC_IMU_NOISE = {
    "gyro_noise_rad_s": float(np.radians(0.5)),
    "gyro_bias_rad_s": float(np.radians(0.5)),
    "acc_noise_m_s2": 0.02,
    "acc_bias_m_s2": 0.1,
}


def _coloured_noise(
    rng, n: int, sigma: float, sampling_rate_hz: float, cutoff_hz: float = 20.0
) -> np.ndarray:
    """(n, 3) Gaussian noise, RMS ``sigma`` per axis, of ``n`` samples at ``sampling_rate_hz``,
    first-order low-passed at ``cutoff_hz``."""
    if sigma <= 0:
        return np.zeros((n, 3))
    white = rng.normal(size=(n, 3))
    f = np.fft.rfftfreq(n, d=1.0 / sampling_rate_hz)
    gain = 1.0 / np.sqrt(1.0 + (f / min(cutoff_hz, 0.45 * sampling_rate_hz)) ** 2)
    x = np.fft.irfft(np.fft.rfft(white, axis=0) * gain[:, None], n, axis=0)
    return sigma * x / x.std(axis=0, keepdims=True)


def _add_imu_noise(rng, signals: dict[str, np.ndarray], noise: float, bias: dict | None):
    """White noise of RMS ``noise`` and a constant per-sensor bias (``bias`` sensor -> (3,))."""
    out = {}
    for s, x in signals.items():
        y = x + (bias[s] if bias else 0.0)
        if noise > 0:
            y = y + rng.normal(0.0, noise, x.shape)
        out[s] = y
    return out


def _draw_biases(rng, sensors, sd: float) -> dict[str, np.ndarray] | None:
    return {s: rng.normal(0.0, sd, 3) for s in sensors} if sd > 0 else None
