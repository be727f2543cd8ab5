"""Acquisition, live fan-out, analysis and reports: no FastAPI here."""
