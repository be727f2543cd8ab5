"""A whole simulated walk at once: :func:`simulate_walk` and its settings and result.

A standing calibration followed by walking (bouts, turns, stride-time variability), the
samples of every sensor with the truth (angles, heel strikes, toe offs, positions, strides).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.errors import AnalysisError
from ...core.recording import Recording
from ...core.rotations import axis_angle, to_wxyz
from ...core.segments import SIDES
from .body import BodyDimensions, body_dimensions
from .drive import _envelope, _half_steps, _heading, _stride_phase
from .imu import _imu
from .motion import _Support
from .patterns import GaitPattern, gait_pattern
from .sensors import _add_imu_noise, _coloured_noise, _draw_biases, _mountings
from .truth import _reference_phase, kinematic_stride_length_m, stride_truth


@dataclass(frozen=True)
class SimulationSettings:
    """What to simulate. Times in seconds, rates in Hz, angles in degrees."""

    duration_s: float = 60.0
    sampling_rate_hz: float = 100.0  #: samples per second per sensor (an option's default)
    standing_s: float = 5.0  #: still calibration posture at the start
    preset: str = "normal"
    stride_time_s: float | None = None  #: None: the preset's (or from walking_speed_m_s)
    stride_time_cv: float = 0.02  #: stride-to-stride coefficient of variation
    ramp_s: float = 1.5  #: gait initiation: amplitude grows from standing to full walking
    walking_bouts_s: tuple[tuple[float, float], ...] | None = None  #: None: standing_s..end
    sides: tuple[str, ...] = SIDES
    mountings: str = "random"  #: "random", "paper" or "identity"
    noise_deg: float = 0.2  #: RMS orientation noise per axis (low-pass, ~20 Hz)
    heading_drift_deg_per_min: float = 0.0  #: max |drift rate| per sensor, drawn at random
    sign_flips: bool = True  #: flip the quaternion sign of random samples
    heading_deg: float = 0.0  #: walking direction in the global frame
    #: turns of the whole body about the vertical: (start_s, angle_deg, duration_s) each,
    #: angle left (counter-clockwise seen from above) positive, smoothstep heading profile
    turns: tuple[tuple[float, float, float], ...] = ()
    #: the truth holds the events where the walking amplitude is at least this (1: where
    #: walking is fully established; lower to count the steps of initiation and termination)
    truth_min_amplitude: float = 1.0
    seed: int | None = 0
    height_m: float = 1.75  #: the walker's standing height: segment lengths
    #: None: the stride time sets the speed; else the stride time is the stride length the
    #: legs make (:func:`kinematic_stride_length_m`) over this speed
    walking_speed_m_s: float | None = None
    gyro_noise_rad_s: float = 0.0  #: white gyroscope noise, RMS per axis and sample
    gyro_bias_rad_s: float = 0.0  #: SD of a constant gyroscope bias per axis and sensor
    acc_noise_m_s2: float = 0.0  #: white accelerometer noise, RMS per axis and sample
    acc_bias_m_s2: float = 0.0  #: SD of a constant accelerometer bias per axis and sensor


@dataclass(frozen=True)
class SimulatedWalk:
    """Simulated samples and their ground truth.

    ``gyro`` / ``acc``: sensor -> (n, 3) angular velocity (rad/s) and specific force
    (m/s², ``R^T (a - g)``, g = (0, 0, -9.81)) in the sensor frame, from the true motion
    (plus the IMU noise asked for; the orientation noise of ``quaternions`` is not in
    them). ``positions``: true (n, 3) positions, m, global frame (z up, the floor at
    z = 0) of every sensor and of the landmarks of :func:`chain_points`, plus
    ``hip_centre``. ``strides``: side -> true per-stride values (:func:`stride_truth`).
    """

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]  #: sensor -> (n, 4) scalar-first, sensor to global
    angles: dict[str, np.ndarray]  #: true joint angles, deg, method.md column names
    events: dict[str, dict[str, np.ndarray]]  #: side -> heel_strike / toe_off -> times, s
    mountings: dict[str, Rotation]  #: sensor -> sensor frame in body frame
    walking: np.ndarray  #: (n,) 0..1 walking amplitude (0 standing)
    settings: SimulationSettings
    pattern: GaitPattern = field(repr=False)
    gyro: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    acc: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    positions: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    strides: dict[str, dict[str, np.ndarray]] = field(default_factory=dict, repr=False)
    dimensions: BodyDimensions | None = field(default=None, repr=False)

    def recording(self, imu: bool = True) -> Recording:
        """The samples as a :class:`Recording` (what the CSV contract holds): orientations,
        and with ``imu`` every sensor's gyroscope and accelerometer."""
        meta = {
            "sampling_rate_hz": f"{self.settings.sampling_rate_hz:g}",
            "source": (
                f"gaitdash simulator, preset {self.settings.preset}, seed {self.settings.seed}"
            ),
        }
        if not imu:
            return Recording(self.time_s, dict(self.quaternions), {}, meta)
        return Recording(
            self.time_s, dict(self.quaternions), {}, meta, dict(self.gyro), dict(self.acc)
        )


def simulate_walk(settings: SimulationSettings | None = None, **overrides) -> SimulatedWalk:
    """Simulate a standing calibration followed by walking; see :class:`SimulationSettings`.

    Forward kinematics: segment lengths from ``height_m`` (:func:`body_dimensions`), the
    joint angles and segment orientations through the leg chain, the pelvis carried by the
    foot in stance (:func:`_drive_pelvis`), so that the walking speed is stride length over
    stride time; gyroscope and accelerometer of every sensor from that motion.
    """
    cfg = settings or SimulationSettings()
    if overrides:
        cfg = SimulationSettings(**{**cfg.__dict__, **overrides})
    if not 10 <= cfg.sampling_rate_hz <= 2000:
        raise AnalysisError("sampling rate must be between 10 and 2000 Hz")
    if cfg.duration_s <= 0:
        raise AnalysisError("duration must be positive")
    if not 0 <= cfg.stride_time_cv < 0.25:
        raise AnalysisError("stride-time variability must be between 0 and 0.25")
    rng = np.random.default_rng(cfg.seed)
    pattern = gait_pattern(cfg.preset)
    coef = pattern.coefficients()
    dims = body_dimensions(cfg.height_m)
    stride = cfg.stride_time_s or pattern.stride_time_s
    if cfg.walking_speed_m_s is not None:
        if not 0.1 <= cfg.walking_speed_m_s <= 3.0:
            raise AnalysisError("walking speed must be between 0.1 and 3 m/s")
        stride = kinematic_stride_length_m(cfg.preset, cfg.height_m) / cfg.walking_speed_m_s
    n = round(cfg.duration_s * cfg.sampling_rate_hz)
    t = np.arange(n) / cfg.sampling_rate_hz
    bouts = cfg.walking_bouts_s or ((cfg.standing_s, cfg.duration_s + 10 * cfg.ramp_s),)
    env = _envelope(t, bouts, cfg.ramp_s)

    # 1. Stride timing: right heel strikes at integer phase, left half a stride later.
    t0 = bouts[0][0]
    n_strides = int(np.ceil((cfg.duration_s - t0) / (stride * (1 - 4 * cfg.stride_time_cv)))) + 3
    durations = stride * (1 + cfg.stride_time_cv * rng.standard_normal(n_strides))
    durations = np.clip(durations, 0.5 * stride, 1.5 * stride)
    hs = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    dt = 1.0 / cfg.sampling_rate_hz
    fine = _half_steps(t, dt)
    phase = _stride_phase(fine, hs, durations, stride)
    phases = {"right": phase[0, ::2], "left": phase[0, ::2] + 0.5}

    # 2.-3. Forward kinematics: angles, segment frames, the walk, sensor signals.
    drive = np.stack(
        [phase, _envelope(fine, bouts, cfg.ramp_s), _heading(fine, cfg.heading_deg, cfg.turns)]
    )
    mountings = _mountings(cfg.mountings, rng)
    imu = _imu(_Support(), pattern, coef, dims, drive, dt, mountings, cfg.sides)
    quats = {}
    for sensor, r in imu.orientation.items():
        noise = _coloured_noise(rng, n, np.radians(cfg.noise_deg), cfg.sampling_rate_hz)
        if cfg.noise_deg > 0:
            r = r * Rotation.from_rotvec(noise)
        if cfg.heading_drift_deg_per_min:
            drift_rad_s = rng.uniform(-1, 1) * np.radians(cfg.heading_drift_deg_per_min) / 60.0
            r = axis_angle([0, 0, 1], drift_rad_s * t) * r
        q = to_wxyz(r)
        flip = rng.random(n) < 0.2  # drawn either way: the same seed gives the same walk
        if cfg.sign_flips:
            q = q * np.where(flip, -1.0, 1.0)[:, None]
        quats[sensor] = q
    gyro = _add_imu_noise(
        rng, imu.gyro, cfg.gyro_noise_rad_s, _draw_biases(rng, imu.gyro, cfg.gyro_bias_rad_s)
    )
    acc = _add_imu_noise(
        rng, imu.acc, cfg.acc_noise_m_s2, _draw_biases(rng, imu.acc, cfg.acc_bias_m_s2)
    )

    # 4. Truth events where walking is fully established (or as established as asked).
    events, strides = {}, {}
    for side in cfg.sides:
        ph = phases[side]
        full = env[0] >= min(cfg.truth_min_amplitude, 1.0) - 1e-12
        ev = {}
        for name, frac in (("heel_strike", 0.0), ("toe_off", pattern.toe_off_fraction[side])):
            x = ph - frac
            idx = np.flatnonzero(np.floor(x[1:]) > np.floor(x[:-1]))
            # interpolate the crossing time between samples
            target = np.floor(x[idx + 1])
            tc = t[idx] + (target - x[idx]) / (x[idx + 1] - x[idx]) * (t[idx + 1] - t[idx])
            ev[name] = tc[full[idx] & full[idx + 1]]
        events[side] = ev
        strides[side] = stride_truth(
            t, imu.positions, ev["heel_strike"], ph, side, _reference_phase(pattern, side)
        )
    return SimulatedWalk(
        t,
        quats,
        imu.angles,
        events,
        mountings,
        env[0],
        cfg,
        pattern,
        gyro,
        acc,
        imu.positions,
        strides,
        dims,
    )


def simulated_strides(walk: SimulatedWalk, side: str, settings=None):
    """The foot-trajectory method's stride parameters of one simulated foot, over the
    strides of the truth (``walk.strides[side]``, true heel strikes and toe offs):
    :func:`~gaitdash.core.trajectory.foot_trajectory` on the foot's gyro and acc, then
    :func:`~gaitdash.core.trajectory.stride_parameters`. Compare with ``walk.strides``."""
    from ...core.trajectory import foot_trajectory, stride_parameters

    s, t = f"{side}_foot", walk.time_s
    tr = foot_trajectory(t, walk.gyro[s], walk.acc[s], walk.quaternions[s], settings)
    truth = walk.strides[side]
    to = np.searchsorted(t, walk.events[side]["toe_off"])
    return tr, stride_parameters(tr, truth["start_idx"], truth["end_idx"], to)
