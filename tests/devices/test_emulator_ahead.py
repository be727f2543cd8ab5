"""The emulator's samples computed ahead (``devices.emulators._Ahead``): the writer gets
exactly the stream's samples, in order, also when it asks for more than is kept ahead (a
writer that fell behind on a busy machine asks for many samples at once)."""

import threading

import numpy as np
from gaitdash.devices.emulators import _Ahead
from gaitdash.lab.simulate import GaitStream


def test_samples_ahead_equal_the_stream_and_a_large_request_is_served():
    stop = threading.Event()
    ahead = _Ahead(GaitStream(100.0, seed=3), stop, ahead_n=10)
    ahead.start()
    got = []
    try:
        for n in (1, 3, 10, 57, 2, 200):  # 57 and 200 exceed what is kept ahead
            result = {}
            t = threading.Thread(target=lambda n=n, r=result: r.setdefault("c", ahead.take(n)))
            t.start()
            t.join(timeout=20)
            assert not t.is_alive(), f"take({n}) never returned"
            chunk = result["c"]
            assert chunk.time_s.size == n
            got.append(chunk)
    finally:
        stop.set()
        ahead.join()
    want = GaitStream(100.0, seed=3).next_imu(sum(c.time_s.size for c in got))
    t_all = np.concatenate([c.time_s for c in got])
    np.testing.assert_array_equal(t_all, want.time_s)
    q_all = np.concatenate([c.quaternions["right_foot"] for c in got])
    np.testing.assert_allclose(q_all, want.quaternions["right_foot"])
