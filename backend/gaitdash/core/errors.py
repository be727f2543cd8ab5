"""Errors of the core, worded for the clinician who will read them."""

from ..errors import GaitdashError


class CoreError(GaitdashError):
    """Base of every error the core raises on bad input (the API: 422)."""

    status, kind = 422, "unprocessable"


class RecordingError(CoreError):
    """A recording is malformed: missing sensor, bad time axis, bad quaternion."""


class CalibrationError(CoreError):
    """The calibration window cannot be used.

    Too short, gaps, the subject moved, or the pelvis was not upright."""

    def __init__(self, message: str, spread_deg: dict[str, float] | None = None):
        super().__init__(message)
        self.spread_deg = dict(spread_deg or {})


class AnalysisError(CoreError):
    """Angles, events or cycles cannot be computed from the data given."""
