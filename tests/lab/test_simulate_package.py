"""The simulator package's layering and its root: modules import downwards only, nothing
outside core and lab's own; the root lists exactly the names its users import from it."""

import ast
from pathlib import Path

import gaitdash.lab.simulate as simulate

PACKAGE = Path(simulate.__file__).parent
CORE = PACKAGE.parents[1] / "core"
REPO = PACKAGE.parents[3]
#: bottom to top, as the package docstring lists them: each may import only those before it
ORDER = ["patterns", "drive", "body", "sensors", "motion", "imu", "truth", "walk", "stream"]


def _imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(level, module, imported names) of every import in a file; level 0 for absolute."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            out.append((node.level, node.module or "", [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out += [(0, a.name, []) for a in node.names]
    return out


def test_every_module_is_in_the_order():
    assert sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__") == sorted(ORDER)


def test_modules_import_downwards_and_only_core_numpy_scipy():
    for i, name in enumerate(ORDER):
        for level, mod, _ in _imports(PACKAGE / f"{name}.py"):
            if level == 1:  # a sibling module
                assert mod in ORDER[:i], f"{name}.py imports .{mod}, not below it"
            elif level == 3:  # gaitdash.<layer>: core only
                layer, _, rest = mod.partition(".")
                assert layer == "core" and rest and "." not in rest, f"{name}.py imports ...{mod}"
                assert (CORE / f"{rest}.py").exists(), f"{name}.py imports ...{mod}"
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


def test_every_listed_name_is_defined_in_exactly_one_module():
    defined = {m: _defined(PACKAGE / f"{m}.py") for m in ORDER}
    for name in simulate.__all__:
        homes = [m for m in ORDER if name in defined[m]]
        assert len(homes) == 1, (name, homes)
        assert getattr(simulate, name) is getattr(getattr(simulate, homes[0]), name)
    root = {n for level, _, names in _imports(PACKAGE / "__init__.py") if level == 1 for n in names}
    assert root == set(simulate.__all__)  # the root imports what it lists, nothing more


def _root_imports() -> set[str]:
    """Names imported from the package root (``gaitdash.lab.simulate``, or ``..lab.simulate``
    inside the package) anywhere in backend/, tests/ and bench/."""
    out = set()
    for top in ("backend", "tests", "bench"):
        for path in (REPO / top).rglob("*.py"):
            for level, mod, names in _imports(path):
                if (level == 0 and mod == "gaitdash.lab.simulate") or (
                    level and mod == "lab.simulate"
                ):
                    out |= set(names)
    return out


def test_the_root_lists_what_its_users_import():
    """No name kept at the root for an old import path: each listed name is imported from
    the root somewhere in the repository (and nothing is imported from it that it lacks)."""
    assert _root_imports() == set(simulate.__all__)
