"""The parameter catalogue: what each summary parameter is, its label, unit and decimals;
the angle catalogue (names and signs of the joint angles), the calibration's length and the
text field limits the API checks (so the pages hold no copy of them).

Public like ``/api/health``: it describes the method and holds no patient data.
"""

from __future__ import annotations

from fastapi import APIRouter

from ...core.angle_catalogue import ANGLES
from ...core.calibration import CALIBRATION_WINDOW_S
from ...core.catalogue import CATALOGUE, GROUPS
from ...core.conditions import NOTE_MAX
from ...storage import limits
from ..schemas import AngleOut, LimitsOut, ParameterCatalogueOut, ParameterOut

router = APIRouter(prefix="/api", tags=["parameters"])


@router.get("/parameters", response_model=ParameterCatalogueOut)
def parameters() -> ParameterCatalogueOut:
    """Every parameter of an analysis summary (no login: no patient data)."""
    return ParameterCatalogueOut(
        groups=list(GROUPS),
        parameters=[ParameterOut(**p.to_dict(), heading=p.heading) for p in CATALOGUE],
        angles=[AngleOut(**a.to_dict()) for a in ANGLES],
        calibration_window_s=CALIBRATION_WINDOW_S,
        limits=LIMITS,
    )


#: the limits served (characters; ``password_min`` the shortest password)
LIMITS = LimitsOut(
    username=limits.USERNAME,
    password=limits.PASSWORD,
    password_min=limits.PASSWORD_MIN,
    patient_name=limits.PATIENT_NAME,
    identifier=limits.IDENTIFIER,
    diagnosis=limits.DIAGNOSIS,
    notes=limits.NOTES,
    reason=limits.REASON,
    trial_label=limits.TRIAL_LABEL,
    condition_note=NOTE_MAX,
)
