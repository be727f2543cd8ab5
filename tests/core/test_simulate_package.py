"""The simulator package's layering: its modules import downwards only, and nothing outside core."""

import ast
from pathlib import Path

import gaitdash.core.simulate as simulate

PACKAGE = Path(simulate.__file__).parent
#: bottom to top, as the package docstring lists them: each may import only those before it
ORDER = ["patterns", "drive", "body", "sensors", "motion", "imu", "truth", "walk", "stream"]


def _imports(path: Path) -> list[tuple[int, str]]:
    """(level, module) of every import in a file; level 0 for absolute imports."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            out.append((node.level, node.module or ""))
        elif isinstance(node, ast.Import):
            out += [(0, a.name) for a in node.names]
    return out


def test_every_module_is_in_the_order():
    assert sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__") == sorted(ORDER)


def test_modules_import_downwards_and_only_core_numpy_scipy():
    for i, name in enumerate(ORDER):
        for level, mod in _imports(PACKAGE / f"{name}.py"):
            if level == 1:  # a sibling module
                assert mod in ORDER[:i], f"{name}.py imports .{mod}, not below it"
            elif level == 2:  # gaitdash.core
                assert mod and "." not in mod, f"{name}.py imports ..{mod}"
                assert (PACKAGE.parent / f"{mod}.py").exists(), f"{name}.py imports ..{mod}"
            else:
                assert level == 0, f"{name}.py imports {'.' * level}{mod}: outside core"
                assert mod.split(".")[0] in {"__future__", "dataclasses", "numpy", "scipy"}, (
                    f"{name}.py imports {mod}"
                )


def _defined(path: Path) -> set[str]:
    """Names a module defines at top level (functions, classes, assignments)."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            out.add(node.name)
        elif isinstance(node, ast.Assign):
            out |= {t.id for t in node.targets if isinstance(t, ast.Name)}
    return out


def test_every_exported_name_is_defined_in_exactly_one_module():
    defined = {m: _defined(PACKAGE / f"{m}.py") for m in ORDER}
    for name in simulate.__all__:
        homes = [m for m in ORDER if name in defined[m]]
        assert len(homes) == 1, (name, homes)
        assert getattr(simulate, name) is getattr(getattr(simulate, homes[0]), name)
    public = {n for names in defined.values() for n in names if not n.startswith("_")}
    assert public == set(simulate.__all__)  # every public name is re-exported
