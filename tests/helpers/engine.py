"""Set-up shared by the tests that drive a :class:`SessionEngine` directly: a migrated
SQLite database with one user, patient and session; a calibration; a simulator's engine,
started and calibrated; a spy on what the engine publishes to its viewers."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from gaitdash.devices.registry import create_device
from gaitdash.services.acquisition import SessionEngine
from gaitdash.services.store import SessionStore
from gaitdash.storage import migrate
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import PatientRepo, SessionRepo, UserRepo

from tests.helpers.asynchelp import wait_until


class EngineDb(NamedTuple):
    factory: Callable
    user_id: int
    session_id: int


def engine_db(path: Path, patient: str = "Walker", device: str = "simulator") -> EngineDb:
    """A database at ``path`` (a file), migrated, with the user "physio", one patient and one
    open session on ``device``."""
    url = f"sqlite:///{path}"
    migrate.upgrade(url)
    factory = session_factory(make_engine(url))
    with unit_of_work(factory) as s:
        uid = UserRepo(s).create("physio", "x" * 20).id
        pid = PatientRepo(s).create(patient).id
        sid = SessionRepo(s).create(pid, uid, device).id
    return EngineDb(factory, uid, sid)


async def calibrate(eng, timeout_s: float = 15.0) -> None:
    """Run the standing calibration and insist that it passed."""
    eng.begin_calibration()
    assert await wait_until(lambda: eng.state in ("calibrated", "calibration_failed"), timeout_s)
    assert eng.state == "calibrated", eng.detail


async def calibrated_engine(factory, uid: int, sid: int, spill_dir: Path, sampling_rate_hz: float):
    """A simulator's (seed 3, ``sampling_rate_hz``) engine for session ``sid`` of user ``uid``
    on the running loop, storing through ``factory`` (spilling to ``spill_dir``), started
    and calibrated."""
    device = create_device("simulator", sampling_rate_hz=sampling_rate_hz, seed=3)
    store = SessionStore(factory, uid, "physio", spill_dir=spill_dir)
    eng = SessionEngine(sid, device, store, asyncio.get_running_loop())
    await eng.start()
    await calibrate(eng)
    return eng


def spy(eng, keep: Callable[[dict], bool]) -> list[dict]:
    """Every message the engine publishes for which ``keep`` is true, in order (they are
    still published)."""
    seen: list[dict] = []
    publish = eng.hub.publish

    def tap(message: dict) -> None:
        if keep(message):
            seen.append(message)
        publish(message)

    eng.hub.publish = tap
    return seen
