"""End-to-end fixtures: a real gaitdash server (uvicorn in a subprocess, own port, own data
dir) and Debian's Chromium driven by Playwright.

Skips (with the reason) when Playwright, Chromium (``/usr/bin/chromium``, or
``$GAITDASH_CHROMIUM``) or the ``plotly`` package (the source of plotly.min.js) is missing.
Screenshots go to ``$GAITDASH_ARTIFACTS`` or, when that is not set, to a pytest temporary
folder; the path is printed.

plotly.min.js: the page loads it from ``/vendor/plotly.min.js``. When the server does not
serve that path (see docs/ui.md for the route), the browser context answers it from the
installed ``plotly`` package, so nothing is copied into the repository.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest
from gaitdash.testing.browser import CHROMIUM, CHROMIUM_ARGS, PLOTLY_PATH, Server, plotly_js

from tests.helpers.browser import PageWatch


def pytest_configure(config):
    config.addinivalue_line("markers", "e2e: drives a real server with a real browser (slow)")


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("gaitdash-data")).start()
    yield srv
    srv.stop()


@pytest.fixture
def own_server(tmp_path):
    """A server of the test's own (a fresh database: no account yet), stopped after it."""
    srv = Server(tmp_path / "data").start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture(scope="session")
def artifacts(tmp_path_factory) -> Path:
    env = os.environ.get("GAITDASH_ARTIFACTS")
    path = Path(env) if env else tmp_path_factory.mktemp("artifacts")
    path.mkdir(parents=True, exist_ok=True)
    print(f"\nscreenshots: {path}")
    return path


@pytest.fixture(scope="session")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright for Python is not installed (pip install playwright)")
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium, or set GAITDASH_CHROMIUM)")
    if plotly_js() is None:
        pytest.skip("the plotly package (source of plotly.min.js) is not installed")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def context(browser, server):
    ctx = browser.new_context(viewport={"width": 1280, "height": 800}, locale="en-GB")
    if not server.serves_plotly():
        path = str(plotly_js())
        ctx.route(
            f"**{PLOTLY_PATH}",
            lambda route: route.fulfill(path=path, content_type="text/javascript; charset=utf-8"),
        )
    yield ctx
    ctx.close()


@pytest.fixture
def page(context):
    pg = context.new_page()
    pg.set_default_timeout(20_000)
    pg.watch = PageWatch(pg)
    yield pg
    pg.close()


def _session_processes(pid: int) -> list[str]:
    """The server's session processes (``multiprocessing`` children other than its resource
    tracker), as ``ps`` lines."""
    out = subprocess.run(
        ["ps", "-ww", "--ppid", str(pid), "-o", "pid=,args="], capture_output=True, text=True
    ).stdout
    return [line for line in out.splitlines() if "resource_tracker" not in line]


@pytest.fixture(autouse=True)
def _sessions_closed(request):
    """Every test closes the sessions it opens: a session left open keeps its device streaming
    in its own process for the rest of the run, and loads the machine under the timing-
    sensitive tests that follow."""
    yield
    if "server" not in request.fixturenames:
        return
    srv = request.getfixturevalue("server")
    if srv.proc is None or srv.proc.poll() is not None:
        return
    deadline = time.monotonic() + 10.0
    while (left := _session_processes(srv.proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not left, f"{request.node.name} left a session open (its process still runs): {left}"
