"""A PDF report read back with poppler (``pdftotext``, ``pdfinfo``), written to ``tmp_path``."""

import subprocess


def pdftotext(pdf: bytes, tmp_path, layout=False) -> str:
    """The text of a PDF (poppler's ``pdftotext``; ``layout`` keeps the columns)."""
    f = tmp_path / "x.pdf"
    f.write_bytes(pdf)
    args = ["pdftotext"] + (["-layout"] if layout else []) + [str(f), "-"]
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def pdf_pages(pdf: bytes, tmp_path) -> int:
    """How many pages a PDF has (poppler's ``pdfinfo``)."""
    f = tmp_path / "x.pdf"
    f.write_bytes(pdf)
    out = subprocess.run(["pdfinfo", str(f)], check=True, capture_output=True, text=True).stdout
    return int(next(line.split()[-1] for line in out.splitlines() if line.startswith("Pages:")))
