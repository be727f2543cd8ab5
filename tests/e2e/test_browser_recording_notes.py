"""A walk with missing samples says so on its results page, in words: how much, which
sensor, and the likely cause (a sensor's battery or strap here: only the right foot's
sensor missed 2 s). A server of this module's own, on a database with such a walk stored
as a live trial stores it (chunks with NaN rows, which no import can carry)."""

from __future__ import annotations

import pytest
from gaitdash.testing.browser import Server
from gaitdash.testing.reportdata import add_walk_with_gaps, dropout, session_with_trials

from tests.helpers.browser import login

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

USER = ("dr_who", "correct horse 7")


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    d = tmp_path_factory.mktemp("gaitdash-gaps")
    b, _ = session_with_trials(d, [], password=USER[1])
    sid = b.session_ids[0]
    tid = add_walk_with_gaps(b, sid, dropout("right_foot", 12.0, 14.0), seed=4)
    return d, sid, tid


@pytest.fixture(scope="module")
def server(walk):
    srv = Server(walk[0]).start()
    yield srv
    srv.stop()


def test_the_results_page_says_what_was_missing(page, server, walk):
    _, sid, tid = walk
    login(page, server, USER)
    page.goto(f"{server.url}/#/sessions/{sid}/trials/{tid}")
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=60_000)
    notes = page.locator("#recording-notes")
    expect(notes).to_be_visible()
    expect(notes).to_contain_text("About this recording")
    expect(notes).to_contain_text("had a sensor missing (right_foot 2.0 s)")
    expect(notes).to_contain_text("left out of the analysis")
    expect(notes).to_contain_text("battery")
    assert "computer" not in notes.inner_text()
