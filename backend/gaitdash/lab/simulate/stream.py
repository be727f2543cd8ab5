"""The simulator in real time: :class:`GaitStream`, chunk by chunk, and its chunks.

The engine of the live ``simulator`` device: the same forward kinematics as
:func:`~gaitdash.lab.simulate.simulate_walk`, its state carried from chunk to chunk.
:class:`ImuChunk` holds one chunk; :func:`slice_chunk`, :func:`take_samples` and
:func:`join_chunks` cut and join them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.errors import AnalysisError
from ...core.rotations import axis_angle, to_wxyz
from ...core.segments import PELVIS, SIDES, angle_columns, leg_sensors
from .body import body_dimensions
from .drive import _half_steps, _heading, _hermite_phase, _smoothstep
from .imu import _Imu, _imu
from .motion import _Support
from .patterns import gait_pattern
from .sensors import _add_imu_noise, _draw_biases, _mountings
from .truth import kinematic_stride_length_m


def slice_chunk(c: ImuChunk, a: int, b: int) -> ImuChunk:
    """Samples ``a:b`` of an :class:`ImuChunk`."""
    return ImuChunk(
        c.time_s[a:b],
        *({k: v[a:b] for k, v in d.items()} for d in (c.quaternions, c.angles, c.gyro, c.acc)),
    )


def take_samples(buffer, n: int) -> ImuChunk:
    """Remove the first ``n`` (> 0) samples from ``buffer`` (a list or deque of consecutive
    :class:`ImuChunk`, holding at least ``n``) and return them as one chunk."""
    parts, taken = [], 0
    while taken < n:
        head = buffer[0]
        k = min(n - taken, head.time_s.size)
        parts.append(slice_chunk(head, 0, k))
        if k == head.time_s.size:
            del buffer[0]
        else:
            buffer[0] = slice_chunk(head, k, head.time_s.size)
        taken += k
    return join_chunks(parts)


def join_chunks(parts: list[ImuChunk]) -> ImuChunk:
    """Consecutive :class:`ImuChunk` parts as one."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def join(name: str) -> dict[str, np.ndarray]:
        return {
            k: np.concatenate([getattr(p, name)[k] for p in parts]) for k in getattr(first, name)
        }

    return ImuChunk(
        np.concatenate([p.time_s for p in parts]),
        join("quaternions"),
        join("angles"),
        join("gyro"),
        join("acc"),
    )


@dataclass(frozen=True)
class ImuChunk:
    """One chunk of :meth:`GaitStream.next_imu`: every sensor's samples, dicts by sensor.

    ``time_s`` (n,) s from the stream's start; ``quaternions`` (n, 4) scalar-first sensor
    -> global; ``angles`` true joint angles, deg; ``gyro`` (n, 3) rad/s, angular velocity in
    the sensor frame; ``acc`` (n, 3) m/s², specific force in the sensor frame (+9.81 along
    the sensor's global-up direction at rest).
    """

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]
    angles: dict[str, np.ndarray]
    gyro: dict[str, np.ndarray]
    acc: dict[str, np.ndarray]


class GaitStream:
    """The simulator in real time: standing or walking, produced chunk by chunk.

    The engine of the live ``simulator`` device, at ``sampling_rate_hz`` samples per second
    (10 to 2000; the caller states it, e.g. the device's option). Set :attr:`walking` to
    start or stop walking (the amplitude ramps over ``ramp_s``); :meth:`next_imu` returns
    the following ``n`` samples with gyroscope and accelerometer, :meth:`next` without.
    Times in seconds from the stream's start; angles in degrees. The same forward kinematics as
    :func:`simulate_walk`; its state (stride timing, where the feet are planted) carries
    over from chunk to chunk, so the output does not depend on how it is cut into chunks.
    """

    def __init__(
        self,
        sampling_rate_hz: float,
        preset: str = "normal",
        stride_time_s: float | None = None,
        stride_time_cv: float = 0.02,
        noise_deg: float = 0.2,
        heading_drift_deg_per_min: float = 0.0,
        mountings: str = "random",
        seed: int | None = None,
        sides=SIDES,
        ramp_s: float = 1.5,
        height_m: float = 1.75,
        walking_speed_m_s: float | None = None,
        gyro_noise_rad_s: float = 0.0,
        gyro_bias_rad_s: float = 0.0,
        acc_noise_m_s2: float = 0.0,
        acc_bias_m_s2: float = 0.0,
    ):
        if not 10 <= sampling_rate_hz <= 2000:
            raise AnalysisError("sampling rate must be between 10 and 2000 Hz")
        self.sampling_rate_hz = float(sampling_rate_hz)
        self.pattern = gait_pattern(preset)
        self._coef = self.pattern.coefficients()
        self.dimensions = body_dimensions(height_m)
        self.stride_time_s = stride_time_s or self.pattern.stride_time_s
        if walking_speed_m_s is not None:
            if not 0.1 <= walking_speed_m_s <= 3.0:
                raise AnalysisError("walking speed must be between 0.1 and 3 m/s")
            self.stride_time_s = kinematic_stride_length_m(preset, height_m) / walking_speed_m_s
        self.stride_time_cv = stride_time_cv
        self.noise_deg = noise_deg
        self.sides = tuple(sides)
        self.ramp_s = ramp_s
        self._rng = np.random.default_rng(seed)
        self.mountings = _mountings(mountings, self._rng)
        sensors = [PELVIS] + [s for side in self.sides for s in leg_sensors(side)]
        self._drift = {
            s: self._rng.uniform(-1, 1) * np.radians(heading_drift_deg_per_min) / 60.0
            for s in sensors
        }
        self._imu_noise = (gyro_noise_rad_s, acc_noise_m_s2)
        self._gyro_bias = _draw_biases(self._rng, sensors, gyro_bias_rad_s)
        self._acc_bias = _draw_biases(self._rng, sensors, acc_bias_m_s2)
        self.walking = False
        self._k = 0  # next sample index to compute
        self._delivered = 0  # samples handed out
        #: computed ahead in blocks of this length, s: a block costs about the same for 5
        #: samples as for 20 (scipy's per-call overhead), so 0.2 s blocks take a live
        #: simulator session from about 12 % to 4 % of a core; walking starts or stops
        #: within one block
        self.block_s = 0.2
        self._block_n = max(1, round(self.block_s * self.sampling_rate_hz))
        self._buffer: list[ImuChunk] = []
        self._buffered = 0
        # stride timing: the current stride starts at _t0 (phase _index), lasts _d; _d_next
        # is drawn ahead so that the phase rate is continuous at the heel strike between
        self._t0, self._index = 0.0, 0
        self._d = self._draw_stride()
        self._d_next = self._draw_stride()
        self._slope0 = 1.0 / self._d
        self._amp_lin = 0.0  # linear ramp state, 0..1
        self._support = _Support()
        self.height_m = height_m
        #: sensor -> the segment it sits on, when not its own (see :meth:`set_walk`)
        self.placement: dict[str, str] = {}
        #: whole-body turns so far and the one coming: (start_s, angle_deg, duration_s)
        self.turns: list[tuple[float, float, float]] = []
        #: turn at the end of every ``TURN_STRAIGHT_S`` of walking (a walkway's ends)
        self.turn_while_walking = False
        self._walk_from_s: float | None = None  # when the current walk started
        self._pending: dict | None = None  # the next walk's settings, see set_walk

    #: a walkway: this long straight, then a 180° turn over TURN_DURATION_S (alternating
    #: left and right, so the heading stays within half a circle)
    TURN_STRAIGHT_S = 5.0
    TURN_DURATION_S = 2.0

    def set_walk(
        self,
        preset: str | None = None,
        walking_speed_m_s: float | None = None,
        stride_time_s: float | None = None,
        turns: bool = False,
        placement: dict[str, str] | None = None,
    ) -> None:
        """The next walk's gait: ``preset``, speed (or stride time; neither: the preset's),
        ``turns`` (180° at the end of every :data:`TURN_STRAIGHT_S` of walking), and
        ``placement`` (sensor -> the segment it sits on: a swapped pair).

        Applied once the walker stands still (at once when standing; a walk still ramping
        down first comes to rest, then the new one ramps up): a gait never changes in mid
        stride, and a swap is in place for the whole walk."""
        preset = preset or self.pattern.name
        gait_pattern(preset)  # AnalysisError in words for an unknown preset
        if walking_speed_m_s is not None and not 0.1 <= walking_speed_m_s <= 3.0:
            raise AnalysisError("walking speed must be between 0.1 and 3 m/s")
        self._pending = {
            "preset": preset,
            "walking_speed_m_s": walking_speed_m_s,
            "stride_time_s": stride_time_s,
            "turns": bool(turns),
            "placement": dict(placement or {}),
        }

    def _apply_pending(self) -> None:
        p, self._pending = self._pending, None
        assert p is not None
        if p["preset"] != self.pattern.name:
            self.pattern = gait_pattern(p["preset"])
            self._coef = self.pattern.coefficients()
        if p["walking_speed_m_s"] is not None:
            length = kinematic_stride_length_m(p["preset"], self.height_m)
            self.stride_time_s = length / p["walking_speed_m_s"]
        else:
            self.stride_time_s = p["stride_time_s"] or self.pattern.stride_time_s
        # the strides from the next heel strike on take the new timing
        self._d_next = self._draw_stride()
        self.turn_while_walking = p["turns"]
        self.placement = p["placement"]

    def _schedule_turns(self, t: np.ndarray) -> None:
        """Add the turns that start within the samples ``t`` of a walk with turns."""
        if not self.walking or self._pending is not None:
            self._walk_from_s = None
            return
        if self._walk_from_s is None:
            self._walk_from_s = float(t[0])
        if not self.turn_while_walking:
            return
        while True:
            last_end = max(
                [self._walk_from_s] + [a + d for a, _, d in self.turns if a >= self._walk_from_s]
            )
            start = last_end + self.TURN_STRAIGHT_S
            if start > t[-1]:
                return
            n = sum(1 for a, _, _ in self.turns if a >= self._walk_from_s)
            self.turns.append((start, 180.0 if n % 2 == 0 else -180.0, self.TURN_DURATION_S))

    def _draw_stride(self) -> float:
        d = self.stride_time_s * (1 + self.stride_time_cv * self._rng.standard_normal())
        return float(np.clip(d, 0.5 * self.stride_time_s, 1.5 * self.stride_time_s))

    @property
    def time_s(self) -> float:
        """Time of the next sample."""
        return self._delivered / self.sampling_rate_hz

    def _phase(self, t: np.ndarray) -> np.ndarray:
        """(3, n) right phase and its derivatives at times ``t``; strides drawn as they come."""
        out = np.empty((3, t.size))
        i = 0
        while i < t.size:  # a loop over strides within the chunk, not over samples
            end = self._t0 + self._d
            j = i + int(np.searchsorted(t[i:], end, side="left"))
            if j > i:
                slope1 = 2.0 / (self._d + self._d_next)
                tau = (t[i:j] - self._t0) / self._d
                p = _hermite_phase(tau, self._slope0 * self._d, slope1 * self._d)
                out[:, i:j] = np.stack([self._index + p[0], p[1] / self._d, p[2] / self._d**2])
            if j < t.size:  # the next heel strike is inside the chunk
                self._slope0 = 2.0 / (self._d + self._d_next)
                self._t0, self._index = end, self._index + 1
                self._d, self._d_next = self._d_next, self._draw_stride()
            i = j
        return out

    def _envelope(self, n: int, dt: float) -> np.ndarray:
        """(3, 2n) walking amplitude and its time derivatives at the samples and half a step
        after each: a linear ramp towards the target (smoothstep-shaped), continued from
        the last chunk."""
        target = 1.0 if self.walking and self._pending is None else 0.0
        step = dt / self.ramp_s * (1 if target > self._amp_lin else -1)
        lin = np.clip(self._amp_lin + step * (1 + 0.5 * np.arange(2 * n)), 0, 1)
        lin = np.minimum(lin, target) if target > self._amp_lin else np.maximum(lin, target)
        self._amp_lin = float(lin[-2]) if n else self._amp_lin
        dlin_dt = np.where((lin > 0) & (lin < 1), step / dt, 0.0)  # 1/s, of the linear ramp
        s, ds, dds = _smoothstep(lin)
        return np.stack([s, ds * dlin_dt, dds * dlin_dt * dlin_dt])

    def _step(self, n: int) -> tuple[np.ndarray, _Imu]:
        dt = 1.0 / self.sampling_rate_hz
        t = (self._k + np.arange(n)) * dt
        if self._pending is not None and self._amp_lin == 0.0:
            self._apply_pending()
        self._schedule_turns(t)
        env = self._envelope(n, dt)
        half = _half_steps(t, dt)
        heading = _heading(half, 0.0, self.turns) if self.turns else np.zeros((3, 2 * n))
        drive = np.stack([self._phase(half), env, heading])
        imu = _imu(
            self._support,
            self.pattern,
            self._coef,
            self.dimensions,
            drive,
            dt,
            self.mountings,
            self.sides,
            self.placement,
        )
        self._k += n
        return t, imu

    def _orientations(self, t: np.ndarray, imu: _Imu) -> dict[str, np.ndarray]:
        quats = {}
        for sensor, r in imu.orientation.items():
            if self.noise_deg > 0:
                r = r * Rotation.from_rotvec(
                    self._rng.normal(0, np.radians(self.noise_deg), (t.size, 3))
                )
            if self._drift[sensor]:
                r = axis_angle([0, 0, 1], self._drift[sensor] * t) * r
            quats[sensor] = to_wxyz(r)
        return quats

    def _block(self) -> ImuChunk:
        t, imu = self._step(self._block_n)
        quats = self._orientations(t, imu)
        gyro = _add_imu_noise(self._rng, imu.gyro, self._imu_noise[0], self._gyro_bias)
        acc = _add_imu_noise(self._rng, imu.acc, self._imu_noise[1], self._acc_bias)
        return ImuChunk(t, quats, imu.angles, gyro, acc)

    def next_imu(self, n: int) -> ImuChunk:
        """The next ``n`` samples with gyroscope and accelerometer (:class:`ImuChunk`).

        Computed in blocks of :attr:`block_s` and served from them (a call costs about
        the same for 1 sample as for 10), so a change of :attr:`walking` takes effect
        within one block; the samples do not depend on how they are asked for.
        """
        n = max(int(n), 0)
        while self._buffered < n:
            self._buffer.append(self._block())
            self._buffered += self._block_n
        self._buffered -= n
        self._delivered += n
        if n == 0:
            return slice_chunk(self._block_template(), 0, 0)
        return take_samples(self._buffer, n)

    def _block_template(self) -> ImuChunk:
        sensors = [PELVIS] + [s for side in self.sides for s in leg_sensors(side)]
        cols = [c for side in self.sides for c in angle_columns(side)]
        e3, e4 = ({s: np.empty((0, k)) for s in sensors} for k in (3, 4))
        return ImuChunk(np.empty(0), e4, {c: np.empty(0) for c in cols}, e3, dict(e3))

    def next(self, n: int) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The next ``n`` samples: ``(time_s, quaternions, true_angles)``."""
        c = self.next_imu(n)
        return c.time_s, c.quaternions, c.angles
