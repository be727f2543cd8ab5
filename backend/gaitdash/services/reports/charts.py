"""The report charts, drawn as reportlab vector graphics: one joint angle (degrees) over the
gait cycle (0..100 %) with the normal band, and the 3 x 3 grid of hip, knee and ankle in the
sagittal, frontal and transverse planes that both reports show.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...core.angle_catalogue import ANGLES, BY_PLANE, JOINTS, PLANES
from .layout import P, fonts

__all__ = [
    "ANGLE_TITLE",
    "IMU_PLANE_NOTE",
    "JOINTS",
    "LINE_STYLES",
    "PLANES",
    "PLANE_ANGLE",
    "curve_chart",
    "kinematics_grid",
    "legend_drawing",
]

#: (joint, plane) -> angle id, and angle id -> chart title: the angle catalogue's
PLANE_ANGLE = {key: a.id for key, a in BY_PLANE.items()}
ANGLE_TITLE = {a.id: a.title for a in ANGLES}
IMU_PLANE_NOTE = (
    "Frontal and transverse planes are less reliable with IMUs than the sagittal "
    "plane (small ranges, sensitive to the calibration and to soft-tissue motion): "
    "interpret them with care."
)

LINE_STYLES = {"right": None, "left": (3, 2)}  #: solid vs dashed: readable in black and white


def _nice_range(lo: float, hi: float) -> tuple[float, float, float]:
    if not np.isfinite(lo) or not np.isfinite(hi):
        lo, hi = -10.0, 10.0
    if hi - lo < 10:
        mid = 0.5 * (hi + lo)
        lo, hi = mid - 5, mid + 5
    span = hi - lo
    step = next(s for s in (5, 10, 20, 30, 50, 100) if span / s <= 6)
    return float(np.floor(lo / step) * step), float(np.ceil(hi / step) * step), float(step)


def curve_chart(
    width: float,
    height: float,
    title: str,
    series: list[dict],
    band=None,
    band_label: str | None = None,
    toe_off: Sequence[tuple[float | None, object]] = (),
    note: str | None = None,
):
    """One chart (a reportlab Drawing): the grey normal band, then for each series its mean
    (thick) and mean +/- SD (thin) in its dash pattern, vertical toe-off lines.

    ``series``: [{"mean": [101], "sd": [101], "dash": None | (on, off)}].
    """
    from reportlab.graphics.shapes import Drawing, Line, Polygon, PolyLine, Rect, String
    from reportlab.lib import colors

    reg, bold = fonts()
    d = Drawing(width, height)
    notes = [n for n in (note or "").split("; ") if n]
    left, right, bottom, top = 20.0, 4.0, 10.0, 14.0 + 7 * len(notes)
    pw, ph = width - left - right, height - bottom - top
    x = np.arange(101, dtype=float)
    values = []
    for s in series:
        m = np.asarray([np.nan if v is None else v for v in s["mean"]], float)
        sd = np.asarray([np.nan if v is None else v for v in (s.get("sd") or [0] * 101)], float)
        s["_m"], s["_sd"] = m, np.nan_to_num(sd)
        values += [m - s["_sd"], m + s["_sd"]]
    if band is not None:
        values += [band.lower, band.upper]
    allv = np.concatenate(values) if values else np.array([np.nan])
    allv = allv[np.isfinite(allv)]
    y0, y1, step = _nice_range(*(allv.min(), allv.max()) if allv.size else (np.nan, np.nan))

    def X(v):
        return left + pw * v / 100.0

    def Y(v):
        return bottom + ph * (v - y0) / (y1 - y0)

    d.add(String(left, height - 9, title, fontName=bold, fontSize=7.5))
    for k, line in enumerate(notes):
        d.add(
            String(
                left,
                height - 16 - 7 * k,
                line,
                fontName=reg,
                fontSize=6,
                fillColor=colors.Color(0.25, 0.25, 0.25),
            )
        )
    if band is not None:
        pts = [c for i in range(101) for c in (X(x[i]), Y(band.upper[i]))]
        pts += [c for i in range(100, -1, -1) for c in (X(x[i]), Y(band.lower[i]))]
        d.add(
            Polygon(pts, fillColor=colors.Color(0.82, 0.82, 0.82), strokeColor=None, strokeWidth=0)
        )
    # grid and axes
    _grid(d, left, pw, Y, y0, y1, step, reg)
    if y0 < 0 < y1:
        d.add(Line(left, Y(0), left + pw, Y(0), strokeColor=colors.grey, strokeWidth=0.5))
    for p in range(0, 101, 20):
        d.add(String(X(p), bottom - 7, f"{p}", fontName=reg, fontSize=5.5, textAnchor="middle"))
    d.add(Rect(left, bottom, pw, ph, fillColor=None, strokeColor=colors.black, strokeWidth=0.5))
    for pct, dash in toe_off:
        if pct is not None and 0 < pct < 100:
            d.add(
                Line(
                    X(pct),
                    bottom,
                    X(pct),
                    bottom + ph,
                    strokeColor=colors.Color(0.35, 0.35, 0.35),
                    strokeWidth=0.6,
                    strokeDashArray=dash,
                )
            )
    for s in series:
        m, sd, dash = s["_m"], s["_sd"], s.get("dash")
        for arr, w in ((m, 1.3), (m - sd, 0.45), (m + sd, 0.45)):
            ok = np.isfinite(arr)
            if ok.sum() < 2:
                continue
            pts = [c for i in np.flatnonzero(ok) for c in (X(x[i]), Y(float(arr[i])))]
            d.add(PolyLine(pts, strokeColor=colors.black, strokeWidth=w, strokeDashArray=dash))
    if band_label:
        d.add(
            String(
                left + 2,
                bottom + ph - 7,
                band_label,
                fontName=reg,
                fontSize=5.5,
                fillColor=colors.Color(0.3, 0.3, 0.3),
            )
        )
    return d


def legend_drawing(width: float, items: list[tuple[str, object, str]]):
    """A legend row: (label, dash, kind) with kind 'line' | 'band' | 'toeoff'."""
    from reportlab.graphics.shapes import Drawing, Line, Rect, String
    from reportlab.lib import colors

    reg, _ = fonts()
    d = Drawing(width, 14)
    x = 0.0
    for label, dash, kind in items:
        if kind == "band":
            d.add(Rect(x, 3, 18, 8, fillColor=colors.Color(0.82, 0.82, 0.82), strokeColor=None))
        elif kind == "toeoff":
            d.add(
                Line(
                    x + 9,
                    1,
                    x + 9,
                    13,
                    strokeColor=colors.Color(0.35, 0.35, 0.35),
                    strokeWidth=0.6,
                    strokeDashArray=dash,
                )
            )
        else:
            d.add(
                Line(
                    x, 7, x + 18, 7, strokeColor=colors.black, strokeWidth=1.3, strokeDashArray=dash
                )
            )
        d.add(String(x + 22, 4, label, fontName=reg, fontSize=7))
        from reportlab.pdfbase.pdfmetrics import stringWidth

        x += 22 + stringWidth(label, reg, 7) + 14
    return d


def kinematics_grid(
    st, width: float, band_of, note_ref: str, series_of, toe_offs, legend_items
) -> list:
    """The kinematics block of a report: legend, note, the 3 x 3 charts, the IMU plane note.

    ``band_of(angle)`` gives (normal band or None, band note); ``series_of(angle)`` the
    series of :func:`curve_chart`; ``toe_offs`` the (toe off %, dash) lines; ``st`` the
    paragraph styles and ``width`` the frame width (points).
    """
    from reportlab.platypus import Table, TableStyle

    cw, ch = width / 3.0, 178.0
    rows = []
    for joint in JOINTS:
        row = []
        for plane in PLANES:
            angle = PLANE_ANGLE[(joint, plane)]
            band, band_note = band_of(angle)
            note = "less reliable with IMUs (see note below)" if plane != "sagittal" else None
            if band is None:
                note = (note + "; " if note else "") + "no normal band for this angle"
            elif band_note:
                note = (note + "; " if note else "") + band_note
            row.append(
                curve_chart(
                    cw - 4, ch, ANGLE_TITLE[angle], series_of(angle), band, None, toe_offs, note
                )
            )
        rows.append(row)
    t = Table(rows, colWidths=[cw] * 3, rowHeights=[ch + 4] * 3, hAlign="LEFT")
    t.setStyle(
        TableStyle(
            [
                ("LEFTPADDING", (0, 0), (-1, -1), 0),
                ("RIGHTPADDING", (0, 0), (-1, -1), 0),
                ("TOPPADDING", (0, 0), (-1, -1), 0),
                ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
            ]
        )
    )
    return [
        legend_drawing(width, legend_items),
        P(note_ref, st["small"]),
        t,
        P(IMU_PLANE_NOTE, st["small"]),
    ]


#: short labels of the GPS variables for the MAP chart: the angle catalogue's
MAP_LABEL = {a.id: a.short for a in ANGLES}


def map_chart(width: float, height: float, profile: dict):
    """Movement Analysis Profile (Baker et al. 2009): one group of bars per variable, then the
    GPS: right (black) and left (grey) GVS in degrees; behind each group, the reference
    subjects' own leave-one-out mean ± 1 SD (light box, line at the mean) where known.

    ``profile``: :func:`gaitdash.services.normative.gait_profile`.
    """
    from reportlab.graphics.shapes import Drawing, Line, Rect, String
    from reportlab.lib import colors

    reg, _ = fonts()
    d = Drawing(width, height)
    sides = [s for s in ("right", "left") if s in profile["gvs"]]
    loo = profile["reference"].get("loo") or {}
    groups = [(v, MAP_LABEL.get(v, v)) for v in profile["variables"]] + [("_gps", "GPS")]

    def value(side, key):
        return profile["gps"].get(side) if key == "_gps" else profile["gvs"][side].get(key)

    def ref_stats(key):
        return loo.get("gps_side") if key == "_gps" else (loo.get("gvs") or {}).get(key)

    vals = [value(s, k) or 0.0 for s in sides for k, _ in groups]
    vals += [(r["mean"] + r["sd"]) for k, _ in groups if (r := ref_stats(k))]
    top_v = max([5.0, *vals])
    step = next(s for s in (1, 2, 5, 10, 20, 50) if top_v / s <= 6)
    y1 = float(np.ceil(top_v / step) * step)
    left, right, bottom, top = 20.0, 4.0, 14.0, 6.0
    pw, ph = width - left - right, height - bottom - top

    def Y(v):
        return bottom + ph * min(v, y1) / y1

    _grid(d, left, pw, Y, 0.0, y1, step, reg)
    gw = pw / len(groups)
    bw = gw * 0.7 / max(1, len(sides))
    for g, (key, label) in enumerate(groups):
        x0 = left + g * gw
        r = ref_stats(key)
        if r:
            lo, hi = max(0.0, r["mean"] - r["sd"]), r["mean"] + r["sd"]
            d.add(
                Rect(
                    x0 + gw * 0.1,
                    Y(lo),
                    gw * 0.8,
                    Y(hi) - Y(lo),
                    strokeColor=None,
                    fillColor=colors.Color(0.88, 0.88, 0.88),
                )
            )
            d.add(
                Line(
                    x0 + gw * 0.1,
                    Y(r["mean"]),
                    x0 + gw * 0.9,
                    Y(r["mean"]),
                    strokeColor=colors.Color(0.5, 0.5, 0.5),
                    strokeWidth=0.6,
                )
            )
        for k, side in enumerate(sides):
            x = value(side, key)
            if x is None:
                continue
            fill = colors.black if side == "right" else colors.Color(0.55, 0.55, 0.55)
            d.add(
                Rect(
                    x0 + gw * 0.15 + k * bw,
                    bottom,
                    bw * 0.9,
                    Y(x) - bottom,
                    fillColor=fill,
                    strokeColor=colors.black,
                    strokeWidth=0.3,
                )
            )
        d.add(String(x0 + gw / 2, bottom - 8, label, fontName=reg, fontSize=6, textAnchor="middle"))
    d.add(Rect(left, bottom, pw, ph, fillColor=None, strokeColor=colors.black, strokeWidth=0.5))
    return d


def _grid(d, left: float, pw: float, Y, y0: float, y1: float, step: float, font: str) -> None:
    """Horizontal grid lines with their labels every ``step`` from ``y0`` to ``y1`` (data
    units; ``Y`` maps them to the drawing), left of the plot at ``left``, ``pw`` wide."""
    from reportlab.graphics.shapes import Line, String
    from reportlab.lib import colors

    v = y0
    while v <= y1 + 1e-9:
        d.add(
            Line(
                left,
                Y(v),
                left + pw,
                Y(v),
                strokeColor=colors.Color(0.85, 0.85, 0.85),
                strokeWidth=0.3,
            )
        )
        d.add(String(left - 2, Y(v) - 2, f"{v:g}", fontName=font, fontSize=5.5, textAnchor="end"))
        v += step
