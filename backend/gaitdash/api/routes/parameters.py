"""The parameter catalogue: what each summary parameter is, its label, unit and decimals.

Public like ``/api/health``: it describes the method and holds no patient data.
"""

from __future__ import annotations

from fastapi import APIRouter

from ...core.catalogue import CATALOGUE, GROUPS
from ..schemas import ParameterCatalogueOut, ParameterOut

router = APIRouter(prefix="/api", tags=["parameters"])


@router.get("/parameters", response_model=ParameterCatalogueOut)
def parameters() -> ParameterCatalogueOut:
    """Every parameter of an analysis summary (no login: no patient data)."""
    return ParameterCatalogueOut(
        groups=list(GROUPS),
        parameters=[ParameterOut(**p.to_dict(), heading=p.heading) for p in CATALOGUE],
    )
