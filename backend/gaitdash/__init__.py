"""gaitdash: IMU-to-body alignment, joint angles and gait-cycle analysis for the clinic."""

__version__ = "0.1.0"
