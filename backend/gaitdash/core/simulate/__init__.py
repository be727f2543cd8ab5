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

Import from here (``from gaitdash.core.simulate import simulate_walk``): every public name
of the modules is re-exported.
"""

from .body import (
    BODY_FROM_ANATOMICAL,
    WINTER_LENGTH_FRACTIONS,
    BodyDimensions,
    anatomical_frames_from_angles,
    body_dimensions,
    body_orientations_from_angles,
    chain_points,
    joint_rotation,
)
from .drive import heading_profile_deg
from .imu import GRAVITY_M_S2
from .motion import FLAT_FOOT_AMPLITUDE, FOOT_FLAT_PHASES
from .patterns import NORMAL_TOE_OFF, PRESETS, GaitPattern, gait_pattern
from .sensors import REALISTIC_IMU_NOISE, paper_mountings, random_mountings
from .stream import GaitStream, ImuChunk, join_chunks, slice_chunk, take_samples
from .truth import kinematic_stride_length_m, stride_truth
from .walk import SimulatedWalk, SimulationSettings, simulate_walk, simulated_strides

__all__ = [
    "BODY_FROM_ANATOMICAL",
    "FLAT_FOOT_AMPLITUDE",
    "FOOT_FLAT_PHASES",
    "GRAVITY_M_S2",
    "NORMAL_TOE_OFF",
    "PRESETS",
    "REALISTIC_IMU_NOISE",
    "WINTER_LENGTH_FRACTIONS",
    "BodyDimensions",
    "GaitPattern",
    "GaitStream",
    "ImuChunk",
    "SimulatedWalk",
    "SimulationSettings",
    "anatomical_frames_from_angles",
    "body_dimensions",
    "body_orientations_from_angles",
    "chain_points",
    "gait_pattern",
    "heading_profile_deg",
    "join_chunks",
    "joint_rotation",
    "kinematic_stride_length_m",
    "paper_mountings",
    "random_mountings",
    "simulate_walk",
    "simulated_strides",
    "slice_chunk",
    "stride_truth",
    "take_samples",
]
