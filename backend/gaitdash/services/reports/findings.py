"""The report's findings block (PDF): the swapped-sensor check and the turns of the walk, in
words. A separate module so that the session report calls it with one line."""

from __future__ import annotations

from collections import Counter

from ...core.summary import AnalysisSummary
from .layout import P, fmt

__all__ = ["findings_story", "recording_lines", "swap_lines", "turn_lines"]

#: how the swapped-sensor warnings of a summary begin (they have lines of their own)
SWAP_WARNING = "Sensors probably swapped"


def _sensor(name: str) -> str:
    return name.replace("_", " ")


def swap_lines(summary: AnalysisSummary) -> list[str]:
    """The swapped-sensor check in sentences: each likely swap with its confidence and
    evidence, the correction the analysis applied, or that none was seen (or checked)."""
    sw = summary.sensor_swaps
    if sw is None:
        return ["Sensor check: not done (this analysis was stored before the check existed)."]
    out: list[str] = []
    for f in sw.findings:
        out.append(
            f"WARNING: sensors probably swapped: {f.label} ({100 * f.confidence:.0f} % "
            f"confidence). {f.evidence} Check the sensors; if they were swapped, the results "
            "page can swap them and recompute."
        )
    if sw.applied:
        pairs = ", ".join(
            f"{_sensor(k)} from the {_sensor(v)} sensor" for k, v in sw.applied.items()
        )
        out.append(f"Swap correction applied by the clinician: {pairs}.")
    if not sw.findings:
        out.append(
            "Sensor check: no sign of swapped sensors."
            if sw.checked
            else f"Sensor check: not possible ({sw.note or 'the walk was too short'})."
        )
    return out


def recording_lines(summary: AnalysisSummary) -> list[str]:
    """The analysis's other warnings (missing samples and their likely cause, optional steps
    that could not run), one sentence each, marked as warnings."""
    return [f"WARNING: {w}" for w in summary.warnings if not str(w).startswith(SWAP_WARNING)]


def turn_lines(summary: AnalysisSummary) -> list[str]:
    """The turns: how many, each one's angle and start-end time, and the cycles rejected for
    overlapping one (the clinician may take them back in)."""
    turns = summary.turns
    if not turns:
        out = ["Turns: none detected."]
    else:
        each = "; ".join(
            f"{i}: {fmt(abs(t.angle_deg) if t.angle_deg is not None else None, 0)}° "
            f"{'left' if (t.angle_deg or 0) > 0 else 'right'}, "
            f"{fmt(t.start_s, 1)}–{fmt(t.end_s, 1)} s"
            for i, t in enumerate(turns, 1)
        )
        out = [f"Turns: {len(turns)} ({each}; times from the start of the calibration)."]
    rejected = []
    for side in ("right", "left"):
        if side in summary.sides:
            n = Counter(r.reason for r in summary.sides[side].rejections).get("turn", 0)
            rejected.append(f"{side} {n}")
    if rejected:
        out.append(
            "Cycles rejected for overlapping a turn: " + ", ".join(rejected) + " (a choice, "
            "not a physiological rejection: the clinician may keep them on the results page)."
        )
    return out


def findings_story(trials: list[tuple[str, AnalysisSummary]], st: dict) -> list:
    """The "Sensor check and turns" section: a heading, then per walk (``(name, summary)``,
    e.g. ``("Walk 2", ...)``; a name of "" for a single walk) one paragraph per sentence.
    Each walk has its own check: sensors can be swapped between two walks of a visit."""
    story: list = [P("Sensor check and turns", st["h2"])]
    for name, summary in trials:
        lead = f"{name}: " if name else ""
        for line in [*recording_lines(summary), *swap_lines(summary)]:
            warn = line.startswith("WARNING")
            story.append(P(lead + line, st["base"] if warn else st["small"]))
        for line in turn_lines(summary):
            story.append(P(lead + line, st["small"]))
    if len(story) == 1:
        story.append(P("No walk of this report has a stored analysis to check.", st["small"]))
    return story
