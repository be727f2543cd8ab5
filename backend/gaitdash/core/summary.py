"""The typed summary of an analysis and its one serialisation.

:meth:`GaitAnalysis.summary() <gaitdash.core.analysis.GaitAnalysis.summary>` returns an
:class:`AnalysisSummary`. :meth:`AnalysisSummary.to_dict` is what ``summary.json`` holds and
what the database stores (the analyses' JSON column); :meth:`AnalysisSummary.from_dict` reads
it back, including summaries stored before this module (cadence a bare number, no
``spatiotemporal`` map, no cycle list...). The dict says its shape in ``schema_version``
(:data:`SCHEMA_VERSION`); one without is version 1.

Every parameter is a :class:`MeanSD` (cadence too). The dict keeps, next to the
``spatiotemporal`` map, the flat per-side keys of the recording-format contract and of older
readers: ``cadence_steps_per_min`` as a bare number (the cadence's mean) and
``stride_time_s``, ``stance_percent``, ``swing_percent``, ``step_time_s`` as
``{"mean", "sd"}``; :meth:`from_dict` prefers the ``spatiotemporal`` map when present. The
shape is documented in ``docs/formats.md``; the parameters in :mod:`.catalogue`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from .catalogue import SPATIOTEMPORAL_PARAMETERS, Parameter, lookup
from .errors import AnalysisError
from .swaps import SwapFinding

#: the shape of :meth:`AnalysisSummary.to_dict`, written as its ``schema_version``. 1: a
#: summary stored before the version was written (no ``schema_version`` key; cadence perhaps
#: a bare number, perhaps no ``spatiotemporal`` map, no turns or swap check); 2: today's.
#: :meth:`AnalysisSummary.from_dict` reads both; a summary from a newer gaitdash is refused.
SCHEMA_VERSION = 2

_ST_KEYS = tuple(p.key for p in SPATIOTEMPORAL_PARAMETERS)
#: spatio-temporal keys also written flat in a side's dict, as {"mean", "sd"}
_FLAT_MSD = ("stride_time_s", "stance_percent", "swing_percent", "step_time_s")
_CADENCE = "cadence_steps_per_min"


def _opt_float(x: Any) -> float | None:
    """A JSON number or None; NaN, infinities, booleans and non-numbers are None."""
    if x is None or isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _times(xs: Any) -> tuple[float, ...]:
    """A JSON list of times; entries that are not finite numbers are dropped."""
    out = (_opt_float(x) for x in (xs if isinstance(xs, list | tuple) else ()))
    return tuple(x for x in out if x is not None)


@dataclass(frozen=True)
class MeanSD:
    """Mean and sample SD over cycles; None where undefined (no cycle, one cycle for the SD)."""

    mean: float | None
    sd: float | None = None

    def to_dict(self) -> dict[str, float | None]:
        return {"mean": self.mean, "sd": self.sd}

    @classmethod
    def from_dict(cls, d: Any) -> MeanSD:
        """``{"mean", "sd"}``, or a bare number (the old cadence: a mean without SD)."""
        if isinstance(d, Mapping):
            return cls(_opt_float(d.get("mean")), _opt_float(d.get("sd")))
        return cls(_opt_float(d), None)

    def format(self, decimals: int) -> str:
        """``mean (sd)``, ``mean`` without SD, ``–`` without a mean."""
        if self.mean is None:
            return "–"
        m = f"{self.mean:.{decimals}f}"
        return m if self.sd is None else f"{m} ({self.sd:.{decimals}f})"


@dataclass(frozen=True)
class CycleEntry:
    """One candidate cycle (the order a clinician's choice of cycles refers to)."""

    start: float | None
    end: float | None
    accepted: bool
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": self.start,
            "end": self.end,
            "accepted": self.accepted,
            "reason": self.reason,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CycleEntry:
        return cls(
            _opt_float(d.get("start")),
            _opt_float(d.get("end")),
            bool(d.get("accepted", False)),
            str(d.get("reason") or ""),
        )


@dataclass(frozen=True)
class Rejection:
    """A rejected cycle and why."""

    start: float | None
    end: float | None
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"start": self.start, "end": self.end, "reason": self.reason}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Rejection:
        return cls(_opt_float(d.get("start")), _opt_float(d.get("end")), str(d.get("reason") or ""))


@dataclass(frozen=True)
class TurnEntry:
    """A turn: start and end (s, the recording's clock), angle (deg, left positive)."""

    start_s: float | None
    end_s: float | None
    angle_deg: float | None

    def to_dict(self) -> dict[str, Any]:
        return {"start_s": self.start_s, "end_s": self.end_s, "angle_deg": self.angle_deg}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TurnEntry:
        return cls(
            _opt_float(d.get("start_s")), _opt_float(d.get("end_s")), _opt_float(d.get("angle_deg"))
        )


@dataclass(frozen=True)
class SideSummary:
    """One leg: cycle counts, the Table 6 and spatio-temporal parameters, events, cycles."""

    cycles: int
    rejected_cycles: int
    table6: Mapping[str, MeanSD] = field(default_factory=dict)  #: HFE1.. (deg)
    spatiotemporal: Mapping[str, MeanSD] = field(default_factory=dict)  #: catalogue ids
    heel_strikes: int | None = None
    toe_offs: int | None = None
    rejections: tuple[Rejection, ...] = ()
    cycle_list: tuple[CycleEntry, ...] = ()
    #: event times (s, the recording's clock) for the trial's time line; empty in summaries
    #: stored before they were kept
    heel_strike_times_s: tuple[float, ...] = ()
    toe_off_times_s: tuple[float, ...] = ()

    @property
    def cadence(self) -> MeanSD:
        return self.spatiotemporal.get(_CADENCE, MeanSD(None))

    def value(self, pid: str) -> MeanSD | None:
        """A Table 6 or spatio-temporal parameter by catalogue id; None when absent."""
        return self.table6.get(pid) or self.spatiotemporal.get(pid)

    def to_dict(self) -> dict[str, Any]:
        st = self.spatiotemporal
        d: dict[str, Any] = {
            "cycles": self.cycles,
            "rejected_cycles": self.rejected_cycles,
            _CADENCE: self.cadence.mean,  # the contract's bare number
            "parameters": {k: v.to_dict() for k, v in self.table6.items()},
            "spatiotemporal": {k: v.to_dict() for k, v in st.items()},
        }
        d.update({k: st[k].to_dict() for k in _FLAT_MSD if k in st})
        if self.heel_strikes is not None:
            d["heel_strikes"] = self.heel_strikes
        if self.toe_offs is not None:
            d["toe_offs"] = self.toe_offs
        d["rejections"] = [r.to_dict() for r in self.rejections]
        d["cycle_list"] = [c.to_dict() for c in self.cycle_list]
        d["heel_strike_times_s"] = list(self.heel_strike_times_s)
        d["toe_off_times_s"] = list(self.toe_off_times_s)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SideSummary:
        st_map = d.get("spatiotemporal")
        if isinstance(st_map, Mapping):
            st = {k: MeanSD.from_dict(v) for k, v in st_map.items()}
        else:  # stored before the spatiotemporal map: the flat keys, cadence a bare number
            st = {k: MeanSD.from_dict(d[k]) for k in _ST_KEYS if k in d}
        return cls(
            cycles=int(d.get("cycles") or 0),
            rejected_cycles=int(d.get("rejected_cycles") or 0),
            table6={k: MeanSD.from_dict(v) for k, v in (d.get("parameters") or {}).items()},
            spatiotemporal=st,
            heel_strikes=None if d.get("heel_strikes") is None else int(d["heel_strikes"]),
            toe_offs=None if d.get("toe_offs") is None else int(d["toe_offs"]),
            rejections=tuple(Rejection.from_dict(r) for r in d.get("rejections") or ()),
            cycle_list=tuple(CycleEntry.from_dict(c) for c in d.get("cycle_list") or ()),
            heel_strike_times_s=_times(d.get("heel_strike_times_s")),
            toe_off_times_s=_times(d.get("toe_off_times_s")),
        )


@dataclass(frozen=True)
class CalibrationSummary:
    """The calibration: window (s from the first sample), spread per sensor, pelvis tilt."""

    window: tuple[float | None, float | None]
    spread_deg: Mapping[str, float | None] = field(default_factory=dict)
    pelvis_tilt_deg: float | None = None
    samples: int | None = None
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"window": list(self.window), "spread_deg": dict(self.spread_deg)}
        d["pelvis_tilt_deg"] = self.pelvis_tilt_deg
        if self.samples is not None:
            d["samples"] = self.samples
        d["warnings"] = list(self.warnings)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CalibrationSummary:
        w = [*(d.get("window") or ()), None, None]
        return cls(
            window=(_opt_float(w[0]), _opt_float(w[1])),
            spread_deg={str(k): _opt_float(v) for k, v in (d.get("spread_deg") or {}).items()},
            pelvis_tilt_deg=_opt_float(d.get("pelvis_tilt_deg")),
            samples=None if d.get("samples") is None else int(d["samples"]),
            warnings=tuple(str(x) for x in d.get("warnings") or ()),
        )


@dataclass(frozen=True)
class SensorSwapsSummary:
    """The swapped-sensor check (``core/swaps.py``): likely swaps, and the correction applied.

    ``applied`` is the sensor map the analysis used, ``{label: recorded sensor}`` (empty: the
    recording as labelled); ``checked`` False when the walk was too short to tell.
    """

    checked: bool
    findings: tuple[SwapFinding, ...] = ()
    applied: Mapping[str, str] = field(default_factory=dict)
    note: str = ""

    @classmethod
    def from_check(cls, check: Any, applied: Mapping[str, str] | None = None) -> SensorSwapsSummary:
        if check is None:
            return cls(False, (), dict(applied or {}), "not checked")
        return cls(bool(check.checked), tuple(check.findings), dict(applied or {}), check.note)

    def warnings(self) -> tuple[str, ...]:
        """One sentence per finding, for the summary's ``warnings``."""
        return tuple(
            f"Sensors probably swapped: {f.label} (confidence {100 * f.confidence:.0f} %). "
            f"{f.evidence}"
            for f in self.findings
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "checked": self.checked,
            "findings": [f.to_dict() for f in self.findings],
            "applied": dict(self.applied),
            "note": self.note,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SensorSwapsSummary:
        applied = d.get("applied")
        return cls(
            bool(d.get("checked", False)),
            tuple(
                SwapFinding.from_dict(f) for f in d.get("findings") or () if isinstance(f, Mapping)
            ),
            {str(k): str(v) for k, v in applied.items()} if isinstance(applied, Mapping) else {},
            str(d.get("note") or ""),
        )


def summary_schema_version(d: Mapping[str, Any]) -> int:
    """The ``schema_version`` of a stored summary dict: 1 when it has none (older rows)."""
    v = d.get("schema_version", 1)
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise AnalysisError(f"an analysis summary's schema_version must be 1 or more, not {v!r}")
    return v


@dataclass(frozen=True)
class AnalysisSummary:
    """The summary of an analysis (``summary.json``)."""

    sides: Mapping[str, SideSummary]
    #: spatio-temporal key -> Robinson index %; None when the two legs were not both analysed
    symmetry_index_percent: Mapping[str, float | None] | None = None
    calibration: CalibrationSummary | None = None
    #: turns of the walk (summaries stored before turns were detected have none)
    turns: tuple[TurnEntry, ...] = ()
    #: swapped-sensor check; None in summaries stored before it
    sensor_swaps: SensorSwapsSummary | None = None
    #: what the clinician must see before trusting the figures (one sentence each)
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "schema_version": SCHEMA_VERSION,
            "sides": {s: v.to_dict() for s, v in self.sides.items()},
        }
        if self.symmetry_index_percent is not None:
            out["symmetry_index_percent"] = dict(self.symmetry_index_percent)
        if self.calibration is not None:
            out["calibration"] = self.calibration.to_dict()
        out["turns"] = [x.to_dict() for x in self.turns]
        if self.sensor_swaps is not None:
            out["sensor_swaps"] = self.sensor_swaps.to_dict()
        out["warnings"] = list(self.warnings)
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> AnalysisSummary:
        """A stored or written summary; old shapes too (see the module docstring): no
        ``schema_version`` is version 1. Raises :class:`AnalysisError` for a version this
        gaitdash does not know (written by a newer one)."""
        version = summary_schema_version(d)
        if version > SCHEMA_VERSION:
            raise AnalysisError(
                f"this analysis summary has schema version {version}, written by a newer "
                f"gaitdash; this one reads versions 1 to {SCHEMA_VERSION}: upgrade gaitdash"
            )
        sym = d.get("symmetry_index_percent")
        cal = d.get("calibration")
        return cls(
            sides={str(s): SideSummary.from_dict(v) for s, v in (d.get("sides") or {}).items()},
            symmetry_index_percent=(
                None if sym is None else {str(k): _opt_float(v) for k, v in sym.items()}
            ),
            calibration=CalibrationSummary.from_dict(cal) if isinstance(cal, Mapping) else None,
            turns=tuple(
                TurnEntry.from_dict(x) for x in d.get("turns") or () if isinstance(x, Mapping)
            ),
            sensor_swaps=(
                SensorSwapsSummary.from_dict(sw)
                if isinstance(sw := d.get("sensor_swaps"), Mapping)
                else None
            ),
            warnings=tuple(str(w) for w in d.get("warnings") or ()),
        )

    def values(self) -> Iterator[tuple[str | None, Parameter | None, str, MeanSD | float | None]]:
        """Every parameter value: (side or None, its catalogue entry or None, key, value).

        The catalogue entry is None for a key the catalogue does not know (an old summary's).
        """
        for side, s in self.sides.items():
            for key, v in s.table6.items():
                yield side, lookup("table6", key), key, v
            for key, v in s.spatiotemporal.items():
                yield side, lookup("spatiotemporal", key), key, v
        for key, x in (self.symmetry_index_percent or {}).items():
            yield None, lookup("symmetry", key), key, x
