"""Deterministic sample chunks for the storage tests (also imported by the child processes)."""

from __future__ import annotations

import numpy as np

SENSORS = [
    "pelvis",
    "right_thigh",
    "right_shank",
    "right_foot",
    "left_thigh",
    "left_shank",
    "left_foot",
]


def make_chunk(seq: int, sensors=SENSORS, n: int = 100, sampling_rate_hz: float = 100.0):
    """Chunk ``seq`` of a recording: one second of samples at ``sampling_rate_hz``, random unit
    quaternions (full float64 mantissas, so an exact round trip means exact storage)."""
    rng = np.random.default_rng(seq)
    t = (seq * n + np.arange(n)) / sampling_rate_hz
    quats = {}
    for s in sensors:
        q = rng.standard_normal((n, 4))
        quats[s] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return t, quats
