"""The parameter catalogue: every parameter of the summary, described once (pure data).

Each :class:`Parameter` says where it sits in the summary (``group`` and ``key``), how to
name it (``label``, ``unit``, ``description``), how many decimals to show (``decimals``:
tables, reports, the browser) and to write (``csv_decimals``: CSV exports), and its column
names in the CSV files (``csv_column``: ``parameters.csv`` of ``gaitdash analyze``;
``export_column``: a trial export's ``cycles.csv``, unit in the name).

Groups and where the value is in :meth:`AnalysisSummary.to_dict
<gaitdash.core.summary.AnalysisSummary.to_dict>`:

* ``table6``: the paper's discrete kinematic parameters (Table 6),
  ``sides.<side>.parameters.<key>``, ``{"mean", "sd"}`` over the accepted cycles, degrees.
  Their definition (angle, phase, max/min) is
  :data:`gaitdash.core.parameters.TABLE6_DEFINITION`; the ids are its keys.
* ``spatiotemporal``: ``sides.<side>.spatiotemporal.<key>``, ``{"mean", "sd"}``.
* ``symmetry``: ``symmetry_index_percent.<key>`` (both legs analysed), one number per
  recording; ``key`` is the spatio-temporal parameter it compares.

``GET /api/parameters`` serves this catalogue.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

from .parameters import TABLE6, TABLE6_DEFINITION

Group = Literal["table6", "spatiotemporal", "symmetry"]
#: the ``requires`` of the parameters from the foot trajectory
FOOT_IMU = "foot gyroscope and accelerometer"
GROUPS: tuple[Group, ...] = ("table6", "spatiotemporal", "symmetry")


@dataclass(frozen=True)
class Parameter:
    """One parameter of the summary."""

    id: str  #: unique over the catalogue
    group: Group
    key: str  #: its key in the summary's map of its group
    label: str
    unit: str  #: "deg", "s", "steps/min", "% of cycle", "%"
    decimals: int  #: shown (tables, reports, the browser)
    csv_decimals: int  #: written in CSV exports
    description: str
    csv_column: str | None = None  #: per-cycle column of ``parameters.csv``; None: none
    export_column: str | None = None  #: per-cycle column of a trial export's ``cycles.csv``
    #: what the recording needs for this parameter beyond orientations (None: nothing)
    requires: str | None = None

    @property
    def heading(self) -> str:
        """``label (unit)``, a table heading: "Cadence (steps/min)"."""
        return f"{self.label} ({'°' if self.unit == 'deg' else self.unit})"

    def to_dict(self) -> dict:
        return asdict(self)


_PHASE_TEXT = {
    "stance": "in stance",
    "early_stance": "in loading response (the first half of stance)",
    "swing": "in swing",
}
_TABLE6_LABEL = {
    "HFE1": "Maximum hip flexion in stance",
    "HFE2": "Maximum hip extension in stance",
    "HFE3": "Maximum hip flexion in swing",
    "KFE1": "Maximum knee flexion in loading response",
    "KFE2": "Maximum knee extension in stance",
    "KFE3": "Maximum knee flexion in swing",
    "AFE1": "Maximum plantarflexion in loading response",
    "AFE2": "Maximum dorsiflexion in stance",
    "AFE3": "Maximum plantarflexion in swing",
}
_ANGLE_TEXT = {
    "hip_flexion": "hip flexion (+) / extension",
    "knee_flexion": "knee flexion (+) / extension",
    "ankle_dorsiflexion": "ankle dorsiflexion (+) / plantarflexion",
}


def _table6(pid: str) -> Parameter:
    angle, phase, kind = TABLE6_DEFINITION[pid]
    return Parameter(
        id=pid,
        group="table6",
        key=pid,
        label=_TABLE6_LABEL[pid],
        unit="deg",
        decimals=1,
        csv_decimals=3,
        description=(
            f"The {'maximum' if kind == 'max' else 'minimum'} of {_ANGLE_TEXT[angle]} "
            f"{_PHASE_TEXT[phase]} of each accepted cycle (paper Table 6); mean and SD "
            "over the cycles."
        ),
        csv_column=pid,
        export_column=f"{pid}_deg",
    )


TABLE6_PARAMETERS: tuple[Parameter, ...] = tuple(_table6(k) for k in TABLE6)

SPATIOTEMPORAL_PARAMETERS: tuple[Parameter, ...] = (
    Parameter(
        id="cadence_steps_per_min",
        group="spatiotemporal",
        key="cadence_steps_per_min",
        label="Cadence",
        unit="steps/min",
        decimals=1,
        csv_decimals=3,
        description=(
            "Steps per minute, two steps per stride: the mean is 120 / the mean stride time; "
            "the SD is that of 120 / stride time over the accepted cycles."
        ),
    ),
    Parameter(
        id="stride_time_s",
        group="spatiotemporal",
        key="stride_time_s",
        label="Stride time",
        unit="s",
        decimals=3,
        csv_decimals=4,
        description="Heel strike to the next heel strike of the same foot.",
        csv_column="stride_time",
        export_column="stride_time_s",
    ),
    Parameter(
        id="step_time_s",
        group="spatiotemporal",
        key="step_time_s",
        label="Step time",
        unit="s",
        decimals=3,
        csv_decimals=4,
        description=(
            "The other foot's last heel strike to this foot's heel strike (both legs "
            "analysed; a cycle without an other-foot heel strike in the 1.5 s before has none)."
        ),
        csv_column="step_time",
        export_column="step_time_s",
    ),
    Parameter(
        id="stance_percent",
        group="spatiotemporal",
        key="stance_percent",
        label="Stance",
        unit="% of cycle",
        decimals=1,
        csv_decimals=3,
        description="Heel strike to toe off, as a percentage of the stride time.",
        csv_column="stance_percent",
        export_column="stance_percent",
    ),
    Parameter(
        id="swing_percent",
        group="spatiotemporal",
        key="swing_percent",
        label="Swing",
        unit="% of cycle",
        decimals=1,
        csv_decimals=3,
        description="Toe off to the next heel strike, as a percentage of the stride time.",
        csv_column="swing_percent",
        export_column="swing_percent",
    ),
    *(
        Parameter(
            id=pid,
            group="spatiotemporal",
            key=pid,
            label=label,
            unit=unit,
            decimals=dec,
            csv_decimals=csv_dec,
            description=desc + " From the foot sensor's zero-velocity-aided trajectory.",
            export_column=pid,
            requires=FOOT_IMU,
        )
        for pid, label, unit, dec, csv_dec, desc in (
            (
                "stride_length_m",
                "Stride length",
                "m",
                2,
                4,
                "Horizontal displacement of the foot between the stance after a heel strike "
                "and the stance after the next heel strike of the same foot.",
            ),
            ("speed_m_s", "Walking speed", "m/s", 2, 4, "Stride length / stride time."),
            (
                "clearance_m",
                "Foot clearance",
                "m",
                3,
                4,
                "The foot sensor's largest height in the stride, above the line joining its "
                "two stance positions (the sensor, not the toe).",
            ),
            (
                "foot_angle_hs_deg",
                "Foot angle at heel strike",
                "deg",
                1,
                2,
                "Foot pitch at heel strike, toes up positive.",
            ),
            (
                "foot_angle_to_deg",
                "Foot angle at toe off",
                "deg",
                1,
                2,
                "Foot pitch at toe off, toes up positive (negative: toes down).",
            ),
        )
    ),
)

#: the spatio-temporal parameters that get a left/right symmetry index
SYMMETRY_OF = (
    "stride_time_s",
    "step_time_s",
    "stance_percent",
    "swing_percent",
    "stride_length_m",
)


def _symmetry(of: Parameter) -> Parameter:
    return Parameter(
        requires=of.requires,
        id=f"symmetry_{of.id}",
        group="symmetry",
        key=of.id,
        label=f"{of.label} symmetry index",
        unit="%",
        decimals=1,
        csv_decimals=3,
        description=(
            f"Robinson symmetry index of the mean {of.label.lower()}: 100 (R - L) / "
            "(0.5 (R + L)); 0 is perfectly symmetric, positive when the right value is larger."
        ),
    )


SYMMETRY_PARAMETERS: tuple[Parameter, ...] = tuple(
    _symmetry(p) for p in SPATIOTEMPORAL_PARAMETERS if p.id in SYMMETRY_OF
)

#: every parameter, in display order: spatio-temporal, Table 6, symmetry
CATALOGUE: tuple[Parameter, ...] = (
    *SPATIOTEMPORAL_PARAMETERS,
    *TABLE6_PARAMETERS,
    *SYMMETRY_PARAMETERS,
)
BY_ID: dict[str, Parameter] = {p.id: p for p in CATALOGUE}
_BY_KEY: dict[tuple[str, str], Parameter] = {(p.group, p.key): p for p in CATALOGUE}


def parameter(pid: str) -> Parameter:
    """The parameter with this id (KeyError names it when unknown)."""
    try:
        return BY_ID[pid]
    except KeyError:
        raise KeyError(f"no parameter {pid!r} in the catalogue") from None


def in_group(group: Group) -> tuple[Parameter, ...]:
    """The parameters of one group, in display order."""
    return tuple(p for p in CATALOGUE if p.group == group)


def lookup(group: str, key: str) -> Parameter | None:
    """The parameter at ``key`` of the summary's ``group`` map, or None."""
    return _BY_KEY.get((group, key))


if len(BY_ID) != len(CATALOGUE) or len(_BY_KEY) != len(CATALOGUE):  # pragma: no cover
    raise RuntimeError("parameter catalogue: duplicate id or (group, key)")
