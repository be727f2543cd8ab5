"""The parameter catalogue: what each summary parameter is, its label, unit and decimals;
the angle catalogue (names and signs of the joint angles) and the calibration's length.

Public like ``/api/health``: it describes the method and holds no patient data.
"""

from __future__ import annotations

from fastapi import APIRouter

from ...core.angle_catalogue import ANGLES
from ...core.calibration import CALIBRATION_WINDOW_S
from ...core.catalogue import CATALOGUE, GROUPS
from ..schemas import AngleOut, ParameterCatalogueOut, ParameterOut

router = APIRouter(prefix="/api", tags=["parameters"])


@router.get("/parameters", response_model=ParameterCatalogueOut)
def parameters() -> ParameterCatalogueOut:
    """Every parameter of an analysis summary (no login: no patient data)."""
    return ParameterCatalogueOut(
        groups=list(GROUPS),
        parameters=[ParameterOut(**p.to_dict(), heading=p.heading) for p in CATALOGUE],
        angles=[AngleOut(**a.to_dict()) for a in ANGLES],
        calibration_window_s=CALIBRATION_WINDOW_S,
    )
