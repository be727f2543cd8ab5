from fastapi import APIRouter, Request

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(request: Request) -> dict:
    """Liveness, without login; and the clinic's time zone (``GAITDASH_TIME_ZONE``, default
    the server's), in which the pages show times, as the PDFs do."""
    settings = request.app.state.gaitdash.settings
    return {"status": "ok", "time_zone": settings.clinic_zone_name()}
