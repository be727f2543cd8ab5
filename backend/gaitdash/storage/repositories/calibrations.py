"""Calibrations and their samples."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session as OrmSession

from .. import limits
from ..errors import InvalidState, InvalidValue
from ..models import (
    CALIBRATION_DECISIONS,
    CALIBRATION_VERDICTS,
    Calibration,
    ClinicSession,
    SampleChunk,
)
from ..types import utcnow
from .base import _aware, _choice, _json, _Repo, _text
from .samples import Samples, _ChunkStore


class CalibrationRepo(_Repo):
    """Calibrations and their raw samples (same chunk API as trials)."""

    def __init__(self, session: OrmSession):
        super().__init__(session)
        self._chunks = _ChunkStore(session, "calibration_id")

    def create(
        self,
        session_id: int,
        *,
        window_start_s: float,
        window_end_s: float,
        offsets: Mapping[str, Any],
        spread_deg: Mapping[str, Any],
        verdict: str,
        reason: str | None = None,
        pelvis_tilt_deg: float | None = None,
        created_at: datetime | None = None,
    ) -> Calibration:
        """``offsets``: sensor -> scalar-first quaternion [w, x, y, z] (empty when rejected);
        ``spread_deg``: sensor -> degrees; ``verdict``: 'accepted' or 'rejected'."""
        self._require(ClinicSession, "session", session_id)
        start, end = float(window_start_s), float(window_end_s)
        if not (np.isfinite(start) and np.isfinite(end) and end > start):
            raise InvalidValue(f"calibration window [{start}, {end}] s is not a valid interval")
        offs = _json(dict(offsets), "offsets")
        for sensor, quat in offs.items():
            if not (
                isinstance(quat, list)
                and len(quat) == 4
                and all(isinstance(x, (int, float)) for x in quat)
            ):
                raise InvalidValue(
                    f"offset of {sensor} must be 4 numbers [w, x, y, z], got {quat!r}"
                )
        row = Calibration(
            session_id=session_id,
            window_start_s=start,
            window_end_s=end,
            offsets=offs,
            spread_deg=_json(dict(spread_deg), "spread_deg"),
            pelvis_tilt_deg=None if pelvis_tilt_deg is None else float(pelvis_tilt_deg),
            verdict=_choice(verdict, CALIBRATION_VERDICTS, "verdict", nullable=False),
            reason=_text(reason, "reason", max_len=limits.REASON),
            created_at=_aware(created_at, "created_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def decide(
        self,
        calibration_id: int,
        decision: str,
        *,
        reason: str | None,
        user_id: int | None,
        username: str | None,
        at: datetime | None = None,
    ) -> Calibration:
        """Record the clinician's decision ('accepted' or 'rejected'), once. The core's
        rejection is final: accepting a calibration it rejected raises ``InvalidState``."""
        row = self.require(calibration_id)
        decision = _choice(decision, CALIBRATION_DECISIONS, "decision", nullable=False)
        if row.decision is not None:
            raise InvalidState(
                f"this calibration was already {row.decision}"
                + (f" by {row.decided_by}" if row.decided_by else "")
            )
        if decision == "accepted" and row.verdict != "accepted":
            raise InvalidState(
                "the check refused this calibration"
                + (f" ({row.reason})" if row.reason else "")
                + ": it cannot be accepted; calibrate again"
            )
        row.decision = decision
        row.decision_reason = _text(reason, "reason", max_len=2000)
        row.decided_by_id = user_id
        row.decided_by = username
        row.decided_at = _aware(at, "decided_at") or utcnow()
        self.session.flush()
        return row

    def get(self, calibration_id: int) -> Calibration | None:
        return self.session.get(Calibration, calibration_id)

    def require(self, calibration_id: int) -> Calibration:
        return self._require(Calibration, "calibration", calibration_id)

    def list_for_session(self, session_id: int) -> list[Calibration]:
        """The session's calibrations, oldest first."""
        return list(
            self.session.scalars(
                select(Calibration)
                .where(Calibration.session_id == session_id)
                .order_by(Calibration.created_at, Calibration.id)
            )
        )

    def latest_for_session(
        self, session_id: int, *, accepted_only: bool = True
    ) -> Calibration | None:
        stmt = select(Calibration).where(Calibration.session_id == session_id)
        if accepted_only:
            stmt = stmt.where(Calibration.verdict == "accepted")
        return self.session.scalars(
            stmt.order_by(Calibration.created_at.desc(), Calibration.id.desc()).limit(1)
        ).first()

    def append_chunk(
        self,
        calibration_id: int,
        seq: int,
        time_s: Any,
        quats: Mapping[str, Any],
        gyro: Mapping[str, Any] | None = None,
        acc: Mapping[str, Any] | None = None,
    ) -> SampleChunk:
        """Store samples of the calibration window; the first chunk fixes the sensor set.
        ``gyro`` / ``acc``: optional raw signals as for :meth:`TrialRepo.append_chunk`."""
        self.require(calibration_id)
        return self._chunks.append(calibration_id, seq, time_s, quats, None, gyro, acc)

    def load_samples(self, calibration_id: int) -> Samples:
        self.require(calibration_id)
        return self._chunks.load(calibration_id, None)

    def iter_chunks(
        self, calibration_id: int
    ) -> Iterator[tuple[int, np.ndarray, dict[str, np.ndarray]]]:
        return self._chunks.iter(calibration_id)

    def chunk_count(self, calibration_id: int) -> int:
        return self._chunks.count(calibration_id)
