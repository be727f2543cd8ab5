"""The session page says when the computer, not a sensor, lost samples: the status
message's ``host_dropped_s`` turns into a "The computer is too busy" banner.

The server is real and so is every message the page gets, except one field: a server cannot
be made to drop samples on demand from outside (it takes a session loop that falls a minute
behind, which ``tests/server/test_busy_host.py`` provokes in-process), so the live
WebSocket is routed through Playwright and, once asked, its status messages carry
``host_dropped_s`` 1.4.
"""

from __future__ import annotations

import json
import re
import threading

import pytest

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import calibrate, own_admin
from playwright.sync_api import expect

from tests.helpers.browser import ADMIN, login

pytestmark = pytest.mark.e2e

USER = ("host-banner-admin", "correct horse 3")


def test_dropped_samples_show_the_computer_banner(page, server):
    c = own_admin(server, USER, (ADMIN,))
    pid = c.post("/api/patients", json={"name": "Busy Computer"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}).json()[
        "id"
    ]
    try:
        calibrate(c, sid, timeout=30)
        dropped = threading.Event()

        def route(ws):
            upstream = ws.connect_to_server()

            def from_server(message):
                if dropped.is_set() and isinstance(message, str) and '"type":"status"' in message:
                    m = json.loads(message)
                    m["host_dropped_s"] = 1.4
                    message = json.dumps(m)
                ws.send(message)

            upstream.on_message(from_server)

        page.route_web_socket(re.compile(r".*/api/sessions/\d+/live.*"), route)
        login(page, server, USER)
        page.goto(f"{server.url}/#/sessions/{sid}")
        expect(page.locator("#status-bar")).to_be_visible()
        banner = page.locator("#host-banner")
        expect(page.locator(".sensor-strip li").first).to_be_visible(timeout=15_000)
        expect(banner).to_be_hidden()  # the server's own status: nothing dropped
        dropped.set()
        expect(banner).to_be_visible(timeout=10_000)
        expect(banner).to_contain_text("The computer is too busy.")
        expect(banner).to_contain_text("dropped 1.4 s of samples")
        expect(banner).to_contain_text("not a sensor fault")
    finally:
        c.post(f"/api/sessions/{sid}/close")
