"""What drives the simulated motion over time, each with its first two time derivatives.

The right leg's gait phase (integer at each right heel strike; stride timing), the walking
amplitude (0 standing .. 1 walking, smoothstep ramps at each bout's ends) and the heading
(rad; whole-body turns). Times in seconds.
"""

from __future__ import annotations

import numpy as np

from ...core.errors import AnalysisError


def _smoothstep(x: np.ndarray, order: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 0..1 step of ``x`` clipped to [0, 1] and its first two derivatives in ``x``.

    ``order`` 3: ``3x² - 2x³``; 5: ``6x⁵ - 15x⁴ + 10x³`` (zero second derivative at the ends).
    """
    x = np.clip(x, 0.0, 1.0)
    if order == 3:
        return x * x * (3 - 2 * x), 6 * x * (1 - x), 6 - 12 * x
    return (
        x**3 * (10 - 15 * x + 6 * x * x),
        30 * x * x * (1 - x) ** 2,
        60 * x * (1 - x) * (1 - 2 * x),
    )


def _heading(t: np.ndarray, heading_deg: float, turns) -> np.ndarray:
    """(3, n) heading (rad) and its first two time derivatives (``turns`` of the settings)."""
    out = np.zeros((3, *np.shape(t)))
    out[0] = np.radians(heading_deg)
    for start_s, angle_deg, duration_s in turns:
        if duration_s <= 0:
            raise AnalysisError("a turn's duration must be positive")
        u = (t - start_s) / duration_s
        s, ds, dds = _smoothstep(u)
        inside = (u > 0) & (u < 1)
        a = np.radians(angle_deg)
        out[0] += a * s
        out[1] += np.where(inside, a * ds / duration_s, 0.0)
        out[2] += np.where(inside, a * dds / duration_s**2, 0.0)
    return out


def heading_profile_deg(t: np.ndarray, heading_deg: float, turns) -> np.ndarray:
    """Walking direction over time, deg: ``heading_deg`` plus each turn's smoothstep change
    of ``angle_deg`` from ``start_s`` over ``duration_s`` (``turns`` of the settings)."""
    return np.degrees(_heading(np.asarray(t, float), heading_deg, turns)[0])


def _envelope(t: np.ndarray, bouts, ramp_s: float) -> np.ndarray:
    """(3, n) walking amplitude 0..1 (smoothstep ramps at each bout's ends) and its first two
    time derivatives."""
    out = np.zeros((3, *t.shape))
    for start, end in bouts:
        up = (t - start) / ramp_s
        down = (end - t) / ramp_s
        x = np.clip(np.minimum(up, down), 0, 1)
        dx_dt = np.where(up < down, 1.0, -1.0) / ramp_s  # 1/s, of the ramp variable
        dx_dt = np.where((x > 0) & (x < 1), dx_dt, 0.0)
        s, ds, dds = _smoothstep(x)
        better = s > out[0]
        out[:, better] = np.stack([s, ds * dx_dt, dds * dx_dt * dx_dt])[:, better]
    return out


def _half_steps(t: np.ndarray, dt: float) -> np.ndarray:
    """Every sample time followed by the one half a step later, (2n,)."""
    return np.column_stack([t, t + 0.5 * dt]).ravel()


def _hermite_phase(tau: np.ndarray, m0, m1) -> np.ndarray:
    """(3, n) phase within a stride (0 at its start, 1 at its end) for ``tau`` in [0, 1] of
    it, and its first two derivatives in ``tau``: a cubic with slopes ``m0``, ``m1``."""
    t2, t3 = tau * tau, tau**3
    p = (t3 - 2 * t2 + tau) * m0 + (-2 * t3 + 3 * t2) + (t3 - t2) * m1
    dp = (3 * t2 - 4 * tau + 1) * m0 + (-6 * t2 + 6 * tau) + (3 * t2 - 2 * tau) * m1
    ddp = (6 * tau - 4) * m0 + (-12 * tau + 6) + (6 * tau - 2) * m1
    return np.stack([p, dp, ddp])


def _stride_phase(t: np.ndarray, hs: np.ndarray, durations: np.ndarray, lead_s: float):
    """(3, n) right-leg phase over time and its derivatives: integer at each heel strike
    ``hs`` (strides ``durations``), its rate continuous (cubic Hermite between heel strikes,
    the slope at each the harmonic mean of the two strides' rates), linear before ``hs[0]``
    at the rate of a ``lead_s`` stride next to the first."""
    d = durations
    slope = np.empty(hs.size)
    slope[0] = 2.0 / (lead_s + d[0])
    slope[1:-1] = 2.0 / (d[:-1] + d[1:])
    slope[-1] = 1.0 / d[-1]
    k = np.clip(np.searchsorted(hs, t, side="right") - 1, 0, d.size - 1)
    tau = (t - hs[k]) / d[k]
    p = _hermite_phase(tau, slope[k] * d[k], slope[k + 1] * d[k])
    out = np.stack([k + p[0], p[1] / d[k], p[2] / d[k] ** 2])
    early = t < hs[0]
    out[0, early] = (t[early] - hs[0]) * slope[0]
    out[1, early], out[2, early] = slope[0], 0.0
    return out
