from fastapi import APIRouter, Request

from ..schemas import HealthOut

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", response_model=HealthOut)
def health(request: Request) -> HealthOut:
    """Liveness, without login; and the clinic's time zone (``GAITDASH_TIME_ZONE``, default
    the server's), in which the pages show times, as the PDFs do."""
    settings = request.app.state.gaitdash.settings
    return HealthOut(status="ok", time_zone=settings.clinic_zone_name())
