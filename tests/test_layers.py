"""The package's layers, from the imports of its modules (parsed, not run): the method
(``gaitdash.core``) never imports the lab (``gaitdash.lab``) or any layer above it, and the
lab imports only the method and itself. Both may import ``gaitdash.errors``, the base of every
error class, which imports nothing of ours."""

import ast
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
