"""The API's one door to the data: ``api/`` reaches the database only through ``services/``
(CONTRIBUTING.md, "The layers"), checked on the source by parsing every import with ``ast``."""

import ast
from pathlib import Path

import gaitdash

PACKAGE = Path(gaitdash.__file__).parent
API = PACKAGE / "api"
#: the storage modules the API may import, definitions that import nothing: the field limits
#: its request schemas check and the account roles its admin check and schemas name
ALLOWED_STORAGE = {"gaitdash.storage.limits", "gaitdash.storage.roles"}


def _imports(path: Path, source: str | None = None) -> list[tuple[int, str]]:
    """(line, module) of every import in ``path`` (or in ``source`` as if it were that
    file), relative imports resolved, and a ``from package import name`` also as
    ``package.name`` (a module or a name in it)."""
    here = path.relative_to(PACKAGE.parent).with_suffix("").parts
    text = path.read_text(encoding="utf-8") if source is None else source
    out = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ImportFrom):
            base = ".".join([*here[: len(here) - node.level], node.module or ""]).rstrip(".")
            if not node.level:
                base = node.module or ""
            out.append((node.lineno, base))
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return out


def _allowed(module: str) -> bool:
    return any(module == a or module.startswith(a + ".") for a in ALLOWED_STORAGE)


def _storage_imports(path: Path, source: str | None = None) -> list[str]:
    """The imports of ``path`` that reach storage other than the allowed module."""
    found: dict[int, list[str]] = {}
    for line, mod in _imports(path, source):
        if mod == "gaitdash.storage" or mod.startswith("gaitdash.storage."):
            found.setdefault(line, []).append(mod)
    bad = []
    for line, mods in found.items():
        # "from ..storage import limits" names the package and the allowed module
        named = [m for m in mods if m != "gaitdash.storage"]
        if not named or not all(_allowed(m) for m in named):
            bad.append(f"{path.relative_to(PACKAGE)}:{line}: {', '.join(mods)}")
    return bad


def test_the_check_sees_storage_imports():
    route = API / "routes" / "patients.py"
    samples = {
        "from ...storage.db import unit_of_work\n": 1,
        "from ...storage import limits\n": 0,
        "from ...storage import limits, repositories\n": 1,
        "import gaitdash.storage.repositories\n": 1,
        "from gaitdash.storage.limits import REASON\n": 0,
        "from ...services import patients\n": 0,
    }
    for source, n in samples.items():
        assert len(_storage_imports(route, source)) == n, source


def test_api_never_imports_storage_but_its_limits():
    modules = sorted(API.rglob("*.py"))
    assert len(modules) > 10  # app, deps, errors, middleware, schemas, the routes
    bad = [line for p in modules for line in _storage_imports(p)]
    assert bad == [], "api/ must reach the database through services/: " + "; ".join(bad)


def test_deps_does_not_import_the_middleware():
    """The middleware uses the dependencies' token check, never the other way round."""
    mods = {m for _, m in _imports(API / "deps.py")}
    assert not any(m.startswith("gaitdash.api.middleware") for m in mods)


def test_one_shot_commands_do_not_import_the_web_app():
    """``gaitdash report`` and ``gaitdash users add`` make the database ready without FastAPI."""
    for name in ("report.py", "server.py"):
        tree = ast.parse((PACKAGE / "cli" / name).read_text(encoding="utf-8"))
        for fn in tree.body:
            if isinstance(fn, ast.FunctionDef) and fn.name != "cmd_serve":
                for node in ast.walk(fn):
                    if isinstance(node, ast.ImportFrom):
                        assert "api" not in (node.module or "").split("."), (name, fn.name)
