"""One word per concept in identifiers (CONTRIBUTING.md, "Words"): in the code (services/,
api/ and frontend/js) a stored trial is a ``trial`` and a stored session a ``session``;
"walk" and "visit" are the clinician's words and stay in the text (labels, PDF, error
sentences), the URL paths and the JSON keys of the public API. What walking itself means
(the motion, the simulator's walk, the walk part of a recording) keeps its word: the
allow-lists below."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "backend" / "gaitdash"
#: the layers whose names speak of stored trials and sessions
CHECKED = ("services", "api")
WORDS = re.compile(r"visit|walk", re.IGNORECASE)

#: names that keep "walk": walking as motion or the simulator's walk, the walk part of a
#: recording (its start on the analysis's or the session's clock), and the response model
#: class names of the public OpenAPI document
ALLOWED = {
    "walking",  # the motion: a flag or a block of walking samples
    "_set_walk",  # gives the simulator its walk (gait, speed, turns, swap)
    "_set_walking",  # the simulator walks or stands
    "WALK_SWAP_CHOICES",  # the simulator's named sensor swaps of a walk
    "walk_start_s",  # where the walking part of a recording starts (a recording's metadata)
    "WALK_START",  # an export's time origin: the walk part's first sample
    "walk_time_columns",
    "walk_session_offset_s",
    "VisitAnalysisOut",  # OpenAPI schema names: the public document stays as it is
    "VisitWalkOut",
}


def _python_files() -> list[Path]:
    return sorted(p for layer in CHECKED for p in (PACKAGE / layer).rglob("*.py"))


def _class_fields(tree: ast.Module) -> set[int]:
    """ids of the target nodes of class-body field declarations (pydantic schemas' fields
    are the API's JSON keys, which keep the clinician's words)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if isinstance(stmt, ast.AnnAssign):
                    out.add(id(stmt.target))
    return out


def _names(path: Path) -> list[tuple[int, str]]:
    """(line, name) of every name the module defines: functions, classes, arguments,
    assigned variables and attributes, loop and comprehension variables, imports' aliases
    and dataclass fields (not the fields of ``api/schemas.py``: JSON keys)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _class_fields(tree) if path.name == "schemas.py" and path.parent.name == "api" else set()
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            found.append((node.lineno, node.name))
        elif isinstance(node, ast.arg):
            found.append((node.lineno, node.arg))
        elif (
            isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store) and id(node) not in skip
        ):
            found.append((node.lineno, node.id))
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            found.append((node.lineno, node.attr))
        elif isinstance(node, ast.alias):
            found.append((node.lineno, node.asname or node.name.split(".")[-1]))
    return found


def test_services_and_api_say_trial_and_session():
    """No module, function, class, argument or variable of services/ and api/ says walk or
    visit for a stored trial or session."""
    bad = [
        f"{path.relative_to(PACKAGE)}:{line}: {name}"
        for path in _python_files()
        for line, name in _names(path)
        if WORDS.search(name) and name not in ALLOWED
    ]
    bad += [str(p.relative_to(PACKAGE)) for p in _python_files() if WORDS.search(p.stem)]
    assert not bad, "say trial / session in identifiers (CONTRIBUTING.md, Words):\n" + "\n".join(
        bad
    )


def test_the_scan_sees_a_walk_named_variable(tmp_path):
    """The scan finds the names it is meant to find (a test that can fail)."""
    src = tmp_path / "m.py"
    src.write_text(
        "def pooled_visit(walks):\n"
        "    for walk in walks:\n"
        "        by_walk = {walk: 1}\n"
        "    return [w for w in walks]\n"
    )
    names = {n for _, n in _names(src) if WORDS.search(n)}
    assert names == {"pooled_visit", "walks", "walk", "by_walk"}


def test_the_allow_list_is_in_use():
    """Every allowed name still exists in services/ or api/ (a stale entry would hide a
    new use of the same word)."""
    used = {name for path in _python_files() for _, name in _names(path)}
    assert ALLOWED <= used, sorted(ALLOWED - used)


JS = PACKAGE.parents[1] / "frontend" / "js"
#: strings, comments and template literals of JavaScript, or a name
_JS_TOKEN = re.compile(
    r"//[^\n]*|/\*.*?\*/|\"(?:\\.|[^\"\\\n])*\"|'(?:\\.|[^'\\\n])*'|`(?:\\.|[^`\\])*`"
    r"|[A-Za-z_$][\w$]*",
    re.DOTALL,
)
#: the JSON keys of the API the page reads, which keep the clinician's words
JS_ALLOWED = {"walks", "walking_aid", "walking_speed_m_s"}


def _js_names(text: str) -> list[str]:
    """The names of a JavaScript source: outside strings and comments, and inside a template
    literal's ``${...}`` (strings in there left out too)."""
    out = []
    for m in _JS_TOKEN.finditer(text):
        tok = m.group(0)
        if tok[0] == "`":
            for expr in re.findall(r"\$\{([^}]*)\}", tok):
                out += _js_names(re.sub(r"\"[^\"]*\"|'[^']*'", "", expr))
        elif tok[0] not in "/\"'":
            out.append(tok)
    return out


def test_the_page_says_trial_and_session():
    """frontend/js names (and module file names) say trial and session, not walk or visit;
    the page's text keeps the clinician's words."""
    bad = []
    for path in sorted(JS.rglob("*.js")):
        where = str(path.relative_to(JS))
        if WORDS.search(path.stem):
            bad.append(where)
        names = set(_js_names(path.read_text(encoding="utf-8")))
        bad += [f"{where}: {n}" for n in sorted(names - JS_ALLOWED) if WORDS.search(n)]
    assert not bad, "say trial / session in identifiers (CONTRIBUTING.md, Words):\n" + "\n".join(
        bad
    )


def test_the_javascript_scan_sees_names_not_text():
    """The JavaScript scan finds names, in code and in a template's ``${...}``, and skips
    strings and comments (a test that can fail)."""
    src = 'const walkName = (t) => `Walk ${t.number} of ${visit ? "a visit" : x}`; // walks'
    assert {n for n in _js_names(src) if WORDS.search(n)} == {"walkName", "visit"}
