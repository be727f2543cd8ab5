"""Request and response bodies (pydantic); ORM models never leave the storage layer."""

from __future__ import annotations

import datetime as dt
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator


class Strict(BaseModel):
    """Unknown fields and wrong types are refused."""

    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True)


class Token(BaseModel):
    access_token: str
    token_type: str = "bearer"
    csrf_token: str | None = None


class LoginIn(Strict):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class UserOut(BaseModel):
    id: int
    username: str
    role: str
    active: bool = True


class UserIn(Strict):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=256)
    role: Literal["admin", "clinician"] = "clinician"


Side = Literal["left", "right", "both", "none"]
Sex = Literal["female", "male", "other", "unknown"]


class _PatientFields(Strict):
    """The patient fields shared by create and update, with their checks."""

    identifier: str | None = Field(default=None, max_length=64)
    birth_date: dt.date | None = None
    sex: Sex | None = None
    height_cm: float | None = Field(default=None, gt=30, lt=260)
    mass_kg: float | None = Field(default=None, gt=1, lt=400)
    affected_side: Side | None = None
    diagnosis: str | None = Field(default=None, max_length=500)
    notes: str | None = Field(default=None, max_length=5000)

    @field_validator("birth_date")
    @classmethod
    def _past(cls, v: dt.date | None) -> dt.date | None:
        if v is not None and v > dt.date.today():
            raise ValueError("birth date is in the future")
        return v


class PatientIn(_PatientFields):
    name: str = Field(min_length=1, max_length=200)


class PatientPatch(_PatientFields):
    name: str | None = Field(default=None, min_length=1, max_length=200)
    archived: bool | None = None


class PatientOut(BaseModel):
    id: int
    name: str
    identifier: str | None = None
    birth_date: dt.date | None = None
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


class SessionIn(Strict):
    device: DeviceSpec = Field(default_factory=DeviceSpec)
    sensor_placement: dict[str, str] | None = None
    notes: str | None = Field(default=None, max_length=5000)


class SessionOut(BaseModel):
    id: int
    patient_id: int
    state: str
    started_at: dt.datetime | None = None
    device: dict[str, Any] = {}
    notes: str | None = None
    live: dict[str, Any] | None = None
    trials: list[dict[str, Any]] = []
    calibrations: list[dict[str, Any]] = []


class TrialOut(BaseModel):
    id: int
    session_id: int
    state: str
    started_at: dt.datetime | None = None
    stopped_at: dt.datetime | None = None
    n_samples: int = 0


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


class ParameterCatalogueOut(BaseModel):
    groups: list[Literal["table6", "spatiotemporal", "symmetry"]]
    parameters: list[ParameterOut]
