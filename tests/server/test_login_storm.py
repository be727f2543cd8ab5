"""Logins never hold SQLite's write lock while argon2 runs: a storm of wrong-password logins
against a real ``gaitdash serve`` does not starve a writer that commits every 100 ms (as the
trial chunk writer does), and unknown user names take as long as known ones."""

import statistics
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from gaitdash.storage import make_engine, session_factory, sqlite_url, unit_of_work
from gaitdash.storage.repositories import AuditRepo
from gaitdash.testing.procs import Server

PASSWORD = "long password"
MAX_WRITER_WAIT_S = 1.0


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    # the rate limiter would stop a storm after 10 tries; this test wants every try hashed
    s = Server(
        tmp_path_factory.mktemp("storm") / "data",
        env={"GAITDASH_LOGIN_ATTEMPTS_PER_MINUTE": "100000"},
    ).start()
    r = httpx.post(s.url + "/api/auth/setup", json={"username": "admin", "password": PASSWORD})
    assert r.status_code == 201, r.text
    yield s
    s.stop()


def _wrong_login(url: str, username: str) -> tuple[int, float]:
    """(status, seconds) of one wrong-password login; status None if it took over 90 s."""
    t0 = time.perf_counter()
    try:
        r = httpx.post(
            url + "/api/auth/token",
            data={"username": username, "password": "not the password"},
            timeout=90,
        )
    except httpx.TimeoutException:
        return None, time.perf_counter() - t0
    return r.status_code, time.perf_counter() - t0


def test_a_login_storm_does_not_starve_the_chunk_writer(server):
    """40 simultaneous wrong-password logins while another connection commits a short write
    every 100 ms with the chunk writer's busy_timeout (5 s): no write fails, none waits 1 s."""
    engine = make_engine(sqlite_url(server.data_dir / "gaitdash.db"))
    factory = session_factory(engine)
    waits: list[float] = []  # seconds to get the write lock (BEGIN IMMEDIATE)
    totals: list[float] = []  # seconds for the whole unit of work
    failures: list[str] = []
    stop = threading.Event()

    def writer():
        while not stop.is_set():
            t0 = time.perf_counter()
            try:
                with unit_of_work(factory) as s:
                    s.connection()  # BEGIN IMMEDIATE: waits for the write lock
                    waits.append(time.perf_counter() - t0)
                    AuditRepo(s).append("test.chunk_writer")
            except Exception as exc:
                failures.append(repr(exc))
            totals.append(time.perf_counter() - t0)
            stop.wait(0.1)

    t = threading.Thread(target=writer)
    t.start()
    try:
        time.sleep(0.3)
        with ThreadPoolExecutor(40) as pool:
            results = list(pool.map(lambda i: _wrong_login(server.url, "admin"), range(40)))
        time.sleep(0.3)
    finally:
        stop.set()
        t.join()
        engine.dispose()
    print(
        f"\nlogin storm: {len(totals)} writes, {len(failures)} failed; write lock wait max "
        f"{max(waits, default=0) * 1000:.0f} ms, median {statistics.median(waits) * 1000:.1f} ms;"
        f" whole write max {max(totals) * 1000:.0f} ms; "
        f"slowest login {max(d for _, d in results):.2f} s"
    )
    assert not failures, failures
    assert max(waits) < MAX_WRITER_WAIT_S, sorted(waits)[-5:]
    assert [code for code, _ in results] == [401] * 40


def test_unknown_user_names_take_as_long_as_known_ones(server):
    """Wrong password for a known user vs an unknown name: medians within a factor 2."""
    _wrong_login(server.url, "admin")  # warm the connection pool
    known, unknown = [], []
    for i in range(9):  # interleaved, so that machine load hits both alike
        known.append(_wrong_login(server.url, "admin")[1])
        unknown.append(_wrong_login(server.url, f"nobody{i}")[1])
    k, u = statistics.median(known), statistics.median(unknown)
    ratio = max(k, u) / min(k, u)
    print(f"\nlogin time: known {k * 1000:.1f} ms, unknown {u * 1000:.1f} ms, ratio {ratio:.2f}")
    assert ratio < 2, (known, unknown)
