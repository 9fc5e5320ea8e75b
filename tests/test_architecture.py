"""The house's stated design is its real one: the import contract of ARCHITECTURE.md holds, it
fails when a forbidden import is added, and no logic is written twice in the package."""

from __future__ import annotations

import ast
import functools
import re
import shutil
from collections import defaultdict
from pathlib import Path

import pytest

from import_contract import LAYERS, check_package

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "morolab"


@functools.lru_cache(maxsize=1)
def _package_problems() -> list[str]:
    """What the contract finds in the package itself (a broken copy must find that, and more)."""
    return check_package(PACKAGE)


def test_the_package_keeps_its_contract():
    problems = _package_problems()
    assert not problems, "the import contract is broken:\n" + "\n".join(problems)


@pytest.fixture
def copy(tmp_path):
    """A copy of the package to break on purpose."""
    target = tmp_path / "morolab"
    shutil.copytree(PACKAGE, target, ignore=shutil.ignore_patterns("__pycache__"))
    return target


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + "\n" + text + "\n")


@pytest.mark.parametrize(
    "module, line, expected",
    [
        ("profiles/registry.py", "from ..trajectory import Trajectory", "room 'profiles' imports 'trajectory'"),
        ("trajectory.py", "def f():\n    from .planner import schedule", "room 'trajectory' imports 'planner'"),
        ("sim/sim_backend.py", "from ..relay import RelayBackend", "room 'sim' imports 'relay'"),
        ("backend.py", "import morolab.sim", "room 'backend' imports 'sim'"),
        ("planner/moves.py", "from ..profiles import _horner", "private name _horner"),
        ("viz.py", "def f(robot):\n    return robot._fk", "reaches for the private robot._fk"),
        ("planner/via_points.py", "from .. import widgets", "room 'planner' imports 'widgets'"),
    ],
    ids=["up", "up-in-a-function", "sideways", "absolute", "private-import", "private-reach", "from-package"],
)
def test_the_contract_fails_when_a_forbidden_import_is_added(copy, module, line, expected):
    assert check_package(copy) == _package_problems()  # the copy starts as clean as the package
    _append(copy / module, line)
    problems = check_package(copy)
    assert any(expected in p for p in problems), problems


@pytest.mark.parametrize(
    "module, line, expected",
    [
        ("planner/timing.py", "import matplotlib.pyplot as plt", "room 'planner' imports matplotlib, which only viz may use"),
        ("viz.py", "def f():\n    import ipywidgets", "room 'viz' imports ipywidgets, which only widgets may use"),
        ("sim/servo.py", "import serial", "room 'sim' imports serial, which only relay, sim.bus may use"),
        ("profiles/registry.py", "from sympy import symbols",
         "room 'profiles' imports sympy, which only symbolic may use"),
        ("motor.py", "import scipy", "imports scipy, a package no room may use yet"),
    ],
    ids=["matplotlib", "widgets-in-viz", "pyserial", "sympy", "unknown-package"],
)
def test_the_contract_fails_when_a_toolkit_leaves_its_room(copy, module, line, expected):
    assert check_package(copy) == _package_problems()
    _append(copy / module, line)
    assert any(expected in p for p in check_package(copy)), check_package(copy)


@pytest.mark.parametrize(
    "new, expected",
    [
        ("sim/timing.py", "2 modules named 'timing'"),
        ("planner/profile.py", "module names 'profile' and 'profiles' are a letter apart"),
        ("_motor.py", "module names '_motor' and 'motor' are a letter apart"),
        ("robots/scala.py", "module names 'scala' and 'scara' are a letter apart"),
    ],
    ids=["same-name", "plural", "underscore", "one-letter"],
)
def test_the_contract_fails_on_module_names_a_newcomer_confuses(copy, new, expected):
    assert check_package(copy) == _package_problems()
    (copy / new).write_text('"""A module of its own."""\n')
    assert any(expected in p for p in check_package(copy)), check_package(copy)


def test_the_contract_fails_on_a_long_function_and_an_unknown_room(copy):
    body = "\n".join(f"    x{i} = {i}" for i in range(61))
    _append(copy / "motor.py", f"def too_long():\n{body}")
    (copy / "newroom.py").write_text("from . import planner\n")
    problems = check_package(copy)
    assert any("too_long() is 62 lines, over 60" in p for p in problems), problems
    assert any("morolab.newroom is in no room" in p for p in problems), problems


def test_every_room_on_disk_is_in_the_contract():
    rooms = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
             if (p.suffix == ".py" or (p / "__init__.py").exists()) and p.name != "__pycache__"}
    listed = {room for layer in LAYERS for room in layer}
    assert rooms <= listed, f"rooms missing from the contract: {sorted(rooms - listed)}"


# ---- no logic written twice ------------------------------------------------------------------
_TOKEN = re.compile(r"[A-Za-z_]\w*|\d+\.?\d*(?:e-?\d+)?|\"[^\"]*\"|'[^']*'|\S")
_KEYWORDS = set(__import__("keyword").kwlist)


def _shape(line: str) -> str:
    """A line with its names, numbers and strings replaced by placeholders (keywords kept)."""
    out = []
    for tok in _TOKEN.findall(line):
        if tok[0] in "\"'":
            out.append("S")
        elif tok[0].isdigit():
            out.append("N")
        elif tok[0].isalpha() or tok[0] == "_":
            out.append(tok if tok in _KEYWORDS else "n")
        else:
            out.append(tok)
    return " ".join(out)


def _code_lines(path: Path) -> list[tuple[int, str]]:
    """(line number, shape) of each line of logic: the lines of function bodies, without blanks,
    comments, docstrings, imports or lone brackets (module and class level hold declarations)."""
    text = path.read_text()
    inside, skip = set(), set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside.update(range(node.body[0].lineno, node.end_lineno + 1))
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            doc = node.body[0] if node.body else None
            if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant) and isinstance(doc.value.value, str):
                skip.update(range(doc.lineno, doc.end_lineno + 1))
    out = []
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip() if not raw.strip().startswith(("'", '"', "f'", 'f"')) else raw.strip()
        if i not in inside or i in skip or not line or line.startswith(("import ", "from ", "@")) or len(line) <= 3:
            continue
        out.append((i, _shape(line)))
    return out


def find_clones(root: Path, window: int = 6) -> list[str]:
    """Places where ``window`` consecutive logic lines have the same shape as elsewhere."""
    seen: dict[tuple[str, ...], list[tuple[str, int]]] = defaultdict(list)
    for path in sorted(root.rglob("*.py")):
        lines = _code_lines(path)
        for k in range(len(lines) - window + 1):
            chunk = tuple(shape for _, shape in lines[k : k + window])
            if len(set(chunk)) < 3:  # a run of near-identical lines is a table, not logic
                continue
            seen[chunk].append((str(path.relative_to(root.parent)), lines[k][0]))
    clones = []
    for places in seen.values():
        if len(places) > 1:
            clones.append(" ~ ".join(f"{f}:{n}" for f, n in places))
    return clones


def test_the_clone_finder_sees_a_copied_function(copy):
    src = (copy / "planner" / "timing.py").read_text()
    body = src[src.index("def durations("):src.index("def _total(")]
    _append(copy / "planner" / "options.py", body.replace("def durations(", "def durations_again("))
    assert any("options.py" in c and "timing.py" in c for c in find_clones(copy))


def test_no_logic_is_written_twice_in_the_package():
    clones = find_clones(PACKAGE)
    assert not clones, "six or more lines of the same logic stand in two places:\n" + "\n".join(clones)


# ---- and none in the firmware or its harness -------------------------------------------------
_C_TOKEN = re.compile(r"[A-Za-z_]\w*|0[xX][0-9a-fA-F]+|\d+\.?\d*[uUlLfF]*|\"(?:\\.|[^\"\\])*\"|'(?:\\.|[^'\\])*'|\S")
_C_KEYWORDS = {"if", "else", "for", "while", "do", "return", "switch", "case", "break", "continue", "static",
               "const", "struct", "sizeof", "void", "int", "unsigned", "char", "bool", "true", "false"}


def _c_shape(line: str) -> str:
    out = []
    for tok in _C_TOKEN.findall(line):
        if tok[0] in "\"'":
            out.append("S")
        elif tok[0].isdigit():
            out.append("N")
        elif tok[0].isalpha() or tok[0] == "_":
            out.append(tok if tok in _C_KEYWORDS else "n")
        else:
            out.append(tok)
    return " ".join(out)


def _c_code_lines(path: Path) -> list[tuple[int, str]]:
    """(line number, shape) of each line of C/C++ logic: the indented lines of function bodies,
    without comments, blank lines, lone braces, preprocessor lines and data-table rows (lines of
    numbers, strings and commas). Declarations at file level (signatures among them) are not logic."""
    text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), path.read_text(), flags=re.S)
    out = []
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("//", 1)[0].strip()
        if not raw[:1].isspace() or len(line) <= 3 or line.startswith("#"):
            continue
        shape = _c_shape(line)
        if set(shape.split()) <= {"N", "S", ",", "{", "}", "-", "(", ")", "n"} and "N" in shape and "(" not in shape:
            continue  # a row of a data table
        out.append((i, shape))
    return out


def find_c_clones(root: Path, window: int = 6) -> list[str]:
    """Places in the firmware and its harness where ``window`` consecutive logic lines have the
    same shape as elsewhere."""
    seen: dict[tuple[str, ...], list[tuple[str, int]]] = defaultdict(list)
    files = sorted(p for p in root.rglob("*") if p.suffix in (".c", ".cpp", ".h", ".ino"))
    for path in files:
        lines = _c_code_lines(path)
        for k in range(len(lines) - window + 1):
            chunk = tuple(shape for _, shape in lines[k : k + window])
            if len(set(chunk)) < 3:
                continue
            seen[chunk].append((str(path.relative_to(root.parent)), lines[k][0]))
    return [" ~ ".join(f"{f}:{n}" for f, n in places) for places in seen.values() if len(places) > 1]


def test_the_c_clone_finder_sees_a_copied_function(tmp_path):
    source = (ROOT / "arduino" / "morolab_relay" / "track_core.cpp").read_text()
    (tmp_path / "fw").mkdir()
    (tmp_path / "fw" / "a.cpp").write_text(source)
    (tmp_path / "fw" / "b.cpp").write_text(source.replace("track_", "copied_"))
    assert any("a.cpp" in c and "b.cpp" in c for c in find_c_clones(tmp_path / "fw"))


def test_no_logic_is_written_twice_in_the_firmware():
    clones = find_c_clones(ROOT / "arduino")
    assert not clones, "six or more lines of the same logic stand in two places:\n" + "\n".join(clones)


# ---- the firmware compares times one way (arduino/morolab_relay/elapsed.h) ------------------------
_CAST_DIFFERENCE = re.compile(r"\(\s*(u?)int32_t\s*\)\s*\(((?:[^()]|\([^()]*\))*?\s-\s(?:[^()]|\([^()]*\))*?)\)")
_TIME_WORD = re.compile(r"ms|now|stamp|since|started|millis|_at\b|due|tick", re.I)


def raw_time_differences(text: str) -> list[str]:
    """Lines of firmware source that take a difference of two times by a cast of their own: any
    unsigned one, or a signed one of times (``ms_from``/``ms_passed`` in elapsed.h are the one
    way: an unsigned difference makes a time a millisecond ahead 49 days past)."""
    out = []
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("//", 1)[0]
        for m in _CAST_DIFFERENCE.finditer(line):
            if m.group(1) == "u" or _TIME_WORD.search(m.group(2)):
                out.append(f"{i}: {m.group(0)}")
    return out


def test_the_time_rule_sees_an_unsigned_difference_and_a_signed_one_of_times():
    held = "if (r->pending_pwm && (uint32_t)(carried_ms - r->pending_since) >= RELAY_FOLLOW_SURE_MS) {"
    late = "  int32_t late = (int32_t)(carried_ms - stamp);   // ms the dead reckoning is past the reading"
    fine = "    int32_t part = (int32_t)r->rotor_gain * (int32_t)(reaction_ms > 100 ? 100 : reaction_ms);"
    assert len(raw_time_differences("\n".join([held, late, fine]))) == 2


def test_the_firmware_takes_every_time_difference_through_elapsed_h():
    sources = sorted((ROOT / "arduino" / "morolab_relay").glob("*.c*")) + [ROOT / "arduino" / "morolab_relay" / "morolab_relay.ino"]
    found = [f"{p.name}:{hit}" for p in sources for hit in raw_time_differences(p.read_text())]
    assert not found, "compare times with ms_from or ms_passed (elapsed.h):\n" + "\n".join(found)
