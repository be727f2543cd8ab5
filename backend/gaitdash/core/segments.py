"""Names of sensors, sides and angles: the vocabulary of `method.md`."""

SIDES = ("right", "left")
LEG_SEGMENTS = ("thigh", "shank", "foot")
PELVIS = "pelvis"
SENSORS = (PELVIS, *(f"{side}_{seg}" for side in SIDES for seg in LEG_SEGMENTS))

#: (joint, plane-angle) pairs in output order; ankle internal rotation is our documented extension.
JOINT_ANGLES = (
    ("hip", "flexion"),
    ("hip", "abduction"),
    ("hip", "internal_rotation"),
    ("knee", "flexion"),
    ("knee", "abduction"),
    ("knee", "internal_rotation"),
    ("ankle", "dorsiflexion"),
    ("ankle", "eversion"),
    ("ankle", "internal_rotation"),
)


def leg_sensors(side: str) -> tuple[str, str, str]:
    """The thigh, shank and foot sensor names of one side."""
    return tuple(f"{side}_{seg}" for seg in LEG_SEGMENTS)  # type: ignore[return-value]


def angle_columns(side: str) -> list[str]:
    """Angle column names of one side, e.g. ``right_hip_flexion``."""
    return [f"{side}_{joint}_{name}" for joint, name in JOINT_ANGLES]


def analysable_sides(sensors) -> list[str]:
    """Sides whose thigh, shank and foot sensors are all present (pelvis required separately)."""
    present = set(sensors)
    return [s for s in SIDES if all(n in present for n in leg_sensors(s))]
