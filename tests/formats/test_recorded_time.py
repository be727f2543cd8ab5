"""An imported recording's own time, as its file says (formats.recorded_time)."""

from __future__ import annotations

import datetime as dt
from zoneinfo import ZoneInfo

import pytest
from gaitdash.formats.recorded_time import recorded_at

BERLIN = ZoneInfo("Europe/Berlin")
NOW = dt.datetime(2026, 12, 22, tzinfo=dt.UTC)


@pytest.mark.parametrize(
    ("metadata", "want"),
    [
        ({"recorded_at": "2026-03-10T14:05:00+01:00"}, dt.datetime(2026, 3, 10, 13, 5)),
        ({"recorded_at": "2026-03-10T13:05:00Z"}, dt.datetime(2026, 3, 10, 13, 5)),
        # no zone: the recording computer's clock, the clinic's zone (CET in March)
        ({"Recorded At": "2026-03-10 14:05:00"}, dt.datetime(2026, 3, 10, 13, 5)),
        # an Xsens export's header, as gaitdash convert writes it
        ({"start_time": "2026-07-01 09:00:00.250"}, dt.datetime(2026, 7, 1, 7, 0, 0, 250000)),
        ({"sampling_rate_hz": "100", "source": "x"}, None),
        ({"start_time": "Unknown"}, None),
        ({"recorded_at": "last Tuesday"}, None),
        ({"recorded_at": "2031-01-01T00:00:00Z"}, None),  # after now: not a recording time
        ({"recorded_at": ""}, None),
    ],
)
def test_recorded_at(metadata, want):
    got = recorded_at(metadata, BERLIN, now=NOW)
    assert got == (None if want is None else want.replace(tzinfo=dt.UTC))
