"""The package as a user installs it: a wheel (not the editable source tree) carries the UI
and the database migrations, and ``gaitdash serve`` from it serves the UI.

The wheel is built from a copy of the source files (the tree stays clean) without build
isolation (the test environment's setuptools, no network) and installed without its
dependencies into a fresh venv that sees the test environment's packages through a ``.pth``
file (like ``--system-site-packages``, but of this environment): only gaitdash itself comes
from the wheel.
"""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import sysconfig
import time
import tomllib
from pathlib import Path

import httpx
import pytest
from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("pyproject.toml", "README.md", "backend", "frontend", "migrations")


def test_every_package_is_listed_in_pyproject():
    """``[tool.setuptools] packages`` is written by hand (the package-dir mapping needs it):
    a new package under backend/gaitdash must be added there or the wheel lacks it."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set(find_packages(str(ROOT / "backend")))
    assert found <= set(config["packages"]), sorted(found - set(config["packages"]))
    for package, folder in config["package-dir"].items():
        assert package in config["packages"] or package == ""
        assert (ROOT / folder).is_dir(), folder


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(*cmd, cwd=None) -> None:
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"{cmd}:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory) -> Path:
    """A fresh venv with gaitdash installed from a freshly built wheel; its ``bin`` folder."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", "*.pyc")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=skip)
        else:
            shutil.copy2(ROOT / name, src / name)
    dist = tmp / "dist"
    _run(
        sys.executable,
        *("-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), "."),
        cwd=src,
    )
    (wheel,) = dist.glob("gaitdash-*.whl")
    venv = tmp / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", str(venv))
    bin_dir = venv / ("Scripts" if sys.platform == "win32" else "bin")
    python = bin_dir / "python"
    site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # the dependencies: this environment's packages, after the venv's own (gaitdash first)
    deps = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    (Path(site) / "gaitdash-test-deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    _run(
        sys.executable,
        *("-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-index"),
        str(wheel),
    )
    return bin_dir


@pytest.mark.slow
def test_gaitdash_serve_from_a_wheel_serves_the_ui(wheel_venv, tmp_path):
    where = subprocess.run(
        [wheel_venv / "python", "-c", "import gaitdash; print(gaitdash.__file__)"],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    ).stdout.strip()
    assert Path(where).is_relative_to(wheel_venv.parent), where  # the wheel's, not the tree's
    # every file of the UI is in the package (a new kind of file needs a package-data pattern)
    installed = Path(where).parent / "frontend"

    def files(root: Path) -> set[str]:
        return {
            p.relative_to(root).as_posix()
            for p in root.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts
        }

    assert files(installed) == files(ROOT / "frontend")

    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen(
        [wheel_venv / "gaitdash", "serve", "--port", str(port), "--data-dir", str(tmp_path / "d")],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                out = proc.stdout.read().decode() if proc.stdout else ""
                pytest.fail("gaitdash serve did not start:\n" + out[-3000:])
            time.sleep(0.2)

        index = httpx.get(url + "/", timeout=5)
        assert index.status_code == 200
        assert index.headers["content-type"].startswith("text/html")
        assert '<script type="module" src="/static/js/main.js">' in index.text

        main_js = httpx.get(url + "/static/js/main.js", timeout=5)
        assert main_js.status_code == 200
        assert "javascript" in main_js.headers["content-type"]
        assert main_js.text == (ROOT / "frontend" / "js" / "main.js").read_text()

        plotly = httpx.get(url + "/vendor/plotly.min.js", timeout=10)
        assert plotly.status_code == 200
        assert "javascript" in plotly.headers["content-type"]
        assert len(plotly.content) > 1_000_000  # the whole library, not an error page
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
