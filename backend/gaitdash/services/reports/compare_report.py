"""The comparison report (PDF) of two sessions of one patient: the parameter changes
(B - A; degrees, seconds, %) and the curves of both overlaid per side (A solid, B dashed).
Each session is its pooled analysis (the walks that count, named in the header).
"""

from __future__ import annotations

import io
from datetime import UTC, datetime

from ...core import catalogue
from ..errors import Conflict
from .charts import kinematics_grid
from .data import SessionData
from .layout import P, clock_text, document, fmt_msd, local_zone, side_text, styles, table

__all__ = ["COMPARED", "compare_pdf"]

#: the spatio-temporal parameters (catalogue ids) compared, before the Table 6 ones
COMPARED = ("cadence_steps_per_min", "stride_time_s", "stance_percent", "swing_percent")


def compare_pdf(a: SessionData, b: SessionData, generated: datetime | None = None) -> bytes:
    """Two sessions of one patient: overlaid curves (A solid, B dashed) per side, and the
    changes of the spatio-temporal and Table 6 parameters (B - A)."""
    from reportlab.lib.units import mm
    from reportlab.platypus import PageBreak

    if a.patient["id"] != b.patient["id"]:
        raise Conflict("the two sessions belong to different patients")
    zone = a.zone or local_zone()
    generated = (generated or datetime.now(UTC)).astimezone(zone)
    st = styles()
    p = a.patient
    buf = io.BytesIO()
    doc, canvas_cls = document(
        buf,
        "Gait comparison report",
        f"{p['name']}  ·  {p['identifier'] or 'no identifier'}",
        generated,
    )
    W = doc.width
    ref = a.reference
    sa, sb = a.pooled.summary, b.pooled.summary
    story: list = [P("Gait comparison report", st["h1"])]
    story.append(
        table(
            [
                ["Patient", p["name"], "Identifier", p["identifier"] or "–"],
                [
                    "Affected side",
                    side_text(p["affected_side"]),
                    "Diagnosis",
                    p["diagnosis"] or "–",
                ],
                [
                    "A (solid)",
                    f"session #{a.session['id']}, "
                    f"{clock_text(a.session['started_at'], zone)}: {a.caption}",
                    "B (dashed)",
                    f"session #{b.session['id']}, "
                    f"{clock_text(b.session['started_at'], zone)}: {b.caption}",
                ],
            ],
            [24 * mm, 66 * mm, 22 * mm, W - 112 * mm],
            st,
            header=False,
        )
    )

    story.append(
        P(
            f"Each session is its pooled analysis: A pools {a.caption}; B pools {b.caption} "
            "(mean ± SD over the pooled accepted cycles).",
            st["small"],
        )
    )
    story.append(P("Parameter changes (B − A)", st["h2"]))
    rows = [["Parameter", "Side", "A mean (SD)", "B mean (SD)", "Change B − A"]]
    shown = [(par, par.heading) for par in map(catalogue.parameter, COMPARED)]
    shown += [(par, f"{par.id} {par.heading}") for par in catalogue.in_group("table6")]
    for side in ("right", "left"):
        da, db = sa.sides.get(side), sb.sides.get(side)
        if not da or not db:
            continue
        for par, label in shown:
            va, vb = da.value(par.id), db.value(par.id)
            ma, mb = (va.mean if va else None), (vb.mean if vb else None)
            nd = par.decimals
            rows.append(
                [
                    label,
                    side,
                    fmt_msd(va, nd),
                    fmt_msd(vb, nd),
                    "–" if ma is None or mb is None else f"{mb - ma:+.{nd}f}",
                ]
            )
    story.append(table(rows, [W - 94 * mm, 12 * mm, 28 * mm, 28 * mm, 26 * mm], st, zebra=True))

    for side in ("right", "left"):
        ca, cb = a.curves.get(side), b.curves.get(side)
        if not ca or not cb:
            continue
        story.append(PageBreak())
        story.append(P(f"Kinematics, {side} side: A solid, B dashed (mean ± SD)", st["h2"]))

        def series_of(angle, ca=ca, cb=cb):
            return [
                {"mean": c[angle]["mean"], "sd": c[angle]["sd"], "dash": dash}
                for c, dash in ((ca, None), (cb, (3, 2)))
                if angle in c
            ]

        toe = [(ca.get("_toe_off_percent"), None), (cb.get("_toe_off_percent"), (3, 2))]
        legend = [
            (f"A: session #{a.session['id']}", None, "line"),
            (f"B: session #{b.session['id']}", (3, 2), "line"),
            ("normal ± 1 SD", None, "band"),
            ("toe off", None, "toeoff"),
        ]
        story += kinematics_grid(
            st,
            W,
            lambda ang: (ref.bands.get(ang), None),
            f"Degrees over % of the gait cycle. Grey: {ref.label}.",
            series_of,
            toe,
            legend,
        )
    from .gps_blocks import gps_change_block

    story += gps_change_block(st, W, a, b)
    doc.build(story, canvasmaker=canvas_cls)
    return buf.getvalue()
