"""The package a notebook sees while it is graded: a build of morolab in which every function
that computes what the assignment asks students to write raises "this is the function you are
asked to write", and from which the grader is absent (its ``grading/`` holds only a stand-in for
the students' ``check()``). Under bubblewrap the build is mounted read-only where the package is,
so nothing else of morolab is in view.

Each exercise names what it withholds as ``"module:qualified.name"`` (``"profiles:_cubic"``,
``"robots.scara:RRRScara._ik"``): the package's one implementation of that math, so every public
path to it (``ptp``, ``ptp_many``, a Trajectory's coefficients) raises too. A name that is not in
the package is the grader's own bug, and the build says so instead of leaving the math in.
"""

from __future__ import annotations

import ast
import atexit
import compileall
import hashlib
import importlib.util
import os
import py_compile
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = ["build_package", "withheld_message", "STAND_IN"]

_PACKAGE = Path(__file__).resolve().parents[1]

#: What ``morolab.grading`` is inside the sandbox.
STAND_IN = '''"""While a notebook is graded the grader is not here: it runs the checks in its own process,
calling the functions this notebook defines."""

__all__ = ["check", "grading"]


def grading():
    """True: this notebook is being graded."""
    return True


class Graded:
    def __init__(self, key):
        self.key = key

    def __repr__(self):
        return f"{self.key}: the grader scores this exercise on its own"


def check(key, function=None, **options):
    """Nothing to do while the notebook is graded: the grader runs every case itself."""
    return Graded(key)
'''


def withheld_message(name: str, key: str, function: str) -> str:
    """What a withheld function says when it is called inside the sandbox."""
    asked = f" ({function})" if function else ""
    return (f"this is the function you are asked to write: morolab's {name} computes what exercise '{key}'{asked} "
            "asks for, so it is not available while your notebook is graded; write it yourself")


def _target(tree: ast.Module, qualname: str):
    node, parts = tree, qualname.split(".")
    for part in parts:
        kinds = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
        found = [n for n in getattr(node, "body", []) if isinstance(n, kinds) and n.name == part]
        if not found:
            return None
        node = found[-1]
    return node if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else None


def _withhold(path: Path, names: dict[str, str]) -> None:
    """Rewrite the functions ``names`` (qualified name -> message) of the module at ``path``: each
    body becomes a raise, everything else stays as it is, line for line."""
    lines = path.read_text(encoding="utf-8").splitlines()
    tree = ast.parse("\n".join(lines))
    spans = []
    for qualname, message in names.items():
        node = _target(tree, qualname)
        if node is None:
            raise RuntimeError(f"the grader withholds {path.stem}:{qualname}, which is not in the package: "
                               "update the exercise's withheld names")
        first = node.body[0]
        indent = lines[first.lineno - 1][: first.col_offset]
        if first.lineno == node.lineno or indent.strip():
            raise RuntimeError(f"{path.stem}:{qualname} has its body on its def line: the grader cannot withhold it")
        body = [f'{indent}"""Withheld while this notebook is graded."""',
                f"{indent}from morolab.errors import MorolabError", f"{indent}raise MorolabError({message!r})"]
        spans.append((first.lineno - 1, node.end_lineno, body))
    for start, end, body in sorted(spans, reverse=True):
        lines[start:end] = body
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _grouped(exercises) -> dict[str, dict[str, str]]:
    modules: dict[str, dict[str, str]] = {}
    for ex in exercises:
        for spec in ex.withheld:
            module, qualname = spec.split(":")
            modules.setdefault(module, {})[qualname] = withheld_message(qualname, ex.key, ex.function)
    return modules


def _left_out(folder: str, names: list[str]) -> list[str]:
    """What the build does not copy: the grader, and every file but a module's source and its
    compiled form for this interpreter (no other versions or optimisation levels, no backups,
    no compiled module without its source: nothing that could hold the withheld code)."""
    here = Path(folder)
    if here.name == "__pycache__":
        sources = {p.stem for p in here.parent.glob("*.py")}
        tag = f".{sys.implementation.cache_tag}.pyc"
        return [n for n in names if not (n.endswith(tag) and n[: -len(tag)] in sources)]
    return [n for n in names if here / n == _PACKAGE / "grading"
            or not (n.endswith(".py") or n == "__pycache__" or (here / n).is_dir())]


def _make(folder: Path, modules: dict[str, dict[str, str]]) -> None:
    """The build in ``folder/morolab``: the package's sources (their compiled modules too, still
    valid for the sources copied with their times), the withheld bodies and the grader's stand-in."""
    build = folder / "morolab"
    shutil.copytree(_PACKAGE, build, ignore=_left_out)
    (build / "grading").mkdir()
    (build / "grading" / "__init__.py").write_text(STAND_IN, encoding="utf-8")
    changed = [build / "grading" / "__init__.py"]
    for module, names in sorted(modules.items()):
        path = build.joinpath(*module.split(".")).with_suffix(".py")
        if not path.is_file():
            raise RuntimeError(f"the grader withholds functions of morolab.{module}, which is not in the package")
        _withhold(path, names)
        changed.append(path)
    for path in changed:  # compiled afresh, named where the sandbox sees them
        cached = Path(importlib.util.cache_from_source(str(path)))
        cached.unlink(missing_ok=True)
        py_compile.compile(str(path), cfile=str(cached), dfile=str(_PACKAGE / path.relative_to(build)), doraise=True)
    compileall.compile_dir(str(build), ddir=str(_PACKAGE), quiet=2, force=False)
    for here, dirs, files in os.walk(folder):  # readable by the sandbox's own user
        os.chmod(here, 0o755)
        for name in files:
            os.chmod(os.path.join(here, name), 0o644)


def build_package(exercises, root: Path | None = None) -> Path:
    """The folder of a morolab build for grading ``exercises`` (made once under ``root``, a
    folder of the grader's; by default one removed when the process ends): mount it where the
    package is."""
    modules = _grouped(exercises)
    key = hashlib.sha256(repr(sorted((m, sorted(n.items())) for m, n in modules.items())).encode()).hexdigest()[:16]
    root = Path(root) if root is not None else _default_root()
    root.mkdir(parents=True, exist_ok=True)
    done = root / key / "morolab"
    if done.is_dir():
        return done
    work = Path(tempfile.mkdtemp(dir=root, prefix=".build-"))
    try:
        _make(work, modules)
        os.chmod(work, 0o755)
        os.rename(work, root / key)  # whole or not at all: another process may have built it first
    except OSError:
        if not done.is_dir():
            raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return done


_ROOT: list[Path] = []


def _default_root() -> Path:
    if not _ROOT:
        root = Path(tempfile.mkdtemp(prefix="morolab-builds-"))
        os.chmod(root, 0o755)
        atexit.register(shutil.rmtree, root, True)
        _ROOT.append(root)
    return _ROOT[0]
