"""A long patient name stays inside the PDF page header (cut with an ellipsis;
whole in the body), and the report's file name carries identifier, session and date, in the
API's Content-Disposition and as the CLI's default --out."""

from __future__ import annotations

import datetime as dt
import shutil
import subprocess

import pytest
from gaitdash.formats.exports import dated_filename
from gaitdash.services.reports import layout
from gaitdash.services.reports.data import load_session_report, report_filename
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.testing.reportdata import build

POPPLER = all(shutil.which(t) for t in ("pdftotext", "pdftoppm"))
needs_poppler = pytest.mark.skipif(not POPPLER, reason="poppler-utils not installed")
LONG = ("Maximiliana Konstantina Wilhelmina " * 4)[:118] + "XZ"  # 120 characters


@pytest.fixture(scope="module")
def long_pdf(tmp_path_factory):
    d = tmp_path_factory.mktemp("longname")
    b = build(d, sessions=1, name=LONG, identifier="MRN-123")
    data = load_session_report(b.read_factory, b.session_ids[0])
    return b, data, session_pdf(data)


def test_fit_text_cuts_with_an_ellipsis_and_fits():
    from reportlab.pdfbase.pdfmetrics import stringWidth

    reg, _ = layout.fonts()
    assert layout.fit_text("short", reg, 7, 200) == "short"
    cut = layout.fit_text(LONG, reg, 7, 200)
    assert cut.endswith("…") and LONG.startswith(cut[:-1])
    assert stringWidth(cut, reg, 7) <= 200
    assert layout.fit_text("a\nb\tc", reg, 7, 200) == "a b c"  # one line


def _header_draws(pdf: bytes) -> list[tuple[float, float, str]]:
    """(x, y, text) of each string drawn in the top 12 mm of page 1, read with pypdf."""
    pypdf = pytest.importorskip("pypdf")
    import io

    page = pypdf.PdfReader(io.BytesIO(pdf)).pages[0]
    height = float(page.mediabox.height)
    out: list[tuple[float, float, str]] = []

    def visit(text, cm, tm, font, size):
        y = tm[5]
        if text.strip() and y > height - 12 * 72 / 25.4:
            out.append((tm[4], y, text))

    page.extract_text(visitor_text=visit)
    return out


@needs_poppler
def test_long_name_does_not_overlap_the_header_title(long_pdf, tmp_path):
    from reportlab.lib.pagesizes import A4
    from reportlab.lib.units import mm
    from reportlab.pdfbase.pdfmetrics import stringWidth

    _, data, pdf = long_pdf
    f = tmp_path / "long.pdf"
    f.write_bytes(pdf)
    text = subprocess.run(
        ["pdftotext", "-layout", "-f", "1", "-l", "1", str(f), "-"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    head = text.splitlines()[0]
    # the header line: the start of the name, an ellipsis, then the title, apart
    assert head.strip().startswith("Maximiliana Konstantina") and "…" in head
    assert head.rstrip().endswith("Gait analysis report")
    left, _, _ = head.partition("Gait analysis report")
    assert left.rstrip().endswith("…") and left.endswith("  ")  # a gap before the title
    # the body's patient table has the whole name (wrapped in its cell: read in reading
    # order, without -layout, and compared without the spaces and line breaks)
    body = subprocess.run(
        ["pdftotext", "-f", "1", "-l", "1", str(f), "-"], check=True, capture_output=True, text=True
    ).stdout
    flat = "".join(body.split())
    assert "".join(LONG.split()) in flat
    # the widths as reportlab measures them: left text + gap + title within the margins
    reg, _ = layout.fonts()
    header = f"{LONG}  ·  MRN-123  ·  session {data.session['id']}"
    cut = layout.fit_text(
        header,
        reg,
        7,
        A4[0] - 30 * mm - stringWidth("Gait analysis report", reg, 7) - layout.HEADER_GAP,
    )
    left_w = stringWidth(cut, reg, 7)
    title_w = stringWidth("Gait analysis report", reg, 7)
    assert 15 * mm + left_w + layout.HEADER_GAP <= A4[0] - 15 * mm - title_w + 0.01
    assert cut != header  # it was cut
    # and as drawn in the PDF: the name's run ends left of the title's start
    draws = _header_draws(pdf)
    name_run = next(d for d in draws if d[2].startswith("Maximiliana"))
    title_run = next(d for d in draws if "Gait analysis report" in d[2])
    assert name_run[0] + stringWidth(name_run[2], reg, 7) < title_run[0]
    # the page as an image, for a person to look at (kept beside the test's tmp files)
    subprocess.run(
        ["pdftoppm", "-png", "-r", "60", "-f", "1", "-l", "1", str(f), str(tmp_path / "p")],
        check=True,
    )
    assert list(tmp_path.glob("p*.png"))


def test_dated_filename_sanitises():
    day = dt.date(2026, 12, 17)
    assert dated_filename("MRN-123", "session-4", day, "pdf") == (
        "gaitdash_MRN-123_session-4_2026-12-17.pdf"
    )
    assert dated_filename("Ödön /x", "session-4", day, "pdf") == (
        "gaitdash_Odon-x_session-4_2026-12-17.pdf"
    )
    assert dated_filename("", "session-4", None, "pdf") == "gaitdash_session-4.pdf"
    for bad in ("../../etc/passwd", "C:\\x\\y", "a\x00b", '"; rm -rf /', "a b\nc", "x" * 300):
        n = dated_filename(bad, "session-4", day, "pdf")
        assert all(ch.isalnum() or ch in "-._" for ch in n), n
        assert ".." not in n and "/" not in n and n.endswith("_2026-12-17.pdf") and len(n) < 90


def test_report_filename_has_identifier_session_and_date(long_pdf):
    _, data, _ = long_pdf
    sid = data.session["id"]
    assert report_filename(data) == f"gaitdash_MRN-123_session-{sid}-visit_2026-01-10.pdf"


@needs_poppler
def test_cli_default_out_is_the_dated_name(tmp_path, monkeypatch):
    from gaitdash.cli import main

    b = build(tmp_path / "d", name="Cli Patient", identifier="MRN/7 x")
    monkeypatch.chdir(tmp_path)
    sid = b.session_ids[0]
    assert main(["report", str(sid), "--data-dir", str(tmp_path / "d")]) == 0
    expected = tmp_path / f"gaitdash_MRN-7-x_session-{sid}-visit_2026-01-10.pdf"
    assert expected.read_bytes().startswith(b"%PDF")
    # a folder as --out: the same name inside it
    (tmp_path / "out").mkdir()
    assert main(["report", str(sid), "--out", "out", "--data-dir", str(tmp_path / "d")]) == 0
    assert (tmp_path / "out" / expected.name).exists()
