"""The repositories (step 1 of the split: the old module moved whole into ``samples``)."""

from .samples import (
    RAW_SIGNALS,
    AnalysisRepo,
    AuditRepo,
    CalibrationRepo,
    PatientRepo,
    Samples,
    SessionRepo,
    TrialRepo,
    UserRepo,
)

__all__ = [
    "RAW_SIGNALS",
    "AnalysisRepo",
    "AuditRepo",
    "CalibrationRepo",
    "PatientRepo",
    "Samples",
    "SessionRepo",
    "TrialRepo",
    "UserRepo",
]
