"""The package's layers, from the imports of its modules (parsed, not run): the method
(``gaitdash.core``) never imports the lab (``gaitdash.lab``) or any layer above it, the lab
imports only the method and itself, and nothing of the package imports the test harness
(``gaitdash.testing``), which imports no test runner or browser when it is imported. Core
and lab may import ``gaitdash.errors``, the base of every error class, which imports nothing
of ours."""

import ast
import subprocess
import sys
from pathlib import Path

import gaitdash
import pytest

PKG = Path(gaitdash.__file__).parent
BASE = "gaitdash.errors"


def _gaitdash_imports(path: Path) -> list[str]:
    """Every ``gaitdash.*`` module a file imports, relative imports resolved."""
    here = path.relative_to(PKG.parent).with_suffix("").parts  # ("gaitdash", "core", "x")
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(here[: len(here) - node.level])
                mod = ".".join([*base, node.module] if node.module else base)
                names = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
            else:
                names = [node.module or ""]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        out += [n for n in names if n == "gaitdash" or n.startswith("gaitdash.")]
    return out


def _layer_files(layer: str) -> list[Path]:
    return sorted((PKG / layer).rglob("*.py"))


def test_the_resolver_sees_relative_imports():
    """The check can fail: core/analysis.py's relative imports resolve to gaitdash.core."""
    assert "gaitdash.core.angles" in _gaitdash_imports(PKG / "core" / "analysis.py")
    lab = _gaitdash_imports(PKG / "lab" / "simulate" / "walk.py")
    assert "gaitdash.core.recording" in lab and "gaitdash.lab.simulate.body" in lab


def test_the_base_imports_nothing_of_ours():
    assert _gaitdash_imports(PKG / "errors.py") == []


@pytest.mark.parametrize("path", _layer_files("core"), ids=lambda p: str(p.relative_to(PKG)))
def test_core_never_imports_the_lab_or_anything_above(path):
    for mod in _gaitdash_imports(path):
        assert mod == BASE or mod.startswith("gaitdash.core"), (
            f"{path.relative_to(PKG)} imports {mod}"
        )


@pytest.mark.parametrize("path", _layer_files("lab"), ids=lambda p: str(p.relative_to(PKG)))
def test_lab_imports_only_core_and_lab(path):
    for mod in _gaitdash_imports(path):
        assert mod == BASE or mod.startswith(("gaitdash.core", "gaitdash.lab")), (
            f"{path.relative_to(PKG)} imports {mod}"
        )


@pytest.mark.parametrize(
    "path",
    [p for p in sorted(PKG.rglob("*.py")) if p.relative_to(PKG).parts[0] != "testing"],
    ids=lambda p: str(p.relative_to(PKG)),
)
def test_nothing_of_the_package_imports_the_test_harness(path):
    for mod in _gaitdash_imports(path):
        assert not mod.startswith("gaitdash.testing"), f"{path.relative_to(PKG)} imports {mod}"


def test_the_harness_imports_no_test_runner_and_the_package_none_of_it():
    """In a fresh interpreter: ``import gaitdash`` loads neither the lab nor the harness, and
    importing every harness module loads neither pytest nor Playwright."""
    harness = [f"gaitdash.testing.{p.stem}" for p in sorted((PKG / "testing").glob("[!_]*.py"))]
    code = (
        "import sys, importlib, gaitdash\n"
        "up = ('gaitdash.lab', 'gaitdash.testing')\n"
        "assert not [m for m in sys.modules if m.startswith(up)]\n"
        f"for m in {harness!r}: importlib.import_module(m)\n"
        "print(sorted(m for m in ('pytest', 'playwright', '_pytest') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert len(harness) >= 4 and out.stdout.strip() == "[]"
