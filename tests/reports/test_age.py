"""The age is completed years at the visit's date, everywhere it is printed or
picks the norms; an unknown birth date gets the adult band with a note, never the
children's silently. (Before: days / 365.25, so a 58-year-old printed 59 and an 18-year-old
on the birthday got the children's band.)"""

from __future__ import annotations

import datetime as dt
import io

import pypdf
import pytest
from gaitdash.services import normative
from gaitdash.services.reports.data import load_session_report, trial_normative_payload
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.testing.reportdata import build

#: the session date of ``build`` (reportdata): 2026-01-10
VISIT = dt.date(2026, 1, 10)


@pytest.mark.parametrize(
    ("birth", "on", "years"),
    [
        (dt.date(1967, 7, 1), VISIT, 58),  # 58.53 by days / 365.25: printed 59 before
        (dt.date(1967, 1, 11), VISIT, 58),  # the birthday tomorrow: still 58
        (dt.date(1967, 1, 10), VISIT, 59),  # the birthday today
        (dt.date(2008, 1, 10), VISIT, 18),  # 17.998 by days / 365.25: a child before
        (dt.date(2000, 2, 29), dt.date(2027, 2, 28), 26),  # 29 Feb, no 29 Feb this year
        (dt.date(2000, 2, 29), dt.date(2027, 3, 1), 27),
        (dt.date(2000, 2, 29), dt.date(2028, 2, 28), 27),
        (dt.date(2000, 2, 29), dt.date(2028, 2, 29), 28),
        (dt.date(2000, 3, 1), dt.date(2028, 2, 29), 27),
    ],
)
def test_completed_years(birth, on, years):
    assert normative.age_years(birth, on) == years


def test_no_age_without_a_birth_date_or_with_one_after_the_visit():
    assert normative.age_years(None, VISIT) is None
    assert normative.age_years(dt.date(2027, 1, 1), VISIT) is None


def _pdf_text(pdf: bytes) -> str:
    return "\n".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO(pdf)).pages)


def _report(b):
    data = load_session_report(b.read_factory, b.session_ids[0])
    return data, _pdf_text(session_pdf(data))


def test_the_pdf_prints_completed_years_and_picks_the_norms_by_them(tmp_path):
    b = build(tmp_path / "a", birth=dt.date(1967, 7, 1))
    data, text = _report(b)
    assert data.age_years == 58
    assert "58 years (born 1967-07-01)" in text
    assert "59 years" not in text and "aged 59" not in text
    assert "patient aged 58" in data.reference.reason


def test_an_eighteenth_birthday_gets_the_adult_band(tmp_path):
    b = build(tmp_path / "b", birth=dt.date(2008, 1, 10))
    data, text = _report(b)
    assert data.age_years == 18 and "18 years (born 2008-01-10)" in text
    assert data.reference.id == "schreiber2019"
    tid = b.trial_ids[0][0]
    payload = trial_normative_payload(b.read_factory, tid, None, "published")
    assert payload["reference"]["id"] == "schreiber2019"
    # the adult walking-speed range (Fukuchi 2018 young adults), not the walkway child row
    assert "Fukuchi 2018" in payload["spatiotemporal"]["speed_m_s"]["source"]


def test_an_unknown_birth_date_gets_the_adult_band_with_a_note(tmp_path):
    b = build(tmp_path / "c", birth=None)
    data, text = _report(b)
    assert data.age_years is None
    assert data.reference.id == "schreiber2019"
    assert "unknown (born not recorded)" in text
    flat = " ".join(text.split())
    assert "Age unknown (no birth date): adult norms shown" in flat
    payload = trial_normative_payload(b.read_factory, b.trial_ids[0][0], None, "published")
    assert payload["reference"]["id"] == "schreiber2019"
    assert normative.AGE_UNKNOWN_NOTE in payload["reference"]["warnings"]
