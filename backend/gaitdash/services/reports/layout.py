"""The PDF layout shared by the reports: number formatting, fonts, paragraph styles, tables
and the A4 page template (header, footer, "page N of M"), with reportlab.

Every user-entered string goes through :func:`P`, which escapes it before it reaches
reportlab's paragraph markup. Fonts are embedded (DejaVu Sans when the system has it, else
reportlab's bundled Bitstream Vera); nothing is fetched from the network.
"""

from __future__ import annotations

from datetime import UTC, datetime, tzinfo
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from ... import __version__
from ...core.summary import MeanSD

__all__ = [
    "P",
    "clock_text",
    "document",
    "fit_text",
    "flag",
    "fmt",
    "fmt_msd",
    "fonts",
    "local_zone",
    "side_text",
    "styles",
    "table",
    "utc_text",
]

# --------------------------------------------------------------------------- formatting


def fmt(value, nd: int = 1) -> str:
    """How the report writes a number: fixed decimals, '-' when absent."""
    if value is None:
        return "–"
    v = float(value)
    if not np.isfinite(v):
        return "–"
    return f"{v:.{nd}f}"


def fmt_msd(v: MeanSD | None, nd: int) -> str:
    """``mean (sd)`` with the parameter's decimals (``mean`` without SD, '–' without mean)."""
    return "–" if v is None else v.format(nd)


def local_zone() -> tzinfo:
    """The server's local zone (what a report uses when no clinic zone is given)."""
    z = datetime.now().astimezone().tzinfo
    assert z is not None
    return z


def clock_text(
    value: datetime | None, zone: tzinfo | None = None, fmt: str = "%Y-%m-%d %H:%M"
) -> str:
    """``value`` on the clinic's clock with the zone named: "2026-01-10 10:30 CET" (a
    stored time without a zone is UTC; ``zone`` None: the server's local zone)."""
    if value is None:
        return "–"
    if value.tzinfo is None:
        value = value.replace(tzinfo=UTC)
    v = value.astimezone(zone or local_zone())
    return f"{v.strftime(fmt)} {v.tzname() or v.strftime('%z')}"


def utc_text(value: datetime | None) -> str:
    if value is None:
        return "–"
    return value.astimezone(UTC).strftime("%Y-%m-%d %H:%M UTC")


def side_text(side: str | None) -> str:
    return {"right": "right", "left": "left", "both": "both", "none": "none"}.get(
        side or "", "not recorded"
    )


def flag(value, low, high) -> str:
    if value is None or low is None or high is None:
        return ""
    return "LOW" if value < low else "HIGH" if value > high else ""


# --------------------------------------------------------------------------- reportlab setup

_FONTS: tuple[str, str] | None = None


def fonts() -> tuple[str, str]:
    """Register an embeddable Unicode TrueType font once: DejaVu Sans, else Vera."""
    global _FONTS
    if _FONTS:
        return _FONTS
    from reportlab import rl_config
    from reportlab.pdfbase import pdfmetrics
    from reportlab.pdfbase.ttfonts import TTFont

    candidates = [
        (
            Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"),
            Path("/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"),
        ),
    ]
    for folder in rl_config.TTFSearchPath:
        p = Path(folder)
        candidates.append((p / "Vera.ttf", p / "VeraBd.ttf"))
    for regular, bold in candidates:
        if regular.exists() and bold.exists():
            pdfmetrics.registerFont(TTFont("GDSans", str(regular)))
            pdfmetrics.registerFont(TTFont("GDSans-Bold", str(bold)))
            from reportlab.pdfbase.pdfmetrics import registerFontFamily

            registerFontFamily(
                "GDSans",
                normal="GDSans",
                bold="GDSans-Bold",
                italic="GDSans",
                boldItalic="GDSans-Bold",
            )
            _FONTS = ("GDSans", "GDSans-Bold")
            return _FONTS
    _FONTS = ("Helvetica", "Helvetica-Bold")  # Latin-1 only
    return _FONTS


def styles():
    from reportlab.lib.styles import ParagraphStyle

    reg, bold = fonts()
    base = ParagraphStyle("base", fontName=reg, fontSize=8.5, leading=10.5)
    return {
        "base": base,
        "small": ParagraphStyle("small", parent=base, fontSize=7, leading=8.5),
        "h1": ParagraphStyle(
            "h1", parent=base, fontName=bold, fontSize=15, leading=19, spaceAfter=4
        ),
        "h2": ParagraphStyle(
            "h2", parent=base, fontName=bold, fontSize=10.5, leading=13, spaceBefore=7, spaceAfter=3
        ),
        "cell": ParagraphStyle("cell", parent=base, fontSize=8, leading=9.5),
        "cellb": ParagraphStyle("cellb", parent=base, fontName=bold, fontSize=8, leading=9.5),
    }


def P(text, style) -> object:
    """A paragraph of *plain* text: escaped (no markup from data), newlines kept."""
    from reportlab.platypus import Paragraph

    safe = escape("" if text is None else str(text)).replace("\n", "<br/>")
    return Paragraph(safe, style)


def table(rows, widths, st, header=True, zebra=False):
    from reportlab.lib import colors
    from reportlab.platypus import Table, TableStyle

    cells = [
        [
            c
            if not isinstance(c, (str, int, float)) or c is None
            else P(c, st["cellb"] if (header and i == 0) else st["cell"])
            for c in r
        ]
        for i, r in enumerate(rows)
    ]
    t = Table(cells, colWidths=widths, repeatRows=1 if header else 0, hAlign="LEFT")
    style = [
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("LEFTPADDING", (0, 0), (-1, -1), 3),
        ("RIGHTPADDING", (0, 0), (-1, -1), 3),
        ("TOPPADDING", (0, 0), (-1, -1), 1.5),
        ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
        ("LINEBELOW", (0, 0), (-1, 0), 0.6, colors.black)
        if header
        else ("LINEBELOW", (0, 0), (-1, 0), 0, colors.white),
        ("LINEBELOW", (0, -1), (-1, -1), 0.4, colors.grey),
    ]
    if zebra:
        for i in range(2, len(rows), 2):
            style.append(("BACKGROUND", (0, i), (-1, i), colors.Color(0.95, 0.95, 0.95)))
    t.setStyle(TableStyle(style))
    return t


def fit_text(text: str, font: str, size: float, max_width: float) -> str:
    """*text* as drawn in at most *max_width* points: whole, or cut with an ellipsis."""
    from reportlab.pdfbase.pdfmetrics import stringWidth

    text = " ".join(str(text).split())  # no newlines or tabs in a one-line header
    if stringWidth(text, font, size) <= max_width:
        return text
    lo, hi = 0, len(text)
    while lo < hi:  # the longest prefix that fits with its ellipsis
        mid = (lo + hi + 1) // 2
        if stringWidth(text[:mid].rstrip() + "…", font, size) <= max_width:
            lo = mid
        else:
            hi = mid - 1
    return text[:lo].rstrip() + "…"


#: the room kept between the header's left text and its right-hand title (points)
HEADER_GAP = 12.0


def document(buf, title: str, header_text: str, generated: datetime):
    from reportlab.lib.pagesizes import A4
    from reportlab.lib.units import mm
    from reportlab.pdfgen import canvas as rl_canvas
    from reportlab.platypus import SimpleDocTemplate

    reg, _ = fonts()
    from reportlab.pdfbase.pdfmetrics import stringWidth

    # a long patient name is cut with an ellipsis so it never runs into the title (the
    # body's patient table has it whole)
    room = A4[0] - 30 * mm - stringWidth(title, reg, 7) - HEADER_GAP
    header_text = fit_text(header_text, reg, 7, room)
    footer_left = f"gaitdash {__version__} · generated {clock_text(generated, generated.tzinfo)}"

    class NumberedCanvas(rl_canvas.Canvas):
        """Two passes: 'page N of M' needs the page count."""

        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self._pages = []

        def showPage(self):
            self._pages.append(dict(self.__dict__))
            self._startPage()

        def save(self):
            n = len(self._pages)
            for state in self._pages:
                self.__dict__.update(state)
                w, h = A4
                self.setFont(reg, 7)
                self.setFillGray(0.3)
                self.drawString(15 * mm, 9 * mm, footer_left)
                self.drawRightString(w - 15 * mm, 9 * mm, f"page {self._pageNumber} of {n}")
                self.drawString(15 * mm, h - 9 * mm, header_text)  # drawn as text, no markup
                self.drawRightString(w - 15 * mm, h - 9 * mm, title)
                super().showPage()
            super().save()

    doc = SimpleDocTemplate(
        buf,
        pagesize=A4,
        leftMargin=15 * mm,
        rightMargin=15 * mm,
        topMargin=14 * mm,
        bottomMargin=14 * mm,
        title=title,
        author="gaitdash",
        creator=f"gaitdash {__version__}",
    )
    return doc, NumberedCanvas
