"""Walking trials and their samples."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import and_, select, update
from sqlalchemy.orm import Session as OrmSession

from ...core.conditions import ConditionError, normalise_condition
from .. import limits
from ..errors import InvalidState, InvalidValue
from ..models import Calibration, ClinicSession, SampleChunk, Trial
from ..types import utcnow
from .base import _aware, _positive, _Repo, _text
from .samples import Samples, _ChunkStore


class TrialRepo(_Repo):
    """Walking trials and their samples."""

    def __init__(self, session: OrmSession):
        super().__init__(session)
        self._chunks = _ChunkStore(session, "trial_id")

    def create(
        self,
        session_id: int,
        *,
        sensors: Iterable[str],
        sampling_rate_hz: float,
        calibration_id: int | None = None,
        notes: str | None = None,
        started_at: datetime | None = None,
    ) -> Trial:
        """A trial in state 'recording'. ``sensors`` fixes the set (and stored order) of every
        chunk; ``calibration_id`` (same session) is the calibration it is recorded under."""
        self._require(ClinicSession, "session", session_id)
        names = list(sensors)
        if (
            not names
            or len(set(names)) != len(names)
            or not all(isinstance(s, str) and s for s in names)
        ):
            raise InvalidValue(f"sensors must be distinct non-empty names, got {names!r}")
        if calibration_id is not None:
            cal = self._require(Calibration, "calibration", calibration_id)
            if cal.session_id != session_id:
                raise InvalidValue(f"calibration {calibration_id} belongs to another session")
        row = Trial(
            session_id=session_id,
            calibration_id=calibration_id,
            sensors=names,
            sampling_rate_hz=_positive(sampling_rate_hz, "sampling_rate_hz"),
            state="recording",
            n_samples=0,
            notes=_text(notes, "notes", max_len=limits.NOTES),
            started_at=_aware(started_at, "started_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def get(self, trial_id: int) -> Trial | None:
        return self.session.get(Trial, trial_id)

    def require(self, trial_id: int) -> Trial:
        return self._require(Trial, "trial", trial_id)

    def list_for_session(self, session_id: int) -> list[Trial]:
        """The session's trials, oldest first."""
        return list(
            self.session.scalars(
                select(Trial)
                .where(Trial.session_id == session_id)
                .order_by(Trial.started_at, Trial.id)
            )
        )

    def stop(
        self,
        trial_id: int,
        at: datetime | None = None,
        host_dropped_samples: int | None = None,
        host_lag_max_s: float | None = None,
    ) -> Trial:
        """Mark a recording trial stopped, with what the session saw of the computer."""
        trial = self.require(trial_id)
        if trial.state != "recording":
            raise InvalidState(f"trial {trial_id} is {trial.state}, not recording")
        trial.state = "stopped"
        trial.stopped_at = _aware(at, "at") or utcnow()
        trial.host_dropped_samples = host_dropped_samples
        trial.host_lag_max_s = host_lag_max_s
        self.session.flush()
        return trial

    def set_analysis_problem(self, trial_id: int, problem: str | None) -> Trial:
        """Record why the trial's analysis failed (None: it succeeded)."""
        trial = self.require(trial_id)
        trial.analysis_problem = None if problem is None else str(problem)[:2000]
        self.session.flush()
        return trial

    def set_notes(self, trial_id: int, notes: str | None) -> Trial:
        trial = self.require(trial_id)
        trial.notes = _text(notes, "notes", max_len=limits.NOTES)
        self.session.flush()
        return trial

    def update(self, trial_id: int, **changes: Any) -> Trial:
        """Change ``label``, ``notes``, ``excluded_from_reports`` (bool),
        ``excluded_reason`` (None clears a text) or ``condition`` (checked by
        :func:`~gaitdash.core.conditions.normalise_condition`; None clears it). Taking a walk
        back into reports clears its reason."""
        unknown = set(changes) - {
            "label",
            "notes",
            "excluded_from_reports",
            "excluded_reason",
            "condition",
        }
        if unknown:
            raise TypeError(f"unknown trial field(s): {', '.join(sorted(unknown))}")
        trial = self.require(trial_id)
        for key, value in changes.items():
            if key == "label":
                value = _text(value, "label", max_len=limits.TRIAL_LABEL)
            elif key == "notes":
                value = _text(value, "notes", max_len=limits.NOTES)
            elif key == "excluded_reason":
                value = _text(value, "the reason", max_len=limits.REASON)
            elif key == "condition":
                try:
                    value = normalise_condition(value)
                except ConditionError as exc:
                    raise InvalidValue(str(exc)) from None
            elif not isinstance(value, bool):
                raise InvalidValue(f"excluded_from_reports must be true or false, got {value!r}")
            setattr(trial, key, value)
        if not trial.excluded_from_reports:
            trial.excluded_reason = None
        self.session.flush()
        return trial

    def last_chunk_seq(self, trial_id: int) -> int | None:
        """The sequence number of the trial's newest stored chunk; None before the first."""
        last = self._chunks.last(trial_id)
        return None if last is None else last[0]

    def append_chunk(
        self,
        trial_id: int,
        seq: int,
        time_s: Any,
        quats: Mapping[str, Any],
        gyro: Mapping[str, Any] | None = None,
        acc: Mapping[str, Any] | None = None,
    ) -> SampleChunk:
        """Store one chunk of a recording trial: ``time_s`` (n,) seconds, strictly increasing
        and after the previous chunk; ``quats`` {sensor: (n, 4) scalar-first quaternions} with
        exactly the trial's sensors; ``seq`` greater than the previous chunk's. Values are
        stored as float64, as received (no normalisation). ``gyro`` (rad/s) / ``acc`` (m/s²):
        optional {sensor: (n, 3)} raw signals in the sensor frame, stored as float32 (NaN
        where a sensor has none). Adds n to ``trial.n_samples``."""
        trial = self.require(trial_id)
        if trial.state != "recording":
            raise InvalidState(f"trial {trial_id} is {trial.state}; samples can no longer be added")
        chunk = self._chunks.append(trial_id, seq, time_s, quats, list(trial.sensors), gyro, acc)
        self.session.execute(
            update(Trial)
            .where(Trial.id == trial_id)
            .values(n_samples=Trial.n_samples + chunk.n)
            .execution_options(synchronize_session=False)
        )
        self.session.expire(trial, ["n_samples"])
        return chunk

    def load_samples(self, trial_id: int) -> Samples:
        """All samples of the trial, chunks concatenated in seq order: ``(time_s (N,),
        {sensor: (N, 4)})`` with ``.gyro`` / ``.acc`` (:class:`Samples`); empty arrays for a
        trial without samples."""
        trial = self.require(trial_id)
        return self._chunks.load(trial_id, list(trial.sensors))

    def iter_chunks(self, trial_id: int) -> Iterator[tuple[int, np.ndarray, dict[str, np.ndarray]]]:
        """``(seq, time_s, {sensor: (n, 4)})`` per chunk in seq order, for streaming exports."""
        return self._chunks.iter(trial_id)

    def chunk_count(self, trial_id: int) -> int:
        return self._chunks.count(trial_id)

    def interrupt(self, trial_id: int) -> bool:
        """Mark one trial still 'recording' as 'interrupted' (its session's process ended
        while it recorded); its committed samples stay. False when it was not recording.
        ``stopped_at`` stays empty, as at start-up."""
        result = self.session.execute(
            update(Trial)
            .where(and_(Trial.id == trial_id, Trial.state == "recording"))
            .values(state="interrupted")
            .execution_options(synchronize_session=False)
        )
        return bool(getattr(result, "rowcount", 0))  # a CursorResult: rows changed

    def mark_interrupted_on_startup(self) -> list[int]:
        """Trials still 'recording' (the server stopped while recording) become 'interrupted';
        their committed samples stay. Call once at start-up, before any recording begins.
        Returns the ids of the trials changed. ``stopped_at`` stays empty: when the recording
        really ended is unknown (its last chunk's ``t_end_s`` is the best evidence)."""
        ids = list(self.session.scalars(select(Trial.id).where(Trial.state == "recording")))
        if ids:
            self.session.execute(
                update(Trial)
                .where(and_(Trial.id.in_(ids), Trial.state == "recording"))
                .values(state="interrupted")
            )
        return ids
