"""Helpers for device tests: a thread-safe sink for callbacks, waiting with a deadline."""

import threading
import time

import numpy as np


class Sink:
    """Collects on_samples / on_status calls from device threads."""

    def __init__(self):
        self.lock = threading.Lock()
        self.batches = []
        self.statuses = []  # (host time, SensorStatus)

    def on_samples(self, batch):
        with self.lock:
            self.batches.append(batch)

    def on_status(self, status):
        with self.lock:
            self.statuses.append((time.monotonic(), status))

    def of(self, sensor):
        with self.lock:
            return [b for b in self.batches if b.sensor == sensor]

    def count(self, sensor=None):
        with self.lock:
            return sum(len(b) for b in self.batches if sensor is None or b.sensor == sensor)

    def times(self, sensor):
        bs = self.of(sensor)
        return np.concatenate([b.time_s for b in bs]) if bs else np.empty(0)

    def last_status(self, sensor):
        with self.lock:
            for _, st in reversed(self.statuses):
                if st.sensor == sensor:
                    return st
        return None

    def wait_status(self, sensor, connected, timeout_s, since=0.0):
        """Host time of the first status of ``sensor`` with ``connected`` after ``since``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                for t, st in self.statuses:
                    if t >= since and st.sensor == sensor and st.connected == connected:
                        return t
            time.sleep(0.01)
        return None


def wait_for(predicate, timeout_s, step_s=0.01):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()
