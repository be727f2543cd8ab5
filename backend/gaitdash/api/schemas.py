"""Request and response bodies (pydantic); ORM models never leave the storage layer."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, field_validator, model_validator

from ..storage import limits
from ..storage.roles import CLINICIAN, Role


class Strict(BaseModel):
    """Unknown fields and wrong types are refused: strict types, no coercion
    (``"archived": "yes"`` or ``"birth_date": 0`` are 422; dates only as ISO strings)."""

    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True, strict=True)


class Token(BaseModel):
    access_token: str
    token_type: str = "bearer"
    csrf_token: str | None = None


class LoginIn(Strict):
    username: str = Field(min_length=1, max_length=limits.USERNAME)
    password: str = Field(min_length=1, max_length=limits.PASSWORD)


class UserOut(BaseModel):
    id: int
    username: str
    role: str
    active: bool = True


class UserIn(Strict):
    username: str = Field(min_length=1, max_length=limits.USERNAME, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=limits.PASSWORD_MIN, max_length=limits.PASSWORD)
    role: Role = CLINICIAN


class SetupIn(Strict):
    """The first administrator; ``setup_code``: the one-time code the server printed on its
    console at start, needed when setting up from another computer."""

    username: str = Field(min_length=1, max_length=limits.USERNAME, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=limits.PASSWORD_MIN, max_length=limits.PASSWORD)
    setup_code: str | None = Field(default=None, max_length=32)


def _iso_date(value: object) -> object:
    """Dates only as ISO text (``"2001-02-03"``): a number (``0``) is not a date."""
    if value is None or isinstance(value, dt.date):
        return value
    if not isinstance(value, str):
        raise ValueError("a date is text like 2001-02-03")
    try:
        return dt.date.fromisoformat(value.strip())
    except ValueError:
        raise ValueError("a date is text like 2001-02-03") from None


Side = Literal["left", "right", "both", "none"]
Sex = Literal["female", "male", "other", "unknown"]


class _PatientFields(Strict):
    """The patient fields shared by create and update, with their checks."""

    #: letters, digits, space, '.', '_', '/', '-', starting with a letter or digit: nothing a
    #: spreadsheet could read as a separator or a formula in an export's header line
    identifier: str | None = Field(
        default=None, max_length=limits.IDENTIFIER, pattern=r"^[^\W_][\w ./-]*$"
    )
    birth_date: Annotated[dt.date | None, BeforeValidator(_iso_date)] = None
    sex: Sex | None = None
    height_cm: float | None = Field(default=None, gt=30, lt=260)
    mass_kg: float | None = Field(default=None, gt=1, lt=400)
    affected_side: Side | None = None
    diagnosis: str | None = Field(default=None, max_length=limits.DIAGNOSIS)
    notes: str | None = Field(default=None, max_length=limits.NOTES)

    @field_validator("birth_date")
    @classmethod
    def _past(cls, v: dt.date | None) -> dt.date | None:
        if v is not None and v > dt.date.today():
            raise ValueError("birth date is in the future")
        return v


class PatientIn(_PatientFields):
    name: str = Field(min_length=1, max_length=limits.PATIENT_NAME)


class PatientPatch(_PatientFields):
    name: str | None = Field(default=None, min_length=1, max_length=limits.PATIENT_NAME)
    archived: bool | None = None


class PatientOut(BaseModel):
    id: int
    name: str
    identifier: str | None = None
    birth_date: Annotated[dt.date | None, BeforeValidator(_iso_date)] = None
    sex: str | None = None
    height_cm: float | None = None
    mass_kg: float | None = None
    affected_side: str | None = None
    diagnosis: str | None = None
    notes: str | None = None
    archived: bool = False
    created_at: dt.datetime | None = None


class DeviceSpec(Strict):
    model_config = ConfigDict(extra="allow")  # driver options are checked by the driver
    driver: str = Field(default="simulator", min_length=1, max_length=40)

    @model_validator(mode="after")
    def _bounded(self) -> DeviceSpec:
        extra = self.model_extra or {}
        if len(extra) > limits.DEVICE_OPTIONS:
            raise ValueError(f"at most {limits.DEVICE_OPTIONS} device options")
        for k, v in extra.items():
            name = k[: limits.DEVICE_OPTION_KEY]
            if len(k) > len(name) or not _flat_option(v):
                raise ValueError(
                    f"device option {name!r} must be a number, text, true/false, or a short "
                    f"list or object of those (at most {limits.DEVICE_OPTION_ENTRIES} entries, "
                    f"texts up to {limits.DEVICE_OPTION_TEXT} characters)"
                )
        return self


def _scalar_option(v: object) -> bool:
    return (
        v is None
        or isinstance(v, bool | int | float)
        or (isinstance(v, str) and len(v) <= limits.DEVICE_OPTION_TEXT)
    )


def _flat_option(v: object) -> bool:
    """A device option value: a scalar, or one level of list or object of scalars (the
    drivers' ``ports``, ``map`` and ``sensors``); nothing nested, everything bounded."""
    if isinstance(v, dict):
        return len(v) <= limits.DEVICE_OPTION_ENTRIES and all(
            isinstance(k, str) and len(k) <= limits.DEVICE_OPTION_KEY and _scalar_option(x)
            for k, x in v.items()
        )
    if isinstance(v, list):
        return len(v) <= limits.DEVICE_OPTION_ENTRIES and all(_scalar_option(x) for x in v)
    return _scalar_option(v)


class SessionIn(Strict):
    device: DeviceSpec = Field(default_factory=DeviceSpec)
    sensor_placement: (
        dict[
            Annotated[str, Field(min_length=1, max_length=limits.PLACEMENT_KEY)],
            Annotated[str, Field(max_length=limits.PLACEMENT_VALUE)],
        ]
        | None
    ) = Field(default=None, max_length=limits.PLACEMENT_ENTRIES)
    notes: str | None = Field(default=None, max_length=limits.NOTES)


#: the sensor swaps a simulated walk offers (devices/simulator.py WALK_SWAPS)
WALK_SWAP_CHOICES = ("none", "thighs", "shanks", "feet")


class SimulationIn(Strict):
    """A simulated walk (the simulator's sessions only): the gait ``preset``
    (default: the session's), the true walking speed (m/s; default: the preset's), ``turns``
    (a 180° turn after every 5 s of walking) and ``swap`` (that pair of sensors, left for
    right, on each other's segment)."""

    preset: str | None = Field(default=None, max_length=40)
    walking_speed_m_s: float | None = Field(default=None, ge=0.1, le=3.0)
    turns: bool = False
    swap: str = "none"

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, v: str | None) -> str | None:
        from ..lab.simulate import PRESETS

        if v is not None and v not in PRESETS:
            raise ValueError(f"unknown gait preset '{v}'; choose one of {', '.join(PRESETS)}")
        return v

    @field_validator("swap")
    @classmethod
    def _known_swap(cls, v: str) -> str:
        if v not in WALK_SWAP_CHOICES:
            raise ValueError(
                f"unknown sensor swap '{v}'; choose one of {', '.join(WALK_SWAP_CHOICES)}"
            )
        return v


class ParameterOut(BaseModel):
    """One parameter of the analysis summary (``core/catalogue.py``)."""

    id: str = Field(description="unique id, e.g. 'KFE3', 'cadence_steps_per_min'")
    group: Literal["table6", "spatiotemporal", "symmetry"] = Field(
        description="table6: sides.<side>.parameters.<key>; spatiotemporal: "
        "sides.<side>.spatiotemporal.<key> (both {mean, sd}); symmetry: "
        "symmetry_index_percent.<key> (a number)"
    )
    key: str = Field(description="the key in the summary map of its group")
    label: str
    unit: str
    heading: str = Field(description="label (unit), a table heading")
    decimals: int = Field(description="decimals to show")
    csv_decimals: int = Field(description="decimals written in CSV exports")
    description: str
    csv_column: str | None = Field(
        default=None, description="per-cycle column of gaitdash analyze's parameters.csv"
    )
    export_column: str | None = Field(
        default=None, description="per-cycle column of a trial export's cycles.csv"
    )


class AngleOut(BaseModel):
    """One joint angle (``core/angle_catalogue.py``): names and sign convention, degrees."""

    id: str = Field(description="the angle column without the side, e.g. 'knee_abduction'")
    joint: Literal["hip", "knee", "ankle"]
    plane: Literal["sagittal", "frontal", "transverse"]
    label: str = Field(description="clinical name, e.g. 'Knee abduction / adduction'")
    unit: str = Field(description="'deg'")
    positive: str = Field(description="what a positive value means, e.g. 'abduction (valgus)'")
    negative: str = Field(description="what a negative value means")
    signs: str = Field(description="the convention in words: 'flexion +, extension −'")
    title: str = Field(description="the reports' chart title")
    short: str = Field(description="a bar or column label (the gait profile's), e.g. 'Knee abd'")
    pig_component: Literal["X", "Y", "Z"] = Field(
        description="its component of the Plug-in Gait point {L|R}{Joint}Angles in a C3D export"
    )
    pig_sign: float = Field(description="Plug-in Gait value = pig_sign x gaitdash value")
    pig_positive: str = Field(description="what a positive Plug-in Gait value means")


class LimitsOut(BaseModel):
    """The longest text (characters) each field the pages offer may hold, and the shortest
    password: the numbers the API checks (``storage.limits``), served so the pages hold no
    copy of them."""

    username: int = Field(description="a user name, characters")
    password: int = Field(description="a password, characters")
    password_min: int = Field(description="the shortest password an account may be given")
    patient_name: int = Field(description="a patient's name, characters")
    identifier: int = Field(description="a patient's identifier, characters")
    diagnosis: int = Field(description="a patient's diagnosis, characters")
    notes: int = Field(description="patient, session and trial notes, characters")
    reason: int = Field(
        description="why a calibration is rejected or a trial left out of reports, characters"
    )
    trial_label: int = Field(description="a trial's short label, characters")
    condition_note: int = Field(description="the note of a trial's condition, characters")


class ParameterCatalogueOut(BaseModel):
    groups: list[Literal["table6", "spatiotemporal", "symmetry"]]
    parameters: list[ParameterOut]
    angles: list[AngleOut] = Field(description="every joint angle, in the columns' order")
    calibration_window_s: float = Field(
        description="length of the guided standing calibration, seconds"
    )
    limits: LimitsOut = Field(description="text field lengths and the shortest password")


# --------------------------------------------------------------------------- the visit, pooled

LegSide = Literal["right", "left"]


class ReportTrialsIn(Strict):
    """The walks that count for the session's pooled analysis and reports, by trial id;
    ``null`` returns to the default selection (every finished walk with accepted cycles
    that is not left out of reports)."""

    trials: list[Annotated[int, Field(gt=0, le=limits.MAX_ID)]] | None = Field(
        max_length=500, description="trial ids of this session, or null for the default"
    )


class ReportTrialsOut(BaseModel):
    session_id: int
    trials: list[int] | None = Field(description="the stored selection; null: the default")
    selection_is_default: bool
    included: list[int] = Field(description="the trial ids the pooled analysis now holds")
    caption: str = Field(description='e.g. "walks 1, 3, 4; 23 left and 24 right cycles"')


class ConditionIn(Strict):
    """The condition of a walk (``core/conditions.py``): the visit pools per condition.
    Every part optional; ``walking_aid`` "none" is the same as not given."""

    footwear: Literal["barefoot", "shoes", "orthosis"] | None = None
    walking_aid: Literal["none", "stick", "crutches", "frame", "other"] | None = None
    speed: Literal["self-selected", "slow", "fast"] | None = None
    note: str | None = Field(default=None, max_length=500)


class TrialStartIn(Strict):
    """Optional body of ``POST /api/sessions/{id}/trials``: the walk's condition, and for a
    simulator session the simulated walk."""

    condition: ConditionIn | None = Field(
        default=None, description="the walk's condition (footwear, aid, speed, note)"
    )
    simulation: SimulationIn | None = None


class TrialPatch(Strict):
    """A walk's label and notes, its condition, and "leave this walk out of reports" (soft:
    nothing is deleted; a reason is kept). Fields left out are not changed; null clears."""

    label: str | None = Field(default=None, max_length=limits.TRIAL_LABEL)
    notes: str | None = Field(default=None, max_length=limits.NOTES)
    excluded_from_reports: bool | None = None
    excluded_reason: str | None = Field(default=None, max_length=limits.REASON)
    condition: ConditionIn | None = None


class TrialPatchOut(BaseModel):
    id: int
    session_id: int
    label: str | None
    notes: str | None
    excluded_from_reports: bool
    excluded_reason: str | None
    condition: dict[str, str | None] | None
    condition_label: str = Field(description='the canonical label, e.g. "barefoot · fast"')
    state: str


class SessionPatch(Strict):
    """The visit notes (null clears them)."""

    notes: str | None = Field(default=None, max_length=limits.NOTES)


class SessionPatchOut(BaseModel):
    id: int
    notes: str | None


class CycleCountOut(BaseModel):
    used: int = Field(description="accepted cycles (the ones a pooled analysis takes)")
    rejected: int = Field(description="rejected cycles (the reasons are in rejection_reasons)")


class VisitWalkOut(BaseModel):
    """One walk of the session and what it gives the pooled analysis."""

    trial_id: int
    number: int = Field(description="the walk's place in the session, oldest first (walk 1, 2…)")
    label: str | None
    notes: str | None
    state: str = Field(description="recording | stopped | interrupted")
    started_at: dt.datetime | None
    duration_s: float
    analysed: bool
    included: bool = Field(description="its accepted cycles are in the pooled analysis")
    excluded_from_reports: bool
    excluded_reason: str | None
    cycles: dict[LegSide, CycleCountOut]
    rejection_reasons: dict[LegSide, dict[str, int]] = Field(
        description="side -> reason -> how many cycles were rejected for it"
    )
    problem: str | None = Field(description="why the walk could not be analysed, in words")
    condition: dict[str, str | None] | None = Field(
        description="{footwear, walking_aid, speed, note}; null: not given"
    )
    condition_label: str = Field(
        description='the canonical label the visit pools by, e.g. "barefoot · self-selected"'
    )
    swap_suspected: bool = Field(
        description="its analysis found a probable sensor swap not resolved by the clinician"
    )
    swap_note: str | None = Field(
        description='e.g. "not checked for swapped sensors (needs 4 strides)"; null: checked'
    )
    default_reason: str | None = Field(
        description="why the default selection leaves it out, in words (tickable): "
        '"sensors probably swapped — resolve or tick to include", "only 1 accepted cycle on '
        'the left (needs 3)", "no accepted cycle"'
    )
    consistency: dict[str, Any] | None = Field(
        description="its mean curves against the other walks of its condition's pool: "
        "{ratio, side, angle, rms_deg, sd_deg, differs} (docs/visit.md); null: not compared"
    )
    differs: bool = Field(description='flagged "differs from the other walks"')


class PooledCurveOut(BaseModel):
    mean: list[float | None] = Field(description="101 points, 0..100 % of the cycle, degrees")
    sd: list[float | None] = Field(description="sample SD over the pooled cycles (ddof 1)")
    n: int = Field(description="pooled cycles")
    cycles: int = Field(description="the same as n (the name a trial's curves use)")


class PooledValueOut(BaseModel):
    mean: float | None
    sd: float | None
    n: int = Field(description="pooled cycles that have this value")


class ConditionPoolOut(BaseModel):
    """The pooled walks of one condition (the shapes of the pooled analysis's fields)."""

    condition: str = Field(description='canonical label, e.g. "barefoot · self-selected"')
    trial_ids: list[int]
    walks: list[int] = Field(description="their walk numbers")
    caption: str
    n_cycles: dict[LegSide, int]
    curves: dict[LegSide, dict[str, PooledCurveOut | float | None]]
    parameters: dict[LegSide, dict[str, PooledValueOut]]
    sides: dict[LegSide, dict[str, Any]]
    symmetry_index_percent: dict[str, float | None] | None
    normative: dict[str, Any]
    gps: dict[str, Any]
    differs: list[int] = Field(description='walk numbers flagged "differs from the other walks"')


class VisitAnalysisOut(BaseModel):
    """The session's pooled analysis (``GET /api/sessions/{id}/analysis``)."""

    session_id: int
    trials: list[VisitWalkOut] = Field(description="every walk of the session, in order")
    report_trials: list[int] = Field(description="trial ids whose cycles are pooled")
    selection_is_default: bool
    caption: str = Field(
        description='which walks it holds: "walks 1, 3, 4; 23 left and 24 right cycles"'
    )
    n_cycles: dict[LegSide, int]
    curves: dict[LegSide, dict[str, PooledCurveOut | float | None]] = Field(
        description="side -> angle -> mean/sd/n over the pooled cycles, and side -> "
        "_toe_off_percent (mean stance %): the shape of a trial analysis's curves"
    )
    parameters: dict[LegSide, dict[str, PooledValueOut]] = Field(
        description="side -> catalogue id (Table 6 and spatio-temporal) -> mean, sd, n"
    )
    sides: dict[LegSide, dict[str, Any]] = Field(
        description="the typed summary's sides, as in GET /api/trials/{id}/analysis "
        "(parameters, spatiotemporal, cycles, rejected_cycles, rejections)"
    )
    symmetry_index_percent: dict[str, float | None] | None
    normative: dict[str, Any] = Field(
        description="as GET /api/trials/{id}/normative (reference, bands, table6 ranges, "
        "gps) for the pooled mean, plus flags: side -> Table 6 id -> {value, low, high, flag}"
    )
    gps: dict[str, Any] = Field(description="Gait Profile Score of the pooled mean curves")
    condition: str = Field(
        description="the main condition (the one most pooled walks have): n_cycles, curves, "
        "parameters, sides, symmetry_index_percent, normative and gps above are its pool"
    )
    conditions: list[ConditionPoolOut] = Field(
        description="one pool per condition, the main condition first"
    )
    software_versions: list[str] = Field(description="gaitdash versions of the walks' analyses")


# ------------------------------------------------------------------ answers of the routes
# Times in these answers are ISO 8601 text as the services give them; the open-ended parts
# (analysis summaries, curves, live snapshots) are described in their routes' docstrings.


class Open(BaseModel):
    """An answer whose named fields are always there and which may carry more."""

    model_config = ConfigDict(extra="allow")


class HealthOut(BaseModel):
    status: str
    time_zone: str  #: the clinic's time zone (IANA name) the pages show times in


class LogoutOut(BaseModel):
    status: str


class SetupNeededOut(BaseModel):
    needs_setup: bool
    #: whether this client (another computer) must give the set-up code the server printed
    code_needed: bool = False


class PatientSessionTrialOut(BaseModel):
    id: int
    number: int  #: the walk's place in the session, oldest first
    label: str | None = None
    excluded_from_reports: bool
    state: str
    started_at: str | None = None
    n_samples: int | None = None


class PatientSessionOut(BaseModel):
    id: int
    started_at: str | None = None
    state: str
    device: str | None = None
    clinician_id: int | None = None
    notes: str | None = None
    report_trials: list[int] | None = None
    trials: list[PatientSessionTrialOut]


class TrendParameterOut(BaseModel):
    key: str
    label: str
    unit: str | None = None
    decimals: int


class TrendOut(BaseModel):
    """One point per session and the analysed walks' own values (see the route)."""

    parameters: list[TrendParameterOut]
    trials: list[dict[str, Any]]
    sessions: list[dict[str, Any]]
    gps_parameter: TrendParameterOut


class DevicesOut(BaseModel):
    drivers: list[str]
    serial_ports: list[dict[str, str]]


class SessionCreatedOut(BaseModel):
    id: int
    state: str
    sensors: list[str]


class CalibrationOut(BaseModel):
    """A stored calibration: the check's verdict and the clinician's decision."""

    id: int
    number: int  #: its place in the session, oldest first
    verdict: str
    reason: str | None = None
    spread_deg: dict[str, Any] | None = None  #: sensor -> RMS spread in the window, degrees
    pelvis_tilt_deg: float | None = None
    created_at: str | None = None
    decision: str | None = None
    decision_reason: str | None = None
    decided_by: str | None = None
    decided_at: str | None = None
    imported: bool  #: came with an imported recording: nobody reviewed it


class SessionTrialOut(Open):
    id: int
    number: int
    state: str
    sampling_rate_hz: float = Field(description="samples per second per sensor, as stated")


class SessionDetailOut(Open):
    """A stored session with its walks and calibrations; ``live``, ``sensors``,
    ``calibration`` and ``server_time`` while its device is connected."""

    id: int
    patient_id: int
    state: str
    started_at: str | None = None
    device: dict[str, Any]
    sensor_placement: dict[str, Any] | None = None
    notes: str | None = None
    report_trials: list[int] | None = None
    trials: list[SessionTrialOut]
    calibrations: list[CalibrationOut]


class CalibrationStartedOut(BaseModel):
    state: str
    detail: str | None = None
    duration_s: float  #: how long the patient stands still


class TrialStartedOut(Open):
    """The walk started; ``condition`` and ``condition_label`` when one was given."""

    id: int
    state: str
    started_at: str | None = None  #: ISO time on the server's clock
    simulation: dict[str, Any] | None = None


class SessionClosedOut(BaseModel):
    state: str


class TrialStoppedOut(BaseModel):
    id: int
    state: str
    detail: str | None = None


class TrialAnalysisOut(Open):
    """``summary.json`` of ``gaitdash analyze`` (its keys) plus the cycle curves."""

    trial_id: int
    curves: Any = None
    calibration_record: CalibrationOut | None = None
    software_version: str | None = None


class TrialImportedOut(Open):
    id: int
    number: int  #: its place in the session ("stored as walk 3")
    recorded_at: str | None = None


class TrialNormativeOut(Open):
    """Normal bands, Table 6 ranges and the Gait Profile Score (see the route)."""

    reference: dict[str, Any]


# ------------------------------------------------------ requests of the session routes


class DecisionIn(BaseModel):
    """The clinician's decision on a calibration: accept it, or reject it with a reason."""

    # strict: "yes" or 1 is not a decision (only true or false is)
    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True, strict=True)
    accept: bool
    reason: str | None = Field(default=None, max_length=limits.REASON)


class CycleChoice(BaseModel):
    """One flag per candidate cycle and side (the order of ``cycle_list``); False excludes."""

    model_config = ConfigDict(extra="forbid", strict=True)  # "yes" or 1 is not a flag
    keep: dict[Literal["right", "left"], list[bool]]


class SwapRequest(BaseModel):
    """Pairs of sensor labels whose samples to exchange, on top of the trial's current
    correction; ``reset`` first returns to the samples as recorded."""

    model_config = ConfigDict(extra="forbid", strict=True)  # "reset": "yes" is refused
    pairs: list[list[str]] = []
    reset: bool = False
