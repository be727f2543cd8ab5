"""Swapped-sensor recordings: named sensor swaps applied to simulated walks.

The swaps a clinician can make putting sensors on (thigh and shank, shank and foot of one
leg; one segment of both legs; both whole legs), as pairs of sensor names whose samples are
exchanged (:func:`gaitdash.core.swaps.apply_swaps`). Used by the swap tests and
``bench/swaps.py``.
"""

from __future__ import annotations

from ..core.recording import Recording
from ..core.segments import leg_sensors
from ..core.swaps import apply_swaps
from .simulate import simulate_walk

#: name -> pairs of sensors whose samples are exchanged
SWAPS: dict[str, tuple[tuple[str, str], ...]] = {}
for _side in ("right", "left"):
    _th, _sh, _ft = leg_sensors(_side)
    SWAPS[f"{_side}_thigh_shank"] = ((_th, _sh),)
    SWAPS[f"{_side}_shank_foot"] = ((_sh, _ft),)
for _seg in ("thigh", "shank", "foot"):
    SWAPS[f"left_right_{_seg}"] = ((f"right_{_seg}", f"left_{_seg}"),)
SWAPS["both_legs"] = tuple((f"right_{s}", f"left_{s}") for s in ("thigh", "shank", "foot"))

#: the simulator presets the swaps are tried on
PRESETS = ("normal", "stiff_knee", "crouch")


def walk(preset: str = "normal", seed: int = 0, duration_s: float = 20.0, **kw) -> Recording:
    """A short simulated walk's recording (5 s standing, then walking); ``kw`` as
    :func:`~gaitdash.lab.simulate.simulate_walk`'s."""
    return simulate_walk(duration_s=duration_s, preset=preset, seed=seed, **kw).recording()


def swapped(recording: Recording, name: str) -> Recording:
    """The recording with the named swap applied (its columns permuted)."""
    return apply_swaps(recording, SWAPS[name])


def same_pairs(a, b) -> bool:
    """Whether two sets of pairs name the same exchanges (order-free)."""
    return {frozenset(p) for p in a} == {frozenset(p) for p in b}
