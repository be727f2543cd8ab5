"""gaitdash: IMU-to-body alignment, joint angles and gait-cycle analysis for the clinic."""

#: the version, in this one place: pyproject.toml reads it (``dynamic = ["version"]``), and
#: so do the package metadata, ``gaitdash --version``, the API, reports and exports
__version__ = "0.2.0"
