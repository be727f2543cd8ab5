"""Persistence for the session engine: each call is one short unit of work (own thread)."""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from sqlalchemy.exc import OperationalError

from .. import __version__
from ..core.analysis import GaitAnalysis, reanalyse_with_choice
from ..core.pooling import cycle_records
from ..core.recording import Recording
from ..core.rotations import to_wxyz
from ..core.swaps import check_map, compose_map, normalise_pairs
from ..errors import GaitdashError
from ..storage.db import unit_of_work
from ..storage.repositories import (
    AnalysisRepo,
    CalibrationRepo,
    Samples,
    SessionRepo,
    TrialRepo,
)
from .audit import By, record
from .errors import AnalysisFailed, InvalidInput
from .stored_analysis import (
    WALK_START,
    analyze_stored,
    combined_recording,
    curves_payload,
    recording_completeness,
    stored_sensor_map,
    walk_session_offset_s,
)

log = logging.getLogger(__name__)

#: samples per stored chunk of an imported recording
IMPORT_CHUNK = 10_000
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


def _rows(rec, rows) -> tuple[dict, dict, dict]:
    """A recording's quaternions, gyroscope and accelerometer at ``rows`` (mask or indices)."""
    return (
        {k: v[rows] for k, v in rec.quaternions.items()},
        {k: v[rows] for k, v in rec.gyro.items() if k in rec.quaternions},
        {k: v[rows] for k, v in rec.acc.items() if k in rec.quaternions},
    )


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
        self.by = By(user_id, username)  #: who the audit entries name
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
                repo.append_chunk(
                    row.id,
                    0,
                    t,
                    frames.quats,
                    getattr(frames, "gyro", None),
                    getattr(frames, "acc", None),
                )
            action = "calibration." + ("rejected" if cal is None else "accepted")
            record(s, action, self.by, None, "session", session_id, {"calibration_id": row.id})
            return row.id

    def import_recording(self, session_id: int, rec, window: tuple[float, float]) -> dict:
        """Store an uploaded recording as a stopped, analysed trial of the session: its
        calibration window (``window``, s from its start) becomes a calibration accepted by
        the importing user, the rest the trial's samples. The analysis runs first, so a
        recording it refuses stores nothing. Returns the trial's id, state, samples and
        calibration id."""
        a, b = window
        t = rec.time_s
        cal_mask = (t >= t[0] + a) & (t <= t[0] + b)
        if not cal_mask.any():
            raise InvalidInput(
                f"the file has no samples in the calibration window {a:g} to {b:g} s "
                f"(it holds {t[-1] - t[0]:.1f} s): check the window"
            )
        rest = t > t[cal_mask][-1]
        if not rest.any():
            raise InvalidInput(
                f"the file holds only the calibration window ({a:g} to {b:g} s) and no trial "
                "samples after it: nothing was stored. Export the recording with its walk."
            )
        # analysed exactly as it will be recomputed from the stored rows (checks first)
        cal_rows, trial_rows = _rows(rec, cal_mask), _rows(rec, rest)
        combined, stored_window = combined_recording(
            Samples(t[cal_mask], *cal_rows), Samples(t[rest], *trial_rows), rec.sensors
        )
        result = analyze_stored(combined, stored_window)
        cal = result.calibration
        with unit_of_work(self.factory) as s:
            SessionRepo(s).require(session_id)
            cals = CalibrationRepo(s)
            c = cals.create(
                session_id,
                window_start_s=float(t[cal_mask][0]),
                window_end_s=float(t[cal_mask][-1]),
                offsets={
                    k: [float(x) for x in to_wxyz(v, canonical=False)]
                    for k, v in cal.offsets.items()
                },
                spread_deg=cal.spread_deg,
                verdict="accepted",
                pelvis_tilt_deg=cal.pelvis_tilt_deg,
            )
            cals.append_chunk(c.id, 0, t[cal_mask], *cal_rows)
            # the importing clinician chose this recording, calibration included
            cals.decide(
                c.id,
                "accepted",
                reason="imported with the recording",
                user_id=self.user_id,
                username=self.username,
            )
            trials = TrialRepo(s)
            trial = trials.create(
                session_id,
                sensors=rec.sensors,
                sampling_rate_hz=rec.sampling_rate_hz,
                calibration_id=c.id,
            )
            idx_all = np.flatnonzero(rest)
            for seq, start in enumerate(range(0, idx_all.size, IMPORT_CHUNK)):
                idx = idx_all[start : start + IMPORT_CHUNK]
                trials.append_chunk(trial.id, seq, t[idx], *_rows(rec, idx))
            trials.stop(trial.id)
            _store_analysis(s, trial.id, _analysis_settings(stored_window, combined), result)
            return {
                "id": trial.id,
                "state": "stopped",
                "n_samples": int(idx_all.size),
                "calibration_id": c.id,
            }

    @retry_when_busy
    def create_trial(
        self, session_id: int, calibration_id: int | None, sensors, sampling_rate_hz: float
    ) -> int:
        """A new trial (state 'recording') at the device's ``sampling_rate_hz`` (samples per
        second, > 0: there is no assumed rate), audited ``trial.start``; returns its id."""
        with unit_of_work(self.factory) as s:
            row = TrialRepo(s).create(
                session_id,
                sensors=sensors,
                sampling_rate_hz=sampling_rate_hz,
                calibration_id=calibration_id,
            )
            record(s, "trial.start", self.by, None, "trial", row.id)
            return row.id

    def append_trial_chunk(self, trial_id: int, seq: int, frames) -> int:
        """Store one chunk (``frames.time_s``, ``frames.quats``, optional ``frames.gyro`` /
        ``frames.acc``); 0 when a chunk with this ``seq`` is already stored (a retry after a
        commit that did succeed), else 1."""
        with unit_of_work(self.factory) as s:
            repo = TrialRepo(s)
            last = repo.last_chunk_seq(trial_id)
            if last is not None and seq <= last:
                return 0
            repo.append_chunk(
                trial_id,
                seq,
                frames.time_s,
                frames.quats,
                getattr(frames, "gyro", None),
                getattr(frames, "acc", None),
            )
            return 1

    def stop_trial(
        self,
        trial_id: int,
        host_dropped_samples: int | None = None,
        host_lag_max_s: float | None = None,
    ) -> None:
        """Mark the trial stopped (idempotent) and audit it, with what the session saw of
        the computer: samples it dropped and how far (s) it fell behind the sensors."""
        with unit_of_work(self.factory) as s:
            trial = TrialRepo(s).require(trial_id)
            if trial.state == "recording":
                TrialRepo(s).stop(
                    trial_id,
                    host_dropped_samples=host_dropped_samples,
                    host_lag_max_s=host_lag_max_s,
                )
                record(s, "trial.stop", self.by, None, "trial", trial_id)

    def interrupt_trial(self, trial_id: int, session_id: int, reason: str) -> dict | None:
        """The session's process ended while ``trial_id`` recorded (killed, crashed, or
        frozen and killed): merge its spill file (chunks the database had
        refused), mark it interrupted, audit ``trial.interrupted`` with ``reason`` and what
        is kept, and mark the session closed. None when the trial was no longer recording
        (the process had stored it). Raises while the database refuses (nothing changed)."""
        from .trial_writer import recover_spilled_trial

        merged = 0
        if self.spill_dir is not None:
            merged = recover_spilled_trial(self, self.spill_dir, trial_id)
        with unit_of_work(self.factory) as s:
            repo = TrialRepo(s)
            trial = repo.require(trial_id)
            if not repo.interrupt(trial_id):
                return None
            s.expire(trial)
            kept_s = trial.n_samples / float(trial.sampling_rate_hz)  # > 0: a column check
            out = {
                "reason": reason,
                "n_samples": int(trial.n_samples),
                "kept_s": round(kept_s, 2),
                "spilled_chunks_merged": merged,
                "session_id": session_id,
            }
            record(s, "trial.interrupted", self.by, None, "trial", trial_id, out)
            SessionRepo(s).update(session_id, state="closed")
            return out

    def analyse_trial(
        self,
        trial_id: int,
        keep: dict[str, list[bool]] | None = None,
        swap: list[list[str]] | None = None,
        reset_swaps: bool = False,
    ) -> dict:
        """(Re)compute a trial's analysis from its stored samples and store it.

        ``keep`` is the clinician's choice of cycles per side: one flag per candidate cycle
        (the order of ``cycle_list`` in the summary); cycles set False are excluded.
        The latest analysis's swap correction (``settings["sensor_map"]``) is kept; ``swap``
        exchanges pairs of sensor labels on top of it, ``reset_swaps`` returns to the
        samples as recorded. A new swap starts the choice of cycles afresh.
        """
        with unit_of_work(self.factory) as s:
            sensors = list(TrialRepo(s).require(trial_id).sensors)
            sensor_map = (
                {} if reset_swaps else stored_sensor_map(AnalysisRepo(s).latest_for_trial(trial_id))
            )
        try:
            if swap:
                sensor_map = compose_map(sensor_map, normalise_pairs(swap, sensors))
            sensor_map = check_map(sensor_map, sensors)
        except ValueError as exc:
            raise InvalidInput(str(exc)) from exc
        try:
            result, window, rec = self._compute(trial_id, sensor_map, keep)
        except InvalidInput:
            raise  # the clinician's request, not the walk, is at fault: nothing to record
        except Exception as exc:
            words = analysis_problem_words(exc)
            if not (isinstance(exc, GaitdashError) and exc.public):
                log.error("analysis of trial %s failed", trial_id, exc_info=True)
            with unit_of_work(self.factory) as s:
                TrialRepo(s).set_analysis_problem(trial_id, words)
            raise AnalysisFailed(words) from exc
        settings = _analysis_settings(window, rec)
        if sensor_map:
            settings["sensor_map"] = dict(sensor_map)
        if keep:
            settings["clinician_choice"] = {k: [bool(x) for x in v] for k, v in keep.items()}
        with unit_of_work(self.factory) as s:
            row = _store_analysis(s, trial_id, settings, result)
            TrialRepo(s).set_analysis_problem(trial_id, None)
            return dict(row.summary)

    def _compute(
        self, trial_id: int, sensor_map: dict[str, str], keep: dict[str, list[bool]] | None
    ) -> tuple[GaitAnalysis, tuple[float, float], Recording]:
        """The trial's analysis from its stored samples, with a swap correction and the
        clinician's choice of cycles (one flag per candidate cycle and side); also the
        calibration window and the recording it was computed from."""
        with unit_of_work(self.factory) as s:
            trial = TrialRepo(s).require(trial_id)
            sensors = list(trial.sensors)
            cal_id = trial.calibration_id
            trial_samples = TrialRepo(s).load_samples(trial_id)
            cal_samples = (
                CalibrationRepo(s).load_samples(cal_id) if cal_id is not None else (np.empty(0), {})
            )
            completeness = recording_completeness(
                trial_samples,
                trial.sampling_rate_hz,
                trial.host_dropped_samples,
                trial.host_lag_max_s,
            )
        rec, window = combined_recording(cal_samples, trial_samples, sensors)
        result = analyze_stored(rec, window, sensor_map)
        if completeness:
            result = replace(result, step_warnings=(*result.step_warnings, completeness))
        for side, flags in (keep or {}).items():
            if side not in result.sides:
                raise InvalidInput(f"this trial has no {side} leg")
            n = result.sides[side].cycles.reason.size
            if len(flags) != n:
                raise InvalidInput(
                    f"{side}: expected {n} choices (one per cycle), got {len(flags)}"
                )
            result = reanalyse_with_choice(result, side, np.asarray(flags, bool))
        return result, window, rec

    def ensure_cycles(self, analysis_id: int) -> bool:
        """Store the per-cycle records of an analysis stored without them (before the
        pooled visit), recomputed from the trial's samples with the analysis's own swap
        correction and choice of cycles. False when it already had them."""
        with unit_of_work(self.factory) as s:
            repo = AnalysisRepo(s)
            row = repo.require(analysis_id)
            if repo.has_cycles(analysis_id):
                return False
            trial_id = row.trial_id
            sensor_map = stored_sensor_map(row)
            choice = (row.settings or {}).get("clinician_choice") or None
        result, _, _ = self._compute(trial_id, sensor_map, choice)
        with unit_of_work(self.factory) as s:
            if AnalysisRepo(s).has_cycles(analysis_id):  # another request was quicker
                return False
            AnalysisRepo(s).add_cycles(analysis_id, cycle_records(result))
        return True


def analysis_problem_words(exc: BaseException) -> str:
    """Why an analysis failed, in words a clinician can act on (the one wording: stored as
    ``trials.analysis_problem`` and shown by the visit): the words of an
    :class:`AnalysisFailed`, the error's own sentence when it has one for users, else that
    it is a fault of the software (samples kept)."""
    if isinstance(exc, AnalysisFailed):
        return exc.words
    if isinstance(exc, GaitdashError) and exc.public:
        return str(exc)
    return (
        f"an internal error of the analysis ({type(exc).__name__}); the samples are kept. "
        "Try 'Analyse again'; if it fails again, report it with the walk's number"
    )


def _analysis_settings(window: tuple[float, float], rec: Recording) -> dict[str, object]:
    """What a stored analysis records of how it was computed: the calibration window (s
    from the first calibration sample), and that time 0 is the walk's first sample, at
    ``walk_start_session_s`` on the session's clock."""
    return {
        "calibration_window_s": list(window),
        "time_origin": WALK_START,
        "walk_start_session_s": round(walk_session_offset_s(rec), 6),
    }


def _store_analysis(s, trial_id: int, settings: dict, result: GaitAnalysis):
    """Store an analysis of a trial with its per-cycle records (one unit of work ``s``)."""
    row = AnalysisRepo(s).create(
        trial_id,
        settings=settings,
        summary=result.summary().to_dict(),
        curves=curves_payload(result),
        software_version=__version__,
    )
    AnalysisRepo(s).add_cycles(row.id, cycle_records(result))
    return row
