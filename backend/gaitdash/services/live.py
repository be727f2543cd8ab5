"""Shapes of the live WebSocket messages: the one module that defines them.

Server -> viewer messages are JSON objects with a ``type``:

``angles``  ``{"type": "angles", "t": [s...], "angles": {column: [deg...]}}``
            rows since the previous message (about 50 messages per second)
``status``  ``{"type": "status", "sensors": [{sensor, connected, rate_hz, samples, dropped,
            last_sample_age_s, message}], "dropped_messages": n,
            "storage": null | {problem, kept, buffered_s, since_s, message},
            "strides": null | {available, window_s, message, sides: {right|left: null |
            {n, speed_m_s, stride_length_m, stride_time_s}}}}`` (``strides``: while a trial
            records, the last strides of each foot with gyroscope and accelerometer, a live
            estimate; values null when there are none yet)
``state``   ``{"type": "state", "state": ..., "detail": ..., "trial_id": ...,
            "calibration": {id, accepted, ...} | null, "trial_started_at": iso | null,
            "server_time": iso,
            "sensor_swaps": null | {trial_id, findings, message}}`` (``sensor_swaps``: the swap
            check over the trial's first strides, a warning that blocks nothing)
``decision`` ``{"type": "decision", "calibration_id": n, "decision": {decision, reason,
            decided_by, decided_at, number}}``: the clinician accepted or rejected it
``error``   ``{"type": "error", "detail": ...}``

Viewer -> server: ``{"type": "ping"}`` (answered with ``{"type": "pong"}``); any other type
is refused with an ``error`` message.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

import numpy as np

CLIENT_TYPES = ("ping",)


def _finite_list(v, decimals: int) -> list:
    """Rounded values as a JSON-ready list, NaN and infinities as None (null)."""
    values = v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
    return [round(x, decimals) if math.isfinite(x) else None for x in values]


def angles_message(t, angles: dict) -> dict:
    return {
        "type": "angles",
        "t": _finite_list(t, 4),
        "angles": {k: _finite_list(v, 3) for k, v in angles.items()},
    }


def status_message(
    sensors: list[dict],
    dropped_messages: int = 0,
    storage: dict | None = None,
    strides: dict | None = None,
    host_dropped_s: float = 0.0,
) -> dict:
    """``storage`` is None while samples are stored normally, else the problem in words;
    ``strides`` the last strides while a trial records (None otherwise);
    ``host_dropped_s`` the seconds of samples (every sensor) the server dropped because the
    computer was too busy, since the session started."""
    return {
        "type": "status",
        "sensors": sensors,
        "dropped_messages": dropped_messages,
        "storage": storage,
        "strides": strides,
        "host_dropped_s": round(float(host_dropped_s), 2),
    }


def state_message(
    state: str,
    detail: str = "",
    trial_id: int | None = None,
    calibration: dict | None = None,
    trial_started_at: str | None = None,
    sensor_swaps: dict | None = None,
) -> dict:
    """``trial_started_at``: ISO time the recording trial started (None when not recording);
    ``server_time``: now on the server, so a viewer's timer is right whatever its clock says."""
    return {
        "type": "state",
        "state": state,
        "detail": detail,
        "trial_id": trial_id,
        "calibration": calibration,
        "trial_started_at": trial_started_at,
        "server_time": datetime.now(UTC).isoformat(),
        "sensor_swaps": sensor_swaps,
    }


def decision_message(calibration_id: int, decision: dict) -> dict:
    """The clinician decided on a calibration (every viewer's page follows)."""
    return {"type": "decision", "calibration_id": calibration_id, "decision": decision}


def error_message(detail: str) -> dict:
    return {"type": "error", "detail": detail}


def parse_client_message(data: object) -> dict:
    """Validate a message from a viewer; raises ValueError in plain words."""
    if not isinstance(data, dict) or data.get("type") not in CLIENT_TYPES:
        raise ValueError(f"unknown message; expected one of: {', '.join(CLIENT_TYPES)}")
    return data
