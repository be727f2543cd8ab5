"""The comparison report (PDF) of two sessions of one patient: the parameter changes
(B - A; degrees, seconds, %) and the curves of both overlaid per side (A solid, B dashed).
"""

from __future__ import annotations

import io
from datetime import UTC, datetime

from ..errors import Conflict
from .charts import kinematics_grid
from .data import SessionData
from .layout import TABLE6_TEXT, P, document, fmt, fmt_msd, side_text, styles, table, utc_text

__all__ = ["compare_pdf"]


def compare_pdf(a: SessionData, b: SessionData, generated: datetime | None = None) -> bytes:
    """Two sessions of one patient: overlaid curves (A solid, B dashed) per side, and the
    changes of the spatio-temporal and Table 6 parameters (B - A)."""
    from reportlab.lib.units import mm
    from reportlab.platypus import PageBreak

    if a.patient["id"] != b.patient["id"]:
        raise Conflict("the two sessions belong to different patients")
    generated = (generated or datetime.now(UTC)).astimezone(UTC)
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
    sa, sb = a.trial.summary or {}, b.trial.summary or {}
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
                    f"session #{a.session['id']}, {utc_text(a.session['started_at'])}, "
                    f"trial #{a.trial.id}",
                    "B (dashed)",
                    f"session #{b.session['id']}, {utc_text(b.session['started_at'])}, "
                    f"trial #{b.trial.id}",
                ],
            ],
            [24 * mm, 66 * mm, 22 * mm, W - 112 * mm],
            st,
            header=False,
        )
    )

    story.append(P("Parameter changes (B − A)", st["h2"]))
    rows = [["Parameter", "Side", "A mean (SD)", "B mean (SD)", "Change B − A"]]
    keys = [
        ("cadence_steps_per_min", "Cadence (steps/min)", 1),
        ("stride_time_s", "Stride time (s)", 3),
        ("stance_percent", "Stance (%)", 1),
        ("swing_percent", "Swing (%)", 1),
    ]
    for side in ("right", "left"):
        da, db = sa.get("sides", {}).get(side), sb.get("sides", {}).get(side)
        if not da or not db:
            continue
        for key, label, nd in keys:
            va, vb = da.get(key), db.get(key)
            ma = va.get("mean") if isinstance(va, dict) else va
            mb = vb.get("mean") if isinstance(vb, dict) else vb
            rows.append(
                [
                    label,
                    side,
                    fmt_msd(va, nd) if isinstance(va, dict) else fmt(va, nd),
                    fmt_msd(vb, nd) if isinstance(vb, dict) else fmt(vb, nd),
                    "–" if ma is None or mb is None else f"{mb - ma:+.{nd}f}",
                ]
            )
        for name in TABLE6_TEXT:
            va, vb = da.get("parameters", {}).get(name), db.get("parameters", {}).get(name)
            ma, mb = (va or {}).get("mean"), (vb or {}).get("mean")
            rows.append(
                [
                    f"{name} (deg)",
                    side,
                    fmt_msd(va),
                    fmt_msd(vb),
                    "–" if ma is None or mb is None else f"{mb - ma:+.1f}",
                ]
            )
    story.append(table(rows, [36 * mm, 16 * mm, 34 * mm, 34 * mm, W - 120 * mm], st, zebra=True))

    for side in ("right", "left"):
        ca, cb = (a.trial.curves or {}).get(side), (b.trial.curves or {}).get(side)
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
