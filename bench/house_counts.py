"""Count what the "one door, one word" clean-up measures, on the working tree.

Run from the project root: ``python bench/house_counts.py`` (or pass another checkout's root
as the first argument to count it). Prints one line per figure; nothing is imported from the
package, so an old checkout counts as well as a new one.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1]
PKG = ROOT / "backend" / "gaitdash"

RATE_NAMES = ("rate", "sample_rate_hz", "rate_hz", "fs", "sampling_rate_hz")
LAB_MODULES = ("simulate", "validation", "rig", "markers", "footpath")


def _py(*parts: str) -> list[Path]:
    base = PKG.joinpath(*parts)
    if base.is_file():
        return [base]
    return sorted(p for p in base.rglob("*.py")) if base.exists() else []


def _count(pattern: str, files: list[Path]) -> int:
    rx = re.compile(pattern)
    return sum(len(rx.findall(p.read_text(encoding="utf-8"))) for p in files)


def _identifier_count(name: str, files: list[Path]) -> int:
    """Uses of ``name`` as a Python identifier (variables, arguments, attributes, keywords)."""
    n = 0
    for p in files:
        try:
            tree = ast.parse(p.read_text(encoding="utf-8"))
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and node.id == name:
                n += 1
            elif isinstance(node, ast.Attribute) and node.attr == name:
                n += 1
            elif isinstance(node, ast.arg) and node.arg == name:
                n += 1
            elif isinstance(node, ast.keyword) and node.arg == name:
                n += 1
    return n


def _imports(files: list[Path]) -> list[tuple[Path, str]]:
    """(file, what) per import statement: ``module`` for ``import module``, and for ``from
    module import a, b`` the names as ``module.a`` (relative imports resolved)."""
    out = []
    for p in files:
        tree = ast.parse(p.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level:
                    rel = p.relative_to(PKG.parent).with_suffix("").parts[: -node.level]
                    mod = ".".join([*rel, mod]).rstrip(".")
                out.extend((p, f"{mod}.{a.name}") for a in node.names)
            elif isinstance(node, ast.Import):
                out.extend((p, a.name) for a in node.names)
    return out


def _lines(files: list[Path]) -> int:
    return sum(len(p.read_text(encoding="utf-8").splitlines()) for p in files)


def main() -> None:
    routes = _py("api", "routes")
    api = _py("api")
    backend = sorted(PKG.rglob("*.py"))
    print(f"root: {ROOT}")
    print("## 1. the door")
    repo_calls = _count(r"Repo\(", routes)
    uow = _count(r"unit_of_work\(", routes)
    audits = _count(r"\baudit\(", routes)
    appends = _count(r"AuditRepo\([^)]*\)\.append", backend)
    print(f"Repo( calls in api/routes: {repo_calls}")
    print(f"unit_of_work( blocks in api/routes: {uow}")
    print(f"audit( calls in api/routes: {audits}")
    print(f"AuditRepo(...).append in backend: {appends}")
    api_storage = [
        (p, m)
        for p, m in _imports(api)
        if m.startswith("gaitdash.storage.")
        and not m.startswith(("gaitdash.storage.limits", "gaitdash.storage.roles"))
    ]
    print(f"api -> storage imported names (limits, roles excepted): {len(api_storage)}")
    err_files = [p for p in backend if re.search(r"class NotFound\b", p.read_text("utf-8"))]
    print(f"modules defining NotFound: {len(err_files)}")
    untyped = 0
    for p in routes:
        src = p.read_text(encoding="utf-8")
        for m in re.finditer(r"@router\.(get|post|put|patch|delete)\(([^)]*)\)", src, re.S):
            if "response_model" not in m.group(2) and "status_code=204" not in m.group(2):
                untyped += 1
    print(f"route decorators without response_model: {untyped}")
    inline = _count(r"class \w+\((?:BaseModel|_Strict\w*|StrictModel)\)", routes)
    print(f"request/response models defined inside api/routes: {inline}")
    print("## 2. the method apart from the lab")
    core = _py("core")
    print(f"core/ lines: {_lines(core)}")
    lab_in_core = [p for p in core if any(m in p.parts or p.stem == m for m in LAB_MODULES)]
    print(f"lab modules' lines still in core/: {_lines(lab_in_core)}")
    bench = sorted((ROOT / "bench").glob("*.py"))
    tests = sorted((ROOT / "tests").rglob("*.py"))
    b2t = sum(1 for _, m in _imports_any(bench) if m.split(".")[0] == "tests")
    t2b = sum(1 for _, m in _imports_any(tests) if m.split(".")[0] == "bench")
    print(f"bench -> tests imports: {b2t}; tests -> bench imports: {t2b}")
    print("## 3. one word per thing")
    for name in RATE_NAMES:
        print(f"identifier {name!r} in backend: {_identifier_count(name, backend)}")
    print(f"100 Hz defaults in backend (rate-like name = 100): {_count(_DEFAULT_100, backend)}")
    print("## 4. less to read")
    docs = [*ROOT.glob("*.md"), *(ROOT / "docs").rglob("*.md")]
    every = [*backend, *tests, *bench, *docs]
    issue_refs = _count(r"[Ii]ssue \d+", every)
    abs_paths = _count(r"(?<![\w.])/(?:work|home)/", every)
    print(f"'issue N' references in code and docs: {issue_refs}")
    print(f"absolute machine paths (/work/, /home/): {abs_paths}")
    print(f"ruff C901 findings at max-complexity 15: {_ruff_complexity(15)}")


_DEFAULT_100 = (
    r"\b(?:rate|sample_rate_hz|rate_hz|fs|sampling_rate_hz)\s*(?::\s*float\s*)?=\s*100(?:\.0)?\b"
)


def _imports_any(files: list[Path]) -> list[tuple[Path, str]]:
    out = []
    for p in files:
        try:
            tree = ast.parse(p.read_text(encoding="utf-8"))
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                out.append((p, node.module))
            elif isinstance(node, ast.Import):
                out.extend((p, a.name) for a in node.names)
    return out


def _ruff_complexity(limit: int) -> str:
    ruff = ROOT / ".venv" / "bin" / "ruff"
    exe = str(ruff) if ruff.exists() else "ruff"
    try:
        res = subprocess.run(
            [
                exe,
                "check",
                "--isolated",
                "--select",
                "C901",
                "--output-format",
                "concise",
                "--config",
                f"lint.mccabe.max-complexity={limit}",
                "backend/gaitdash",
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError:
        return "ruff not found"
    return str(sum(1 for line in res.stdout.splitlines() if "C901" in line))


if __name__ == "__main__":
    main()
