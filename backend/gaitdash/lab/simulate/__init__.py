"""Gait simulator: pelvis and both legs walking, seen through IMUs with known mountings.

The embedded data source of gaitdash and the ground truth of its tests. Joint angles are
imposed (typical curves over the gait cycle), turned into segment orientations through the
same joint coordinate systems the analysis uses, then into sensor orientations through a
mounting rotation per sensor, with optional noise, slow heading drift and random quaternion
sign flips. The truth (angles, heel strikes, toe offs) comes back with the samples.

The modules, each importing only those above it:

- :mod:`.patterns`: the typical curves (Schwartz et al. 2008), presets, Fourier fits;
- :mod:`.drive`: gait phase (stride timing), walking amplitude and heading (turns) over time;
- :mod:`.body`: joint angles to segment frames, segment lengths, sole and leg chain;
- :mod:`.sensors`: mountings and the sensors' noise and bias;
- :mod:`.motion`: the pose of every sample, its velocities, the foot-driven pelvis;
- :mod:`.imu`: orientation, gyroscope and accelerometer of every sensor;
- :mod:`.truth`: true stride length, speed and clearance;
- :mod:`.walk`: :func:`simulate_walk`, :class:`SimulationSettings`, :class:`SimulatedWalk`;
- :mod:`.stream`: :class:`GaitStream` (the live simulator), :class:`ImuChunk` and helpers.

Import from here (``from gaitdash.lab.simulate import simulate_walk``): the package root
lists what the package's users import (the server's simulator device, the commands, the
tests and benches); everything else is imported from its module
(``from gaitdash.lab.simulate.stream import ImuChunk``).
"""

from .body import BODY_FROM_ANATOMICAL, body_dimensions, body_orientations_from_angles
from .drive import heading_profile_deg
from .patterns import PRESETS, gait_pattern
from .sensors import REALISTIC_IMU_NOISE, paper_mountings, random_mountings
from .stream import GaitStream, join_chunks, take_samples
from .truth import kinematic_stride_length_m
from .walk import SimulationSettings, simulate_walk, simulated_strides

__all__ = [
    "BODY_FROM_ANATOMICAL",
    "PRESETS",
    "REALISTIC_IMU_NOISE",
    "GaitStream",
    "SimulationSettings",
    "body_dimensions",
    "body_orientations_from_angles",
    "gait_pattern",
    "heading_profile_deg",
    "join_chunks",
    "kinematic_stride_length_m",
    "paper_mountings",
    "random_mountings",
    "simulate_walk",
    "simulated_strides",
    "take_samples",
]
