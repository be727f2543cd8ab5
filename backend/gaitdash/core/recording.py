"""The in-memory recording: times and per-sensor orientations (the CSV contract's content)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .errors import RecordingError
from .rotations import bad_quaternion_rows
from .segments import PELVIS, SENSORS

#: a pause longer than this (s) is a gap: no calibration window or gait cycle may span it.
GAP_S = 0.5


@dataclass(frozen=True)
class Recording:
    """A recording of orientation sensors.

    ``time_s`` is (n,) seconds, strictly increasing. ``quaternions`` maps a sensor name of
    :data:`~gaitdash.core.segments.SENSORS` to an (n, 4) scalar-first sensor-to-global array.
    ``extra`` keeps any other numeric columns, ``metadata`` the ``# key: value`` comments;
    ``gyro`` (rad/s) and ``acc`` (m/s²) the optional ``{sensor}_gx..gz`` / ``_ax..az`` columns.
    A sensor may have raw signals without orientation (e.g. a feet-only gyro recording).
    """

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)
    #: optional raw signals per sensor, (n, 3) in the sensor frame: rad/s and m/s²
    gyro: dict[str, np.ndarray] = field(default_factory=dict)
    acc: dict[str, np.ndarray] = field(default_factory=dict)
    #: set by :meth:`validated`: checked and unit-normalised, so analysis need not redo it
    checked: bool = field(default=False, repr=False, compare=False)

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def sensors(self) -> list[str]:
        """Sensors with orientation, in the canonical order."""
        return [s for s in SENSORS if s in self.quaternions]

    @property
    def all_sensors(self) -> list[str]:
        """Sensors with orientation or raw signals, in the canonical order."""
        return [s for s in SENSORS if s in self.quaternions or s in self.gyro or s in self.acc]

    @property
    def sampling_rate_hz(self) -> float:
        """Nominal rate from the median sample interval (gaps do not bias it)."""
        if self.n_samples < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.time_s)))

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if self.n_samples else 0.0

    def gaps(self) -> np.ndarray:
        """(k, 2) array of [start, end] times of pauses longer than :data:`GAP_S`."""
        t = self.time_s
        i = np.flatnonzero(np.diff(t) > GAP_S)
        return np.column_stack([t[i], t[i + 1]]) if i.size else np.empty((0, 2))

    def validate(
        self, row_offset: int = 1, row_label: str = "row", require_pelvis: bool = True
    ) -> None:
        """Raise :class:`RecordingError` naming the first bad row or sensor.

        ``row_offset`` converts a sample index to the row number the user sees, and
        ``row_label`` names it (e.g. ``"line"`` with the line number in a file).
        """
        t = np.asarray(self.time_s, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise RecordingError("the recording holds no samples")
        if require_pelvis and PELVIS not in self.quaternions:
            raise RecordingError(
                "the pelvis sensor is missing (columns pelvis_qw, pelvis_qx, pelvis_qy, pelvis_qz)"
            )
        bad_t = np.flatnonzero(~np.isfinite(t))
        if bad_t.size:
            raise RecordingError(f"{row_label} {bad_t[0] + row_offset}: time is not a number")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            k = back[0] + 1
            raise RecordingError(
                f"{row_label} {k + row_offset}: time {t[k]:.6f} s does not increase "
                f"(the {row_label} before has {t[k - 1]:.6f} s)"
            )
        for name, q in self.quaternions.items():
            if name not in SENSORS:
                raise RecordingError(
                    f"unknown sensor '{name}'; expected one of {', '.join(SENSORS)}"
                )
            if q.shape != (t.size, 4):
                raise RecordingError(f"sensor {name}: expected {t.size} x 4 values, got {q.shape}")
            bad = bad_quaternion_rows(q)
            if bad.size:
                k = bad[0]
                what = (
                    "is not a number"
                    if not np.isfinite(q[k]).all()
                    else (
                        "is zero"
                        if not np.any(q[k])
                        else f"has norm {np.linalg.norm(q[k]):.3f}, not 1"
                    )
                )
                raise RecordingError(f"{row_label} {k + row_offset}: the {name} quaternion {what}")
        for kind, signals, unit in (
            ("gyroscope", self.gyro, "rad/s"),
            ("accelerometer", self.acc, "m/s²"),
        ):
            for name, v in signals.items():
                if name not in SENSORS:
                    raise RecordingError(f"unknown sensor '{name}' in the {kind} columns")
                if v.shape != (t.size, 3):
                    raise RecordingError(
                        f"sensor {name}: expected {t.size} x 3 {kind} values ({unit})"
                    )
                bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
                if bad.size:
                    raise RecordingError(
                        f"{row_label} {bad[0] + row_offset}: "
                        f"the {name} {kind} value is not a number"
                    )

    def normalised(self) -> Recording:
        """A copy with every quaternion scaled to unit norm (small deviations only)."""
        qs = {
            k: v / np.sqrt(np.einsum("ij,ij->i", v, v))[:, None]
            for k, v in self.quaternions.items()
        }
        return replace(self, quaternions=qs)

    def validated(
        self, row_offset: int = 1, row_label: str = "row", require_pelvis: bool = True
    ) -> Recording:
        """:meth:`validate`, then a unit-normalised copy marked as checked (gyro/acc kept)."""
        if self.checked:
            return self
        self.validate(row_offset, row_label, require_pelvis)
        return replace(self.normalised(), checked=True)
