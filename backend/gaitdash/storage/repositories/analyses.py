"""Stored analyses of trials and their candidate cycles."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import select

from .. import limits
from ..arrays import from_blob, to_blob
from ..errors import InvalidValue
from ..models import Analysis, AnalysisCycle, Trial
from ..types import utcnow
from .base import _aware, _choice, _json, _Repo, _text


class AnalysisRepo(_Repo):
    """Stored analyses of trials (recomputable from the samples)."""

    def create(
        self,
        trial_id: int,
        *,
        settings: Mapping[str, Any],
        summary: Mapping[str, Any],
        curves: Mapping[str, Any],
        software_version: str,
        created_at: datetime | None = None,
    ) -> Analysis:
        self._require(Trial, "trial", trial_id)
        row = Analysis(
            trial_id=trial_id,
            settings=_json(dict(settings), "settings"),
            summary=_json(dict(summary), "summary"),
            curves=_json(dict(curves), "curves"),
            software_version=_text(software_version, "software_version", max_len=32, required=True),
            created_at=_aware(created_at, "created_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def get(self, analysis_id: int) -> Analysis | None:
        return self.session.get(Analysis, analysis_id)

    def require(self, analysis_id: int) -> Analysis:
        return self._require(Analysis, "analysis", analysis_id)

    def latest_for_trial(self, trial_id: int) -> Analysis | None:
        return self.session.scalars(
            select(Analysis)
            .where(Analysis.trial_id == trial_id)
            .order_by(Analysis.created_at.desc(), Analysis.id.desc())
            .limit(1)
        ).first()

    def add_cycles(self, analysis_id: int, cycles: Iterable[Mapping[str, Any]]) -> int:
        """Store an analysis's candidate cycles: each ``{side, cycle_index, start_s, end_s,
        accepted, reason, angles: [names], curves: (len(angles), 101) array, parameters:
        {id: value}}``. Returns how many were stored."""
        self.require(analysis_id)
        rows = []
        for c in cycles:
            curves = np.asarray(c["curves"], dtype=np.float64)
            angles = [str(a) for a in c["angles"]]
            if curves.ndim != 2 or curves.shape[0] != len(angles):
                raise InvalidValue(
                    f"cycle curves must be (len(angles), n_points), got {curves.shape} for "
                    f"{len(angles)} angles"
                )
            rows.append(
                AnalysisCycle(
                    analysis_id=analysis_id,
                    side=_choice(c["side"], ("right", "left"), "side", nullable=False),
                    cycle_index=int(c["cycle_index"]),
                    start_s=float(c["start_s"]),
                    end_s=float(c["end_s"]),
                    accepted=bool(c["accepted"]),
                    reason=_text(c.get("reason"), "reason", max_len=limits.REASON),
                    angles=angles,
                    curves=to_blob(curves),
                    parameters=_json(dict(c.get("parameters") or {}), "parameters"),
                )
            )
        self.session.add_all(rows)
        self.session.flush()
        return len(rows)

    def has_cycles(self, analysis_id: int) -> bool:
        return (
            self.session.scalar(
                select(AnalysisCycle.id).where(AnalysisCycle.analysis_id == analysis_id).limit(1)
            )
            is not None
        )

    def cycles(self, analysis_id: int) -> list[dict[str, Any]]:
        """The analysis's stored cycles, by side then index, as :meth:`add_cycles` takes
        them (``curves`` a numpy array)."""
        rows = self.session.scalars(
            select(AnalysisCycle)
            .where(AnalysisCycle.analysis_id == analysis_id)
            .order_by(AnalysisCycle.side, AnalysisCycle.cycle_index)
        )
        return [
            {
                "side": r.side,
                "cycle_index": r.cycle_index,
                "start_s": r.start_s,
                "end_s": r.end_s,
                "accepted": r.accepted,
                "reason": r.reason or "",
                "angles": list(r.angles),
                "curves": from_blob(r.curves),
                "parameters": dict(r.parameters or {}),
            }
            for r in rows
        ]

    def list_for_trial(self, trial_id: int) -> list[Analysis]:
        """The trial's analyses, newest first."""
        return list(
            self.session.scalars(
                select(Analysis)
                .where(Analysis.trial_id == trial_id)
                .order_by(Analysis.created_at.desc(), Analysis.id.desc())
            )
        )
