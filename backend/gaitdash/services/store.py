"""Persistence for the session engine: each call is one short unit of work (own thread)."""

from __future__ import annotations

import functools
import time
from pathlib import Path

import numpy as np
from sqlalchemy.exc import OperationalError

from .. import __version__
from ..core.analysis import reanalyse_with_choice
from ..core.rotations import to_wxyz
from ..storage.db import unit_of_work
from ..storage.repositories import AnalysisRepo, AuditRepo, CalibrationRepo, TrialRepo
from .analysis import analyze_stored, combined_recording, curves_payload
from .errors import InvalidInput

#: how long a short write (a calibration, a new trial) keeps retrying a busy database
BUSY_RETRY_S = 15.0


def retry_when_busy(fn):
    """Retry a short unit of work while SQLite says "database is locked" (several session
    processes and the API write to one file; a loaded machine can hold the lock past the
    busy timeout), for at most :data:`BUSY_RETRY_S`; other errors go through at once."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        deadline = time.monotonic() + BUSY_RETRY_S
        pause = 0.1
        while True:
            try:
                return fn(*args, **kwargs)
            except OperationalError as exc:
                if "locked" not in str(exc).lower() or time.monotonic() + pause > deadline:
                    raise
            time.sleep(pause)
            pause = min(1.0, 2 * pause)

    return wrapper


class SessionStore:
    """What :class:`~gaitdash.services.acquisition.SessionEngine` needs from the database."""

    def __init__(
        self,
        factory,
        user_id: int | None = None,
        username: str | None = None,
        spill_dir: Path | None = None,
    ):
        self.factory = factory
        self.user_id = user_id
        self.username = username
        #: where a trial's chunks go while the database refuses them (beside the database)
        self.spill_dir = spill_dir

    @retry_when_busy
    def save_calibration(
        self, session_id: int, frames, cal, reason: str | None, spread_deg: dict
    ) -> int:
        t = frames.time_s
        start, end = (float(t[0]), float(t[-1])) if t.size > 1 else (0.0, 1e-3)
        with unit_of_work(self.factory) as s:
            repo = CalibrationRepo(s)
            row = repo.create(
                session_id,
                window_start_s=start,
                window_end_s=end,
                offsets={}
                if cal is None
                else {
                    k: [float(x) for x in to_wxyz(v, canonical=False)]
                    for k, v in cal.offsets.items()
                },
                spread_deg={k: float(v) for k, v in (spread_deg or {}).items()},
                verdict="rejected" if cal is None else "accepted",
                reason=reason,
                pelvis_tilt_deg=None if cal is None else float(cal.pelvis_tilt_deg),
            )
            if t.size:
                repo.append_chunk(row.id, 0, t, frames.quats)
            AuditRepo(s).append(
                "calibration." + ("rejected" if cal is None else "accepted"),
                user_id=self.user_id,
                username=self.username,
                entity="session",
                entity_id=session_id,
                detail={"calibration_id": row.id},
            )
            return row.id

    @retry_when_busy
    def create_trial(self, session_id: int, calibration_id: int | None, sensors, rate_hz) -> int:
        with unit_of_work(self.factory) as s:
            row = TrialRepo(s).create(
                session_id,
                sensors=sensors,
                sample_rate_hz=rate_hz or 100.0,
                calibration_id=calibration_id,
            )
            AuditRepo(s).append(
                "trial.start",
                user_id=self.user_id,
                username=self.username,
                entity="trial",
                entity_id=row.id,
            )
            return row.id

    def append_trial_chunk(self, trial_id: int, seq: int, frames) -> int:
        """Store one chunk (``frames.time_s``, ``frames.quats``); 0 when a chunk with this
        ``seq`` is already stored (a retry after a commit that did succeed), else 1."""
        with unit_of_work(self.factory) as s:
            repo = TrialRepo(s)
            last = repo.last_chunk_seq(trial_id)
            if last is not None and seq <= last:
                return 0
            repo.append_chunk(trial_id, seq, frames.time_s, frames.quats)
            return 1

    def stop_trial(self, trial_id: int) -> None:
        """Mark the trial stopped (idempotent) and audit it."""
        with unit_of_work(self.factory) as s:
            trial = TrialRepo(s).require(trial_id)
            if trial.state == "recording":
                TrialRepo(s).stop(trial_id)
                AuditRepo(s).append(
                    "trial.stop",
                    user_id=self.user_id,
                    username=self.username,
                    entity="trial",
                    entity_id=trial_id,
                )

    def finish_trial(self, trial_id: int) -> None:
        """Stop the trial, then analyse it and store the analysis."""
        self.stop_trial(trial_id)
        self.analyse_trial(trial_id)

    def analyse_trial(self, trial_id: int, keep: dict[str, list[bool]] | None = None) -> dict:
        """(Re)compute a trial's analysis from its stored samples and store it.

        ``keep`` is the clinician's choice of cycles per side: one flag per candidate cycle
        (the order of ``cycle_list`` in the summary); cycles set False are excluded.
        """
        with unit_of_work(self.factory) as s:
            trial = TrialRepo(s).require(trial_id)
            sensors = list(trial.sensors)
            cal_id = trial.calibration_id
            trial_samples = TrialRepo(s).load_samples(trial_id)
            cal_samples = (
                CalibrationRepo(s).load_samples(cal_id) if cal_id is not None else (np.empty(0), {})
            )
        rec, window = combined_recording(cal_samples, trial_samples, sensors)
        result = analyze_stored(rec, window)
        for side, flags in (keep or {}).items():
            if side not in result.sides:
                raise InvalidInput(f"this trial has no {side} leg")
            n = result.sides[side].cycles.reason.size
            if len(flags) != n:
                raise InvalidInput(
                    f"{side}: expected {n} choices (one per cycle), got {len(flags)}"
                )
            result = reanalyse_with_choice(result, side, np.asarray(flags, bool))
        summary = result.summary().to_dict()
        settings: dict[str, object] = {"calibration_window_s": list(window)}
        if keep:
            settings["clinician_choice"] = {k: [bool(x) for x in v] for k, v in keep.items()}
        with unit_of_work(self.factory) as s:
            AnalysisRepo(s).create(
                trial_id,
                settings=settings,
                summary=summary,
                curves=curves_payload(result),
                software_version=__version__,
            )
        return summary
