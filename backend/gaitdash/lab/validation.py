"""Validation of the method against a reference (paper Sections 3 and 5.2, Tables 7-9).

Two parts, both pure numpy/scipy (no I/O; reading files is the caller's job):

1. **The rigid two-segment joint in simulation** (:func:`simulate_joint_experiment`,
   :func:`joint_validation`, :func:`validate_joint`). The rig of :mod:`.rig` is measured by
   four simulated IMUs with device errors (the :class:`SensorErrorModel` below); the protocol
   is the paper's: per trial a static rest window for the calibration, then postures
   0, 20, ..., 80, -20, ..., -80° held still and averaged over 10 s windows; IMUs 3 and 4 swap
   holders (POS-1/POS-2) from trial to trial, so each trial measures J1 and J4 or J2 and J3;
   several trials per session, two sessions (days). The statistics are the paper's:
   RMSE per posture (Table 8), Lin's CCC per posture (Table 9) from the first session against
   the goniometer, and ICC(A,1) = ICC(2,1) test-retest between sessions with its 95 % CI
   (Table 7).

2. **Two IMUs across a real joint against optical truth** (:func:`two_imu_recording`,
   :func:`fuse_imu`, :func:`two_segment_angles`, :func:`dfjimu_validation`): the dfjimu data
   (Weygers & Kok 2020) hold raw accelerometer and gyroscope samples and the optical
   orientation of each sensor; the IMU orientations are fused here and the joint angles from
   IMUs and from optics are compared with the same statistics.

The sensor error model (simulation)
-----------------------------------
When a sensor is still, an AHRS filter converges to the orientation its accelerometer and
magnetometer define, so each static window is simulated sample by sample as the TRIAD
solution of the device's *distorted* readings (gravity first, the magnetic field's horizontal
part gives heading), plus a heading state that has not fully settled, then averaged over the
window with Markley's method (as the paper averages its 10 s windows). For a sensor of true
orientation ``R`` (sensor -> global, global x = magnetic north, z up)::

    f = (I + A) R^T z + b_a + n_a                  accelerometer, in g
    m = (I + S) R^T B + h + n_m                    magnetometer, in units of |B|
    R_meas = Rz(psi_device + psi_day + psi_trial + walk) * TRIAD(f, m)

with, per physical device (imu1..imu4, drawn once: the same devices on both days):

* ``A``: per-axis scale errors (SD ``acc_scale``) and axis misalignment (off-diagonal
  entries, SD ``acc_misalignment_deg``); ``b_a``: bias (SD ``acc_bias_g``). Their effect
  on tilt changes as the sensor turns (e.g. a scale difference between two axes tilts the
  estimate by up to half of it at 45°), which is the main source of α errors.
* ``S``: symmetric soft-iron matrix (SD ``mag_soft_iron``), ``h``: hard-iron offset fixed to
  the sensor (SD ``mag_hard_iron``); ``B`` Earth's field with dip ``mag_inclination_deg``.
  Both make the heading error depend on the sensor's orientation, so it grows and changes
  sign with the posture and differs between IMUs and holders: the secondary-plane (β, γ)
  errors the paper attributes to heading (its Section 5.2).
* ``psi_device``: a heading inconsistency between the devices that is the same every day
  (SD ``heading_device_deg``: e.g. magnetometer-to-accelerometer misalignment); ``psi_day``
  a further one per session (SD ``heading_day_deg``: a different magnetic environment each
  day), ``psi_trial`` one per trial (SD ``heading_trial_deg``), and ``walk`` a heading
  random walk from window to window (step SD ``heading_walk_deg``: a filter whose heading
  has not quite settled).
* ``n_a``, ``n_m``: white noise per sample (``acc_noise_g``, ``mag_noise``) at
  ``sampling_rate_hz``, averaged over ``window_s`` (postures) and ``calibration_s`` (rest).

The defaults are plausible for consumer MEMS MARG sensors after factory calibration
(10 mg-class accelerometer bias, 1 % scale, 0.5° misalignment, a few % of residual
iron distortion, heading consistent to a couple of degrees); they were chosen so that the
outcome resembles the paper's Section 5.2 (α RMSE about 1°, β and γ several degrees, the
largest at the extreme postures), not fitted to its tables. :meth:`SensorErrorModel.ideal`
switches every error off (the paper's Section 5.1 simulation).

Statistics and their degenerate cases
-------------------------------------
RMSE at a posture is over the session's trials of a representation. For Lin's CCC the paper
gives a value "per posture", but at one posture the goniometer reading is a constant, and
Lin's CCC against a constant is 0 whatever the error (its numerator ``2 s_xy`` vanishes) and
0/0 with no error. Here the CCC at posture ``p`` pairs the trials at the rest posture (0°)
with the trials at ``p``: the agreement over the movement from rest to ``p``; ``all`` pools
all nine postures; the 0° column is not defined (NaN). For β and γ the reference is 0 at
every posture, so their CCC is 0 by construction when there is any error and NaN when there
is none: CCC cannot grade secondary-plane agreement against a zero reference (RMSE does), and
the paper's β/γ CCC values cannot be reproduced from its description. ICC(A,1) treats each
(posture, trial) as a subject and the sessions as raters; a table without any variation
(β, γ with no error) has no ICC (NaN). Values within ``ROUND_OFF_DEG`` of each other count as
equal, so round-off does not produce spurious statistics.

Two IMUs on real hardware (dfjimu): filter choice
-------------------------------------------------
The files hold no magnetometer, so a 6-axis (gyroscope + accelerometer) filter is needed.
:func:`fuse_imu` uses ``ahrs.filters.Madgwick`` in its IMU form with Madgwick's published
gain (β = 0.033, not tuned on these data): one gain with a physical meaning (gyroscope
error), no noise covariances to guess, and the filter that is the usual baseline in this
literature. ``ahrs``' Mahony filter integrates a gyro-bias estimate driven by the
accelerometer alone; with its default gains (``k_P = 1``, ``k_I = 0.3``) it diverged on these
fast, accelerated recordings (errors of tens of degrees). ``ahrs``' EKF needs noise
variances we do not know and has no bias state either. Known limitation of Madgwick: its
accelerometer step has a fixed size (2β = 3.8°/s) and is taken at the a-priori orientation,
so in fast motion the estimate leads by a degree or two even with perfect sensors
(``tests/test_dfjimu.py`` measures it on synthetic data). Heading is unobservable without a
magnetometer, so two things are done physically rather than by fitting: each filter starts
from the first optical orientation of its sensor (heading and tilt agree with the reference
at t = 0), and the gyroscope bias is removed as the mean rate over the still period at the
start of the recording (0.3-0.7°/s per axis on these sensors, the same at the end of the
files; up to ~40° per minute if it all integrated about the vertical, though in these
motions the accelerometer corrects much of it). ``ahrs`` is an optional (test) dependency:
it is imported inside :func:`fuse_imu` only. ``ahrs`` quaternions
are scalar-first like gaitdash's; conversions go through scipy (``ahrs``' ``q2euler`` has a
yaw bug). The reference orientations ``q_GS`` map sensor to optical-global frame (their
angular rate matches the gyroscope in the sensor frame, and gravity is +z).

Joint angles of the two-IMU data: Grood & Suntay's JCS of the relative orientation, i.e.
:func:`gaitdash.core.angles.knee_angles` (which is exactly an intrinsic Cardan
decomposition: proximal fixed axis, floating axis, distal axis) applied after a constant
relabelling of the sensor axes: the dfjimu joints turn about the sensors' y axes first and,
for the 2-DOF joint, about the distal sensor's z axis second, so knee ``z`` := sensor ``y``
and knee ``x`` := sensor ``z``. α is then the rotation about the hinge (sensor-1 y), β the
floating-axis angle and γ the rotation about sensor-2 z; it equals scipy's intrinsic
``"YXZ"`` Cardan angles up to the knee equations' sign of α. The optical reference has
short glitches (in data_1D_01 one marker cluster flips by 178° for four samples), found as
samples where the optical orientation turns more than ``GLITCH_DEG`` per sample beyond what
the gyroscope measured, and left out of the statistics (their number is reported).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.angles import knee_angles
from ..core.errors import CoreError
from ..core.rotations import from_wxyz, to_wxyz
from ..core.stats import icc_a1, lins_ccc, lins_ccc_ci, rmse
from .rig import (
    DEVICES,
    POSTURES_DEG,
    REPRESENTATIONS,
    RigSetup,
    holder_arrangement,
    measured_representations,
    random_setup,
    rig_angles,
    rig_orientations,
)

__all__ = [
    "ANGLES",
    "POSTURE_SEQUENCE_DEG",
    "AgreementTable",
    "CCCTable",
    "DataFileError",
    "DfjimuValidation",
    "ICCTable",
    "JointExperiment",
    "JointValidation",
    "RMSETable",
    "SensorErrorModel",
    "TwoImuRecording",
    "agreement",
    "dfjimu_validation",
    "fuse_imu",
    "joint_validation",
    "reference_glitches",
    "simulate_joint_experiment",
    "still_start",
    "two_imu_recording",
    "two_segment_angles",
    "validate_joint",
]

ANGLES = ("alpha", "beta", "gamma")
#: the order the postures are visited in a trial (after the rest window of the calibration).
POSTURE_SEQUENCE_DEG = (0.0, 20.0, 40.0, 60.0, 80.0, -20.0, -40.0, -60.0, -80.0)
#: differences below this (degrees) are round-off: "no error", "no variation".
ROUND_OFF_DEG = 1e-9
#: optical glitch: the reference turns this much more than the gyroscope in one sample (deg).
GLITCH_DEG = 10.0

_Z = np.array([0.0, 0.0, 1.0])


class DataFileError(CoreError):
    """A validation data file (e.g. a dfjimu .mat) does not have the expected content."""


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


# ============================================================================ error model


@dataclass(frozen=True)
class SensorErrorModel:
    """Orientation errors of the rig's IMUs in static windows (see the module docstring).

    Every field but the sampling ones is an SD of a normal distribution; units in the names.
    """

    acc_bias_g: float = 0.006  #: accelerometer bias per axis, per device (g)
    acc_scale: float = 0.006  #: accelerometer scale-factor error per axis, per device
    acc_misalignment_deg: float = 0.3  #: accelerometer axis misalignment, per device
    mag_soft_iron: float = 0.04  #: soft-iron matrix entries (symmetric), per device
    mag_hard_iron: float = 0.04  #: hard-iron offset per axis, per device (fraction of |B|)
    heading_device_deg: float = 2.0  #: fixed heading offset per device (same every day)
    heading_day_deg: float = 0.3  #: further heading inconsistency per device and session
    heading_trial_deg: float = 0.2  #: further heading inconsistency per device and trial
    heading_walk_deg: float = 0.05  #: heading random-walk step from one window to the next
    acc_noise_g: float = 0.004  #: white noise per sample
    mag_noise: float = 0.01  #: white noise per sample (fraction of |B|)
    mag_inclination_deg: float = 35.0  #: dip of Earth's field (not an error)
    sampling_rate_hz: float = 50.0  #: the paper's 50 Hz
    window_s: float = 10.0  #: posture windows: "the last 10 s" of each
    calibration_s: float = 5.0  #: rest window of the calibration at the start of a trial

    _SAMPLING = ("mag_inclination_deg", "sampling_rate_hz", "window_s", "calibration_s")

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not np.isfinite(v) or (v < 0 and f.name != "mag_inclination_deg"):
                raise ValueError(
                    f"sensor error model: {f.name} must be a finite number >= 0, got {v}"
                )
        if not abs(self.mag_inclination_deg) < 85:
            raise ValueError("sensor error model: mag_inclination_deg must be within ±85°")
        if self.samples(self.window_s) < 1 or self.samples(self.calibration_s) < 1:
            raise ValueError("sensor error model: windows must hold at least one sample")

    @classmethod
    def ideal(cls, **sampling) -> SensorErrorModel:
        """No error at all (the paper's Section 5.1 simulation); sampling fields may be given."""
        zero = {f.name: 0.0 for f in fields(cls) if f.name not in cls._SAMPLING}
        return cls(**{**zero, **sampling})

    @property
    def is_ideal(self) -> bool:
        return all(getattr(self, f.name) == 0 for f in fields(self) if f.name not in self._SAMPLING)

    def samples(self, seconds: float) -> int:
        return round(seconds * self.sampling_rate_hz)

    def scaled(self, factor: float) -> SensorErrorModel:
        """Every error SD multiplied by ``factor`` (sampling unchanged)."""
        return replace(
            self,
            **{
                f.name: getattr(self, f.name) * factor
                for f in fields(self)
                if f.name not in self._SAMPLING
            },
        )


@dataclass(frozen=True)
class _Device:
    acc_matrix: np.ndarray
    acc_bias: np.ndarray
    mag_matrix: np.ndarray
    mag_offset: np.ndarray


def _draw_device(rng: np.random.Generator, m: SensorErrorModel) -> _Device:
    mis = np.radians(m.acc_misalignment_deg)
    a = np.eye(3) + np.diag(rng.normal(0.0, m.acc_scale, 3))
    off = rng.normal(0.0, mis, (3, 3))
    a += off - np.diag(np.diag(off))
    s = rng.normal(0.0, m.mag_soft_iron, (3, 3))
    s = np.eye(3) + (s + s.T) / np.sqrt(2.0)  # symmetric, entries with SD mag_soft_iron
    return _Device(a, rng.normal(0.0, m.acc_bias_g, 3), s, rng.normal(0.0, m.mag_hard_iron, 3))


def _field(m: SensorErrorModel) -> np.ndarray:
    inc = np.radians(m.mag_inclination_deg)
    return np.array([np.cos(inc), 0.0, -np.sin(inc)])  # north and down (northern hemisphere)


def _triad(f: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """Scalar-first quaternions (sensor -> global, x north, z up) from readings (..., 3)."""
    z = f / np.linalg.norm(f, axis=-1, keepdims=True)
    y = np.cross(z, mag)
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    x = np.cross(y, z)
    rows = np.stack([x, y, z], axis=-2)  # rows = global axes in sensor coordinates
    shape = rows.shape[:-2]
    q = to_wxyz(Rotation.from_matrix(rows.reshape(-1, 3, 3)), canonical=False)
    return q.reshape(*shape, 4)


def _markley_mean(q: np.ndarray) -> np.ndarray:
    """Markley's average (as ``Rotation.mean``) of (..., n, 4) quaternions -> (..., 4)."""
    m = np.einsum("...ni,...nj->...ij", q, q)
    _, vec = np.linalg.eigh(m)
    return vec[..., :, -1]


def _measure(
    dev: _Device,
    truth: Rotation,
    heading_deg: np.ndarray,
    n: int,
    m: SensorErrorModel,
    rng: np.random.Generator,
) -> Rotation:
    """Window-averaged measured orientations of one device, one per true orientation."""
    w = len(truth)
    g_s = truth.inv().apply(_Z)  # (w, 3)
    b_s = truth.inv().apply(_field(m))
    f = g_s @ dev.acc_matrix.T + dev.acc_bias
    mag = b_s @ dev.mag_matrix.T + dev.mag_offset
    f = f[:, None, :] + rng.normal(0.0, m.acc_noise_g, (w, n, 3))
    mag = mag[:, None, :] + rng.normal(0.0, m.mag_noise, (w, n, 3))
    mean = from_wxyz(_markley_mean(_triad(f, mag)))
    # left-multiplying every sample by Rz commutes with Markley's mean
    return Rotation.from_rotvec(np.radians(heading_deg)[:, None] * _Z) * mean


# ============================================================================ experiment


@dataclass(frozen=True)
class JointExperiment:
    """Calibrated angles of the simulated rigid-joint experiment.

    ``angles[J]`` is (n_sessions, n_trials_J, 9, 3) deg: α, β, γ at the postures of
    ``postures_deg`` (Table 8 order, 80 ... -80); ``trials[J]`` the (0-based) trial numbers
    of each session that measured J; ``reference`` (9, 3) the goniometer: (posture, 0, 0).
    """

    postures_deg: np.ndarray
    reference: np.ndarray
    angles: dict[str, np.ndarray]
    trials: dict[str, tuple[int, ...]]
    n_sessions: int
    n_trials: int
    seed: int
    model: SensorErrorModel
    setup: RigSetup


def simulate_joint_experiment(
    sessions: int = 2,
    trials: int = 20,
    seed: int = 0,
    model: SensorErrorModel | None = None,
    setup: RigSetup | None = None,
) -> JointExperiment:
    """Simulate the paper's rigid-joint experiment (Section 3.3) with sensor errors.

    ``sessions`` days of ``trials`` trials; per trial a calibration rest window, then the
    postures of :data:`POSTURE_SEQUENCE_DEG`, each a still window averaged over
    ``model.window_s``; IMUs 3 and 4 swap holders every trial. The rig geometry (``setup``,
    random by default) and the devices' errors are the same in every session; the random
    streams of the setup, the devices and each trial are independent, so the same seed gives
    the same devices whatever ``trials`` is.
    """
    model = SensorErrorModel() if model is None else model
    if int(sessions) != sessions or sessions < 1:
        raise ValueError(f"sessions must be a whole number >= 1, got {sessions}")
    if int(trials) != trials or trials < 2:
        raise ValueError(
            f"trials must be a whole number >= 2 (each holder arrangement once), got {trials}"
        )
    sessions, trials = int(sessions), int(trials)
    root = np.random.SeedSequence(int(seed))
    s_setup, s_devices, s_sessions = root.spawn(3)
    if setup is None:
        setup = random_setup(np.random.default_rng(s_setup))
    rng_dev = np.random.default_rng(s_devices)
    devices = {d: _draw_device(rng_dev, model) for d in DEVICES}
    heading0 = rng_dev.normal(0.0, model.heading_device_deg, len(DEVICES))

    seq = np.array(POSTURE_SEQUENCE_DEG)
    to_table = [int(np.flatnonzero(seq == p)[0]) for p in POSTURES_DEG]
    truth_rest = rig_orientations(setup, np.array([0.0]))
    truth = rig_orientations(setup, seq)
    n_win, n_cal = model.samples(model.window_s), model.samples(model.calibration_s)

    out: dict[str, list] = {j: [[] for _ in range(sessions)] for j in REPRESENTATIONS}
    trial_ids: dict[str, list[int]] = {j: [] for j in REPRESENTATIONS}
    for s, s_seq in enumerate(s_sessions.spawn(sessions)):
        s_day, s_trials = s_seq.spawn(2)
        rng_day = np.random.default_rng(s_day)
        day = heading0 + rng_day.normal(0.0, model.heading_day_deg, len(DEVICES))
        for t, t_seq in enumerate(s_trials.spawn(trials)):
            rng = np.random.default_rng(t_seq)
            arrangement = holder_arrangement(t)
            keys = {
                "imu1": "imu1",
                "imu2": "imu2",
                **{d: f"{d}_{pos}" for d, pos in arrangement.items()},
            }
            calib, postures = {}, {}
            for i, (dev, key) in enumerate(keys.items()):
                walk = np.cumsum(rng.normal(0.0, model.heading_walk_deg, seq.size + 1))
                walk -= walk[0]  # the calibration window starts the walk
                psi = day[i] + rng.normal(0.0, model.heading_trial_deg) + walk
                calib[key] = _measure(devices[dev], truth_rest[key], psi[:1], n_cal, model, rng)[0]
                postures[key] = _measure(devices[dev], truth[key], psi[1:], n_win, model, rng)
            js = measured_representations(arrangement)
            res = rig_angles(postures, seq, calibration=calib, representations=js)
            for j in js:
                out[j][s].append(res.calibrated[j][to_table])
                if s == 0:
                    trial_ids[j].append(t)
    angles = {j: _frozen(np.array(v)) for j, v in out.items()}
    reference = np.column_stack([POSTURES_DEG, np.zeros(9), np.zeros(9)])
    return JointExperiment(
        _frozen(POSTURES_DEG),
        _frozen(reference),
        angles,
        {j: tuple(v) for j, v in trial_ids.items()},
        sessions,
        trials,
        int(seed),
        model,
        setup,
    )


# ============================================================================ statistics


def _ccc(measured: np.ndarray, reference: np.ndarray) -> tuple[float, float, float]:
    """Lin's CCC with its 95 % CI; NaN where undefined (see the module docstring)."""
    x, y = np.ravel(measured), np.ravel(reference)
    if np.ptp(y) <= ROUND_OFF_DEG and np.max(np.abs(x - y)) <= ROUND_OFF_DEG:
        return np.nan, np.nan, np.nan  # 0/0: no variation and no error
    if x.size >= 3 and np.ptp(y) > 0 and np.ptp(x) > 0:
        r = lins_ccc_ci(x, y)
        return r.ccc, r.ci_low, r.ci_high
    try:
        return lins_ccc(x, y), np.nan, np.nan  # e.g. constant reference: CCC 0, no CI
    except ValueError:
        return np.nan, np.nan, np.nan


def _icc(table: np.ndarray) -> tuple[float, float, float]:
    """ICC(A,1) with its 95 % CI; NaN for a table without any variation."""
    if np.ptp(table) <= ROUND_OFF_DEG:
        return np.nan, np.nan, np.nan
    try:
        r = icc_a1(table)
    except ValueError:
        return np.nan, np.nan, np.nan
    return r.icc, r.ci_low, r.ci_high


def _nan_extreme(a: np.ndarray, fn) -> np.ndarray:
    """``fn`` (np.max/np.min) over the last axis ignoring NaN; NaN where all are NaN."""
    out = np.full(a.shape[:-1], np.nan)
    for idx in np.ndindex(*a.shape[:-1]):
        v = a[idx][np.isfinite(a[idx])]
        if v.size:
            out[idx] = fn(v)
    return out


@dataclass(frozen=True)
class RMSETable:
    """Table 8: ``values[j, a, p]`` RMSE (deg) of representation j, angle a, posture p."""

    representations: tuple[str, ...]
    postures_deg: np.ndarray
    values: np.ndarray  #: (4, 3, 9)
    maximum: np.ndarray  #: (4, 3): max over the postures
    n_trials: dict[str, int]
    session: int


@dataclass(frozen=True)
class CCCTable:
    """Table 9: Lin's CCC of the rest-to-posture movement, per posture (NaN at 0°).

    ``values[j, a, p]`` pairs the trials at 0° with those at posture p; ``overall[j, a]``
    pools all nine postures; ``minimum[j, a]`` is the smallest defined per-posture value.
    ``ci_*`` are the 95 % CIs (NaN where Lin's CI is undefined, e.g. a constant reference).
    """

    representations: tuple[str, ...]
    postures_deg: np.ndarray
    values: np.ndarray  #: (4, 3, 9)
    ci_low: np.ndarray
    ci_high: np.ndarray
    overall: np.ndarray  #: (4, 3)
    overall_ci_low: np.ndarray
    overall_ci_high: np.ndarray
    minimum: np.ndarray  #: (4, 3)
    session: int


@dataclass(frozen=True)
class ICCTable:
    """Table 7: test-retest ICC(A,1) between sessions with its 95 % CI, per J and angle.

    Subjects are the (posture, trial) pairs (``n_subjects``), raters the sessions.
    """

    representations: tuple[str, ...]
    icc: np.ndarray  #: (4, 3)
    ci_low: np.ndarray
    ci_high: np.ndarray
    n_subjects: dict[str, int]
    n_sessions: int


@dataclass(frozen=True)
class JointValidation:
    """Tables 7-9 of a simulated experiment; ``icc`` is None with a single session."""

    rmse: RMSETable
    ccc: CCCTable
    icc: ICCTable | None
    n_sessions: int
    n_trials: int
    seed: int
    model: SensorErrorModel
    notes: tuple[str, ...] = field(default=())


def joint_validation(exp: JointExperiment, session: int = 0) -> JointValidation:
    """RMSE and CCC (of ``session``, the paper's first day) and the test-retest ICC(A,1)."""
    if not 0 <= session < exp.n_sessions:
        raise ValueError(f"session must be between 0 and {exp.n_sessions - 1}, got {session}")
    reps = tuple(REPRESENTATIONS)
    n_p = exp.postures_deg.size
    i0 = int(np.flatnonzero(exp.postures_deg == 0)[0])
    rm = np.zeros((4, 3, n_p))
    cc, lo, hi = (np.full((4, 3, n_p), np.nan) for _ in range(3))
    ov, ov_lo, ov_hi = (np.full((4, 3), np.nan) for _ in range(3))
    ic, ic_lo, ic_hi = (np.full((4, 3), np.nan) for _ in range(3))
    for j, name in enumerate(reps):
        a = exp.angles[name][session]  # (trials, 9, 3)
        ref = np.broadcast_to(exp.reference, a.shape)
        for k in range(3):
            for p in range(n_p):
                rm[j, k, p] = rmse(a[:, p, k], ref[:, p, k])
                if p != i0:
                    both = [i0, p]
                    cc[j, k, p], lo[j, k, p], hi[j, k, p] = _ccc(a[:, both, k], ref[:, both, k])
            ov[j, k], ov_lo[j, k], ov_hi[j, k] = _ccc(a[:, :, k], ref[:, :, k])
            if exp.n_sessions >= 2:
                table = exp.angles[name][:, :, :, k].reshape(exp.n_sessions, -1).T
                ic[j, k], ic_lo[j, k], ic_hi[j, k] = _icc(table)
    n_trials = {j: int(exp.angles[j].shape[1]) for j in reps}
    rmse_t = RMSETable(
        reps, exp.postures_deg, _frozen(rm), _frozen(rm.max(axis=2)), n_trials, session
    )
    ccc_t = CCCTable(
        reps,
        exp.postures_deg,
        _frozen(cc),
        _frozen(lo),
        _frozen(hi),
        _frozen(ov),
        _frozen(ov_lo),
        _frozen(ov_hi),
        _frozen(_nan_extreme(cc, np.min)),
        session,
    )
    icc_t = None
    notes = [
        (
            "CCC at posture p pairs the trials at 0° with those at p (the movement from rest); "
            "the 0° column is undefined; 'all' pools the nine postures."
        ),
        (
            "beta and gamma: the goniometer reads 0 at every posture, so Lin's CCC is 0 whenever "
            "there is any error and undefined (nan) when there is none; RMSE grades them."
        ),
    ]
    if exp.n_sessions >= 2:
        icc_t = ICCTable(
            reps,
            _frozen(ic),
            _frozen(ic_lo),
            _frozen(ic_hi),
            {j: n_p * n_trials[j] for j in reps},
            exp.n_sessions,
        )
        notes.append(
            "ICC(A,1): subjects = (posture, trial) pairs, raters = sessions; "
            "nan where the angle does not vary at all."
        )
    else:
        notes.append("ICC(A,1) test-retest needs at least two sessions.")
    return JointValidation(
        rmse_t, ccc_t, icc_t, exp.n_sessions, exp.n_trials, exp.seed, exp.model, tuple(notes)
    )


def validate_joint(
    sessions: int = 2, trials: int = 20, seed: int = 0, model: SensorErrorModel | None = None
) -> JointValidation:
    """:func:`simulate_joint_experiment` then :func:`joint_validation`."""
    return joint_validation(simulate_joint_experiment(sessions, trials, seed, model))


# ============================================================================ two IMUs (dfjimu)


@dataclass(frozen=True)
class TwoImuRecording:
    """Raw data of two IMUs across a joint with their optical reference orientations.

    ``acc`` (2, n, 3) m/s², ``gyr`` (2, n, 3) rad/s in each sensor's frame; ``reference``
    two Rotations of n samples each (sensor -> optical global frame, z up).
    """

    sampling_rate_hz: float
    acc: np.ndarray
    gyr: np.ndarray
    reference: tuple[Rotation, Rotation]
    source: str = ""

    @property
    def n_samples(self) -> int:
        return int(self.acc.shape[1])


def _field_of(data, name: str, where: str):
    names = list(data) if isinstance(data, Mapping) else getattr(data.dtype, "names", None)
    if not names or name not in names:
        raise DataFileError(
            f"{where}: struct 'data' has no field '{name}' "
            f"(fields: {', '.join(map(str, names)) if names else 'none'})"
        )
    return np.asarray(data[name])


def two_imu_recording(mat: Mapping, source: str = "") -> TwoImuRecording:
    """Check and convert a dfjimu .mat (as ``scipy.io.loadmat`` returns it).

    Expected: struct ``data`` with ``rate`` (Hz), ``sensorData`` n x 12 =
    [acc1 gyr1 acc2 gyr2] and ``ref`` n x >=8 with scalar-first ``q_GS1``, ``q_GS2`` in
    columns 0-3 and 4-7 (``data`` may also be a plain mapping of those names). Raises
    :class:`DataFileError` naming what is wrong.
    """
    where = source or "dfjimu file"
    if "data" not in mat:
        keys = [k for k in mat if not str(k).startswith("__")]
        raise DataFileError(f"{where}: no variable 'data' (found: {', '.join(keys) or 'none'})")
    data = mat["data"]
    if not isinstance(data, Mapping):
        data = np.asarray(data)
        if data.dtype.names is None or data.size != 1:
            raise DataFileError(f"{where}: 'data' must be a single MATLAB struct")
        data = data.reshape(-1)[0]

    def numeric(name: str, min_cols: int, max_cols: int | None = None) -> np.ndarray:
        v = _field_of(data, name, where)
        try:
            v = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise DataFileError(f"{where}: '{name}' is not numeric") from None
        if v.ndim != 2 or v.shape[1] < min_cols or (max_cols and v.shape[1] > max_cols):
            want = f"{min_cols}" if max_cols == min_cols else f"at least {min_cols}"
            raise DataFileError(
                f"{where}: '{name}' must be an n x {want} matrix, got shape {v.shape}"
            )
        return v

    sampling_rate_hz = _field_of(data, "rate", where)
    try:
        sampling_rate_hz = float(np.asarray(sampling_rate_hz, dtype=float).reshape(-1)[0])
    except (TypeError, ValueError, IndexError):
        raise DataFileError(f"{where}: 'rate' must be a number (Hz)") from None
    if not (np.isfinite(sampling_rate_hz) and sampling_rate_hz > 0):
        raise DataFileError(
            f"{where}: 'rate' must be a positive number of Hz, got {sampling_rate_hz}"
        )
    sensors = numeric("sensorData", 12, 12)
    ref = numeric("ref", 8)
    n = sensors.shape[0]
    if ref.shape[0] != n:
        raise DataFileError(f"{where}: 'sensorData' has {n} rows but 'ref' has {ref.shape[0]}")
    if n < 2 * sampling_rate_hz:
        raise DataFileError(f"{where}: only {n} samples; at least 2 s are needed")
    for name, v in (("sensorData", sensors), ("ref", ref[:, :8])):
        bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
        if bad.size:
            raise DataFileError(
                f"{where}: '{name}' has missing or infinite values (first at row {bad[0] + 1})"
            )
    quats = []
    for i in range(2):
        q = ref[:, 4 * i : 4 * i + 4]
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 0.1)
        if bad.size:
            raise DataFileError(
                f"{where}: 'ref' columns {4 * i + 1}-{4 * i + 4} (q_GS{i + 1}) are "
                f"not unit quaternions (row {bad[0] + 1}: norm {norm[bad[0]]:.3f})"
            )
        quats.append(from_wxyz(q))
    acc = np.stack([sensors[:, 0:3], sensors[:, 6:9]])
    gyr = np.stack([sensors[:, 3:6], sensors[:, 9:12]])
    return TwoImuRecording(
        sampling_rate_hz, _frozen(acc), _frozen(gyr), (quats[0], quats[1]), source
    )


def reference_glitches(rec: TwoImuRecording, threshold_deg: float = GLITCH_DEG) -> np.ndarray:
    """Boolean mask of samples whose optical orientation (of either sensor) is a glitch.

    A step is bad when the reference's rotation from one sample to the next differs from
    the gyroscope's by more than ``threshold_deg``; the samples between the first and the
    last bad step of a burst (bad steps less than 0.5 s apart) are marked.
    """
    n = rec.n_samples
    bad_step = np.zeros(n - 1, dtype=bool)
    for i in range(2):
        r = rec.reference[i]
        step = r[:-1].inv() * r[1:]
        gyro = Rotation.from_rotvec(rec.gyr[i, 1:] / rec.sampling_rate_hz)
        bad_step |= np.degrees((step.inv() * gyro).magnitude()) > threshold_deg
    mask = np.zeros(n, dtype=bool)
    idx = np.flatnonzero(bad_step)
    if idx.size:
        gap = max(1, round(0.5 * rec.sampling_rate_hz))
        bursts = np.split(idx, np.flatnonzero(np.diff(idx) > gap) + 1)
        for b in bursts:
            mask[b[0] + 1 : b[-1] + 1] = True
    return mask


def still_start(
    gyr: np.ndarray, sampling_rate_hz: float, threshold_rad_s: float = 0.1, margin_s: float = 0.2
) -> int:
    """Number of leading samples during which the gyroscope(s) read below ``threshold``.

    ``gyr`` is (n, 3) or (k, n, 3); the last ``margin_s`` before motion are left out.
    """
    g = np.linalg.norm(np.asarray(gyr, float), axis=-1)
    if g.ndim == 2:
        g = g.max(axis=0)
    moving = np.flatnonzero(g >= threshold_rad_s)
    first = int(moving[0]) if moving.size else g.size
    return max(0, first - round(margin_s * sampling_rate_hz))


def fuse_imu(
    acc: np.ndarray,
    gyr: np.ndarray,
    sampling_rate_hz: float,
    q0: Rotation,
    gain: float = 0.033,
    gyro_bias: np.ndarray | None = None,
) -> Rotation:
    """Orientation of one IMU (sensor -> global, z up) by ``ahrs``' 6-axis Madgwick filter.

    ``q0`` is the starting orientation; ``gyro_bias`` (rad/s, sensor frame) is removed from
    the rates first. Needs the optional ``ahrs`` package.
    """
    try:
        from ahrs.filters import Madgwick
    except ImportError:
        raise CoreError("fusing raw IMU data needs the 'ahrs' package (pip install ahrs)") from None
    g = np.asarray(gyr, float) - (0.0 if gyro_bias is None else np.asarray(gyro_bias, float))
    filt = Madgwick(
        gyr=g,
        acc=np.asarray(acc, float),
        frequency=float(sampling_rate_hz),
        gain=gain,
        q0=to_wxyz(q0, canonical=False),
    )
    return from_wxyz(filt.Q)


#: constant relabelling of the dfjimu sensor axes into knee-equation body axes:
#: columns = body x, y, z in sensor coordinates (body x := sensor z, body z := sensor y).
_KNEE_FROM_SENSOR = Rotation.from_matrix(
    np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
)


def two_segment_angles(q1: Rotation, q2: Rotation) -> np.ndarray:
    """(n, 3) deg: α about sensor-1 y, β floating, γ about sensor-2 z (module docstring).

    The knee equations (Grood & Suntay) on the two orientations after the constant axis
    relabelling; they depend only on the relative orientation ``q1* ⊗ q2``.
    """
    return np.column_stack(knee_angles(q1 * _KNEE_FROM_SENSOR, q2 * _KNEE_FROM_SENSOR))


@dataclass(frozen=True)
class AgreementTable:
    """IMU vs reference, per angle: RMSE (deg), Lin's CCC and ICC(A,1) with 95 % CIs."""

    angles: tuple[str, ...]
    rmse: np.ndarray
    ccc: np.ndarray
    ccc_ci_low: np.ndarray
    ccc_ci_high: np.ndarray
    icc: np.ndarray
    icc_ci_low: np.ndarray
    icc_ci_high: np.ndarray
    reference_sd: np.ndarray  #: SD of the reference angle (deg): what the CCC is judged on
    n_samples: int


def agreement(
    measured: np.ndarray, reference: np.ndarray, angles: Sequence[str] = ANGLES
) -> AgreementTable:
    """Per-column RMSE, CCC and ICC(A,1) of (n, k) measured against (n, k) reference angles."""
    x = np.asarray(measured, float)
    y = np.asarray(reference, float)
    if x.shape != y.shape or x.ndim != 2 or x.shape[1] != len(angles):
        raise ValueError(
            f"measured and reference must both be (n, {len(angles)}), got {x.shape} and {y.shape}"
        )
    cols = []
    for k in range(x.shape[1]):
        c = _ccc(x[:, k], y[:, k])
        i = _icc(np.column_stack([x[:, k], y[:, k]]))
        cols.append((rmse(x[:, k], y[:, k]), *c, *i, float(np.std(y[:, k]))))
    err, ccc, ccc_low, ccc_high, icc, icc_low, icc_high, ref_sd = map(_frozen, np.array(cols).T)
    return AgreementTable(
        tuple(angles),
        err,
        ccc,
        ccc_low,
        ccc_high,
        icc,
        icc_low,
        icc_high,
        ref_sd,
        n_samples=int(x.shape[0]),
    )


@dataclass(frozen=True)
class DfjimuValidation:
    """Joint angles from two fused IMUs against the optical ones, and their agreement."""

    source: str
    imu_angles: np.ndarray  #: (n, 3) deg
    reference_angles: np.ndarray  #: (n, 3) deg
    used: np.ndarray  #: (n,) bool: samples in the statistics (glitches left out)
    agreement: AgreementTable
    still_samples: int  #: leading still samples used for the gyro bias
    gyro_bias: np.ndarray  #: (2, 3) rad/s removed from the rates
    sensor_error_deg: np.ndarray  #: (2,) RMS angle between fused and optical orientation

    @property
    def n_glitches(self) -> int:
        return int((~self.used).sum())


def _wrap(d: np.ndarray) -> np.ndarray:
    return (d + 180.0) % 360.0 - 180.0


def dfjimu_validation(
    rec: TwoImuRecording, gain: float = 0.033, remove_gyro_bias: bool = True
) -> DfjimuValidation:
    """Fuse both IMUs (:func:`fuse_imu`), compute :func:`two_segment_angles` from IMUs and
    from optics, leave out optical glitches, and compare (:func:`agreement`)."""
    still = still_start(rec.gyr, rec.sampling_rate_hz)
    bias = np.zeros((2, 3))
    if remove_gyro_bias and still >= max(2, int(0.25 * rec.sampling_rate_hz)):
        bias = rec.gyr[:, :still].mean(axis=1)
    fused = [
        fuse_imu(rec.acc[i], rec.gyr[i], rec.sampling_rate_hz, rec.reference[i][0], gain, bias[i])
        for i in range(2)
    ]
    imu = two_segment_angles(*fused)
    ref = two_segment_angles(*rec.reference)
    imu = ref + _wrap(imu - ref)  # same branch of the ±180° angles
    used = ~reference_glitches(rec)
    used.setflags(write=False)
    dist = [np.degrees((fused[i].inv() * rec.reference[i]).magnitude()[used]) for i in range(2)]
    err = np.sqrt(np.mean(np.square(dist), axis=1))
    return DfjimuValidation(
        rec.source,
        _frozen(imu),
        _frozen(ref),
        used,
        agreement(imu[used], ref[used]),
        still,
        _frozen(bias),
        _frozen(err),
    )
