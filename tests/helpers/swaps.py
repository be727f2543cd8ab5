"""Swapped-sensor recordings: the swaps issue 12 §5 names, applied to simulated walks."""

from __future__ import annotations

from gaitdash.core.segments import leg_sensors
from gaitdash.core.swaps import apply_swaps
from gaitdash.lab.simulate import simulate_walk

#: name -> pairs of sensors whose samples are exchanged
SWAPS: dict[str, tuple[tuple[str, str], ...]] = {}
for _side in ("right", "left"):
    _th, _sh, _ft = leg_sensors(_side)
    SWAPS[f"{_side}_thigh_shank"] = ((_th, _sh),)
    SWAPS[f"{_side}_shank_foot"] = ((_sh, _ft),)
for _seg in ("thigh", "shank", "foot"):
    SWAPS[f"left_right_{_seg}"] = ((f"right_{_seg}", f"left_{_seg}"),)
SWAPS["both_legs"] = tuple((f"right_{s}", f"left_{s}") for s in ("thigh", "shank", "foot"))

PRESETS = ("normal", "stiff_knee", "crouch")


def walk(preset: str = "normal", seed: int = 0, duration_s: float = 20.0, **kw):
    """A short simulated walk's recording (5 s standing, then walking)."""
    return simulate_walk(duration_s=duration_s, preset=preset, seed=seed, **kw).recording()


def swapped(recording, name: str):
    """The recording with the named swap applied (its columns permuted)."""
    return apply_swaps(recording, SWAPS[name])


def same_pairs(a, b) -> bool:
    """Whether two sets of pairs name the same exchanges (order-free)."""
    return {frozenset(p) for p in a} == {frozenset(p) for p in b}
