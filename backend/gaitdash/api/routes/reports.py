"""Reports and exports (issue 6): PDF, CSV zip, OpenSim files."""

from fastapi import APIRouter

router = APIRouter(prefix="/api", tags=["reports"])
