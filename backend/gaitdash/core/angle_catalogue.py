"""The angle catalogue: every joint angle the product shows, named and signed once (pure data).

One :class:`Angle` per joint angle of :data:`gaitdash.core.segments.JOINT_ANGLES` (hip, knee,
ankle x sagittal, frontal, transverse), in that order: its name in the columns
(``{side}_{id}``), the clinical name, the unit, what a positive and a negative value mean
(method.md "Signs": the right leg's as the formulas give them, the left leg mirrored so that
both read alike), the chart title of the reports, and its place in a Vicon Plug-in Gait C3D
file: the point (``{L|R}{Joint}Angles``), the component (X, Y, Z) and the sign that turns
gaitdash's value into Plug-in Gait's (-1 where Plug-in Gait calls the other direction
positive: the frontal plane, adduction / varus / inversion positive).

Read by ``GET /api/parameters`` (``angles``), the browser's chart captions, the PDF charts
and the C3D writer (:mod:`gaitdash.formats.c3dfile`). Nothing here changes a computed number.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

from .segments import JOINT_ANGLES

Plane = Literal["sagittal", "frontal", "transverse"]
PLANES: tuple[Plane, ...] = ("sagittal", "frontal", "transverse")
JOINTS = ("hip", "knee", "ankle")


@dataclass(frozen=True)
class Angle:
    """One joint angle, degrees, as gaitdash computes it (both sides share the sign)."""

    id: str  #: the column name without the side: ``knee_abduction``
    joint: str  #: "hip", "knee", "ankle"
    plane: Plane
    label: str  #: clinical name: "Knee abduction / adduction"
    unit: str  #: "deg"
    positive: str  #: what a positive value means: "abduction (valgus)"
    negative: str  #: what a negative value means: "adduction (varus)"
    title: str  #: the reports' chart title, short enough for a third of A4
    short: str  #: a bar or column label (the Movement Analysis Profile): "Knee abd"
    pig_component: Literal["X", "Y", "Z"]  #: its component of the Plug-in Gait point
    pig_sign: float  #: Plug-in Gait value = pig_sign * gaitdash value (1.0 or -1.0)
    pig_positive: str  #: what a positive Plug-in Gait value means

    @property
    def signs(self) -> str:
        """The sign convention in words: "abduction (valgus) +, adduction (varus) −"."""
        return f"{self.positive} +, {self.negative} −"

    def pig_point(self, side: str) -> str:
        """The Plug-in Gait point label of this angle's joint: ``RKneeAngles``."""
        return f"{side[0].upper()}{self.joint.capitalize()}Angles"

    def to_dict(self) -> dict:
        return {**asdict(self), "signs": self.signs}


def _angle(
    joint: str,
    name: str,
    plane: Plane,
    label: str,
    positive: str,
    negative: str,
    title: str,
    short: str,
    pig_sign: float,
    pig_positive: str,
) -> Angle:
    return Angle(
        id=f"{joint}_{name}",
        joint=joint,
        plane=plane,
        label=label,
        unit="deg",
        positive=positive,
        negative=negative,
        title=title,
        short=short,
        pig_component="XYZ"[PLANES.index(plane)],  # type: ignore[arg-type]
        pig_sign=pig_sign,
        pig_positive=pig_positive,
    )


#: every joint angle, in the order of ``JOINT_ANGLES`` (joint by joint: sagittal, frontal,
#: transverse). Plug-in Gait: flexion, dorsiflexion and internal rotation positive as ours;
#: its frontal plane is adduction (knee: varus, ankle: inversion) positive, ours abduction
#: (knee: valgus, ankle: eversion), so the frontal angles change sign.
ANGLES: tuple[Angle, ...] = (
    _angle(
        "hip",
        "flexion",
        "sagittal",
        "Hip flexion / extension",
        "flexion",
        "extension",
        "Hip flexion (+) / extension",
        "Hip flex",
        1.0,
        "flexion",
    ),
    _angle(
        "hip",
        "abduction",
        "frontal",
        "Hip abduction / adduction",
        "abduction",
        "adduction",
        "Hip abduction (+) / adduction",
        "Hip abd",
        -1.0,
        "adduction",
    ),
    _angle(
        "hip",
        "internal_rotation",
        "transverse",
        "Hip internal / external rotation",
        "internal rotation",
        "external rotation",
        "Hip internal (+) / external rot.",
        "Hip rot",
        1.0,
        "internal rotation",
    ),
    _angle(
        "knee",
        "flexion",
        "sagittal",
        "Knee flexion / extension",
        "flexion",
        "extension",
        "Knee flexion (+) / extension",
        "Knee flex",
        1.0,
        "flexion",
    ),
    _angle(
        "knee",
        "abduction",
        "frontal",
        "Knee abduction / adduction",
        "abduction (valgus)",
        "adduction (varus)",
        "Knee abd. (valgus) (+) / add.",
        "Knee abd",
        -1.0,
        "adduction (varus)",
    ),
    _angle(
        "knee",
        "internal_rotation",
        "transverse",
        "Knee internal / external rotation",
        "internal rotation",
        "external rotation",
        "Knee internal (+) / external rot.",
        "Knee rot",
        1.0,
        "internal rotation",
    ),
    _angle(
        "ankle",
        "dorsiflexion",
        "sagittal",
        "Ankle dorsiflexion / plantarflexion",
        "dorsiflexion",
        "plantarflexion",
        "Ankle dorsi (+) / plantarflexion",
        "Ankle dors",
        1.0,
        "dorsiflexion",
    ),
    _angle(
        "ankle",
        "eversion",
        "frontal",
        "Ankle eversion / inversion",
        "eversion",
        "inversion",
        "Ankle eversion (+) / inversion",
        "Ankle ev",
        -1.0,
        "inversion",
    ),
    _angle(
        "ankle",
        "internal_rotation",
        "transverse",
        "Ankle internal / external rotation",
        "internal rotation (toes in)",
        "external rotation (toes out)",
        "Ankle internal (+) / external rot.",
        "Ankle rot",
        1.0,
        "internal rotation",
    ),
)
BY_ID: dict[str, Angle] = {a.id: a for a in ANGLES}
#: (joint, plane) -> the angle
BY_PLANE: dict[tuple[str, str], Angle] = {(a.joint, a.plane): a for a in ANGLES}


def angle(aid: str) -> Angle:
    """The angle with this id (``knee_flexion``; KeyError names it when unknown)."""
    try:
        return BY_ID[aid]
    except KeyError:
        raise KeyError(f"no angle {aid!r} in the catalogue") from None


if [a.id for a in ANGLES] != [f"{j}_{n}" for j, n in JOINT_ANGLES]:  # pragma: no cover
    raise RuntimeError("angle catalogue: not the angles of segments.JOINT_ANGLES, in order")
