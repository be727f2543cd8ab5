"""The Gait Profile Score blocks of the reports (Baker et al. 2009): the session report's GVS
and GPS table with the Movement Analysis Profile chart, and the comparison report's GPS of
both sessions and its change. Scores from :func:`gaitdash.services.normative.gait_profile`.
"""

from __future__ import annotations

from .. import normative
from .charts import MAP_LABEL, map_chart
from .data import SessionData
from .layout import P, fmt, side_text, table

__all__ = ["gps_block", "gps_change", "gps_change_block"]


def gps_block(st, width: float, ref: normative.Reference, curves: dict) -> list:
    """The Gait Profile Score table and the Movement Analysis Profile chart (Baker 2009)."""
    from reportlab.lib.units import mm
    from reportlab.platypus import KeepTogether

    gp = normative.gait_profile(ref, curves)
    sides = [sd for sd in ("right", "left") if sd in gp["gvs"]]
    if not sides or gp["overall"] is None:
        return []
    loo = gp["reference"]["loo"]

    def ref_cell(stats):
        return f"{stats['mean']:.1f} ± {stats['sd']:.1f}" if stats else "–"

    rows = [["", *[MAP_LABEL.get(v, v) for v in gp["variables"]], "GPS"]]
    for sd in sides:
        rows.append(
            [
                side_text(sd),
                *[fmt(gp["gvs"][sd].get(v)) for v in gp["variables"]],
                fmt(gp["gps"][sd]),
            ]
        )
    if loo:
        rows.append(
            [
                "Reference (LOO)",
                *[ref_cell(loo["gvs"].get(v)) for v in gp["variables"]],
                ref_cell(loo["gps_side"]),
            ]
        )
    n = len(gp["variables"]) + 1
    first = 28 * mm
    table_ = table(rows, [first] + [(width - first) / n] * n, st, zebra=True)
    note = (
        f"Gait Variable Scores (GVS: RMS over the cycle of patient mean minus reference mean) "
        f"and Gait Profile Score (GPS: RMS of the GVS), degrees (Baker et al. 2009, Gait "
        f"Posture 30:265-269); overall GPS (both sides) {fmt(gp['overall'])}. Against "
        f"{gp['reference']['caption']}. Variables: the {len(gp['variables'])} of Baker's nine "
        "that gaitdash measures (no pelvic angles, no foot progression), so not comparable "
        "with a nine-variable laboratory GPS. "
    )
    if loo:
        g = loo["gps"]
        note += (
            f"Reference row: the reference subjects' own GVS and per-side GPS, mean ± SD, "
            f"{loo['method']}; their overall GPS {g['mean']:.1f} ± {g['sd']:.1f} "
            f"(n = {g['n']}). Chart: bars right (black) and left (grey), grey box the "
            "reference mean ± 1 SD."
        )
    else:
        note += gp["reference"]["loo_note"]
    return [
        KeepTogether(
            [
                P("Gait Profile Score and Movement Analysis Profile", st["h2"]),
                table_,
                map_chart(width * 0.75, 120, gp),
                P(note, st["small"]),
            ]
        )
    ]


def gps_change(a: SessionData, b: SessionData) -> dict:
    """GPS of both sessions against A's reference and the change B - A (per side, overall)."""
    ga = normative.gait_profile(a.reference, a.curves)
    gb = normative.gait_profile(a.reference, b.curves)
    out = {}
    for key in ("right", "left", "overall"):
        va = ga["overall"] if key == "overall" else ga["gps"].get(key)
        vb = gb["overall"] if key == "overall" else gb["gps"].get(key)
        out[key] = {
            "a": va,
            "b": vb,
            "change": None if va is None or vb is None else round(vb - va, 2),
        }
    return {"gps": out, "variables": ga["variables"], "reference": ga["reference"]}


def gps_change_block(st, width: float, a: SessionData, b: SessionData) -> list:
    """The Gait Profile Score of A and B and its change (a small table and its note)."""
    from reportlab.lib.units import mm

    ch = gps_change(a, b)
    rows = [["Gait Profile Score (deg)", "A", "B", "Change B − A"]]
    for key, d in ch["gps"].items():
        if d["a"] is None and d["b"] is None:
            continue
        change = "–" if d["change"] is None else f"{d['change']:+.1f}"
        rows.append([key, fmt(d["a"]), fmt(d["b"]), change])
    if len(rows) == 1:
        return []
    loo = ch["reference"]["loo"]
    note = (
        "GPS: RMS of the Gait Variable Scores (RMS over the cycle of the mean curve minus the "
        f"reference mean; Baker et al. 2009) of {', '.join(ch['variables'])}, both sessions "
        f"against {ch['reference']['caption']}. A decrease is closer to the reference."
    )
    if loo:
        note += (
            f" The reference subjects' own (leave-one-out) GPS: {loo['gps']['mean']:.1f} ± "
            f"{loo['gps']['sd']:.1f}."
        )
    return [
        P("Gait Profile Score (B − A)", st["h2"]),
        table(rows, [52 * mm, 30 * mm, 30 * mm, width - 112 * mm], st, zebra=True),
        P(note, st["small"]),
    ]
