"""The package a notebook sees while it is graded: a build of morolab in which every room that
computes what the assignment asks students to write is withheld whole, and from which the grader
is absent (its ``grading/`` holds only a stand-in for the students' ``check()``). Under
bubblewrap the build is mounted read-only where the package is, so nothing else of morolab is in
view.

Each exercise names its rooms in ``Exercise.withheld``: modules or packages of morolab by their
dotted path (``"profiles"``, ``"robots"``, ``"planner.timing"``), a concern each, not a list of
functions. A withheld room keeps its names and its plain data, so ``import morolab`` works and a
notebook runs, but nothing in it computes: every function and method it defines, at any depth
(nested functions and lambdas too), raises "this is the function you are asked to write", and
its docstrings and comments are gone (no formula, no example's output). A value the room
computes with its own functions while it is imported (``PAPER = Servo.paper()``) is withheld
with them: its name is there, and any use of it raises the same. What the build does not hold
no route reaches, by name or dynamically.

A room that is not in the package is the grader's own bug (a room renamed or moved), and the
build says which exercise names it instead of leaving the math in.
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

__all__ = ["build_package", "withheld_rooms", "room_files", "STAND_IN", "WITHHELD_MODULE"]

_PACKAGE = Path(__file__).resolve().parents[1]
#: Changes whenever what a build holds changes (builds are cached under this key).
_FORM = "rooms-1"

#: What ``morolab.grading`` is inside the sandbox.
STAND_IN = '''"""While a notebook is graded the grader is not here: it runs the checks in its own process,
calling the functions this notebook defines."""

__all__ = ["check", "grading"]


def grading():
    """True: this notebook is being graded."""
    return True


class Graded:
    """What a check gives while the notebook is graded: no points here (the grader's own run of
    the cases is the grade), so a cell that compares them, as nbgrader's test cells do
    (``assert report.earned == report.points``), runs through instead of raising."""

    def __init__(self, key):
        self.key = key
        self.earned = self.points = None
        self.cases = ()

    def __repr__(self):
        return f"{self.key}: the grader scores this exercise on its own"


def check(key, function=None, *parameters, **options):
    """Nothing to do while the notebook is graded: the grader runs every case itself."""
    return Graded(key)
'''

#: ``morolab/_withheld.py`` in the build (the package has no such module): what a withheld
#: room's functions raise, and what stands for a value it computes.
WITHHELD_MODULE = '''"""What a withheld room of morolab raises instead of computing, while a notebook is graded
(this module exists only in the grader's build of the package)."""

from .errors import MorolabError

#: Each withheld room and the exercises it is withheld for.
ROOMS = {rooms!r}


class WithheldError(MorolabError):
    """A function (or a value) of a withheld room was used."""


def message(room, name):
    return ("this is the function you are asked to write: morolab." + room + " computes what "
            + ROOMS.get(room, "this assignment") + " asks for, so all of it (" + name + " too) is withheld "
            "while your notebook is graded; write it yourself")


def stop(room, name):
    raise WithheldError(message(room, name))


class WithheldValue:
    """A value a withheld room computes when it is imported: any use of it raises, and its
    attributes are withheld values too (so the rooms that name it still import)."""

    __slots__ = ("_room", "_name")

    def __init__(self, room, name):
        object.__setattr__(self, "_room", room)
        object.__setattr__(self, "_name", name)

    def __getattr__(self, attr):
        if attr.startswith("__") and attr.endswith("__"):
            raise AttributeError(attr)
        return WithheldValue(self._room, self._name + "." + attr)

    def __repr__(self):
        return "<withheld while this notebook is graded: morolab." + self._room + "." + self._name + ">"

    def _use(self, *args, **kwargs):
        stop(self._room, self._name)

    __call__ = __mro_entries__ = __iter__ = __len__ = __bool__ = __float__ = __int__ = __index__ = __complex__ = _use
    __getitem__ = __setitem__ = __contains__ = __setattr__ = __delattr__ = __array__ = _use
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = __truediv__ = __rtruediv__ = _use
    __floordiv__ = __rfloordiv__ = __mod__ = __rmod__ = __pow__ = __rpow__ = __matmul__ = __rmatmul__ = _use
    __neg__ = __pos__ = __abs__ = __lt__ = __le__ = __gt__ = __ge__ = __round__ = __trunc__ = _use
'''

_STOP, _VALUE, _ERROR = "_withheld_stop", "_withheld_value", "_withheld_error"


def withheld_rooms(exercises) -> dict[str, list]:
    """The rooms ``exercises`` withhold, each with the exercises that withhold it."""
    rooms: dict[str, list] = {}
    for ex in exercises:
        for room in ex.withheld:
            rooms.setdefault(room, []).append(ex)
    return rooms


def room_files(room: str, exercises=(), package: Path | None = None) -> list[Path]:
    """The source files of room ``room`` (a module, or every module of a package) in ``package``
    (morolab's own by default); a room that is not there is refused, naming the exercises that
    withhold it."""
    base = (package or _PACKAGE).joinpath(*room.split("."))
    if base.with_suffix(".py").is_file():
        return [base.with_suffix(".py")]
    if (base / "__init__.py").is_file():
        return sorted(p for p in base.rglob("*.py") if "__pycache__" not in p.parts)
    who = ", ".join(f"'{ex.key}'" for ex in exercises) or "an exercise"
    raise RuntimeError(f"exercise {who} withholds morolab.{room}, which is not in the package (renamed or moved?): "
                       "name in its Exercise.withheld the module or package that now computes what it asks for")


def _asked(exercises) -> str:
    named = [f"'{ex.key}'" + (f" ({ex.function})" if ex.function else "") for ex in exercises]
    return ("exercise " if len(named) == 1 else "exercises ") + " and ".join(named)


def _call(function: str, *args: str) -> ast.Call:
    return ast.Call(ast.Name(function, ast.Load()), [ast.Constant(a) for a in args], [])


def _bound(stmt: ast.stmt) -> list[str]:
    """The names a statement binds in its own scope (not inside the functions or classes it
    defines)."""
    if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return [stmt.name]
    names, todo = [], [stmt]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store) and node.id not in names:
            names.append(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif not isinstance(node, (ast.Lambda, ast.comprehension)):
            todo.extend(ast.iter_child_nodes(node))
    return names


#: What cannot run a withheld function or use a withheld value: a statement made only of these
#: (``x = 3``, ``name: str``, ``ROBOTS = {"a": A}``) needs no guard.
_INERT = (ast.Constant, ast.Name, ast.Attribute, ast.Tuple, ast.List, ast.Dict, ast.Set, ast.expr_context,
          ast.Assign, ast.AnnAssign, ast.Expr, ast.Pass)


def _inert(stmt: ast.stmt) -> bool:
    """Whether importing ``stmt`` can use nothing of the room (a class's or a function's body
    aside: their statements are guarded one by one, or never run)."""
    if getattr(stmt, "decorator_list", None):
        return False  # a decorator is a call: a registry's, or a dataclass whose __post_init__ is withheld
    if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef)):
        heads = [*stmt.args.defaults, *(d for d in stmt.args.kw_defaults if d)]
    elif isinstance(stmt, ast.ClassDef):
        if stmt.bases or stmt.keywords:
            return False  # a base may be a withheld value, and subclassing one is a use of it
        heads = []
    else:
        heads = [stmt]
    return all(isinstance(n, _INERT) for h in heads for n in ast.walk(h))


def _is_docstring(stmt: ast.stmt) -> bool:
    return isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant) and isinstance(stmt.value.value, str)


class _Withhold(ast.NodeTransformer):
    """Rewrites one module of a withheld room: every function body (and lambda) a raise, every
    docstring gone, and every statement run at import guarded, so that a value it computes with
    the room's own functions becomes a withheld value instead of failing the import."""

    def __init__(self, room: str):
        self.room, self.scope = room, []

    def _stop(self, name: str) -> ast.Call:
        return _call(_STOP, self.room, name)

    def _guard(self, body: list[ast.stmt]) -> list[ast.stmt]:
        out = []
        for stmt in body:
            if _is_docstring(stmt):
                continue
            if isinstance(stmt, (ast.Import, ast.ImportFrom, ast.Pass)):
                out.append(stmt)
                continue
            inert = _inert(stmt)
            stmt = self.visit(stmt)
            if inert:
                out.append(stmt)
                continue
            prefix = ".".join(self.scope + [""])
            spare = [ast.Assign([ast.Name(n, ast.Store())], _call(_VALUE, self.room, prefix + n)) for n in _bound(stmt)]
            out.append(ast.Try([stmt], [ast.ExceptHandler(ast.Name(_ERROR, ast.Load()), None, spare or [ast.Pass()])],
                               [], []))
        return out or [ast.Pass()]

    def visit_FunctionDef(self, node):
        node.decorator_list = [self.visit(d) for d in node.decorator_list]
        node.args = self.visit(node.args)
        node.body = [ast.Expr(self._stop(".".join(self.scope + [node.name])))]
        return node

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Lambda(self, node):
        node.args = self.visit(node.args)
        node.body = self._stop(".".join(self.scope + ["<lambda>"]))
        return node

    def visit_ClassDef(self, node):
        node.decorator_list = [self.visit(d) for d in node.decorator_list]
        node.bases = [self.visit(b) for b in node.bases]
        self.scope.append(node.name)
        node.body = self._guard(node.body)
        self.scope.pop()
        return node

    def module(self, tree: ast.Module, label: str) -> ast.Module:
        body = [s for s in tree.body if not _is_docstring(s)]
        future = [s for s in body if isinstance(s, ast.ImportFrom) and s.module == "__future__"]
        prelude = ast.parse(f"from morolab._withheld import WithheldError as {_ERROR}, stop as {_STOP}, "
                            f"WithheldValue as {_VALUE}").body
        note = ast.Expr(ast.Constant(f"Withheld while this notebook is graded: {label}."))
        rest = self._guard([s for s in body if s not in future])
        return ast.fix_missing_locations(ast.Module([note, *future, *prelude, *rest], []))


def _withhold_file(path: Path, room: str, label: str) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    path.write_text(ast.unparse(_Withhold(room).module(tree, label)) + "\n", encoding="utf-8")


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


def _make(folder: Path, rooms: dict[str, list]) -> None:
    """The build in ``folder/morolab``: the package's sources (their compiled modules too, still
    valid for the sources copied with their times), the withheld rooms rewritten, the grader's
    stand-in and the withheld rooms' own module."""
    build = folder / "morolab"
    shutil.copytree(_PACKAGE, build, ignore=_left_out)
    (build / "grading").mkdir()
    (build / "grading" / "__init__.py").write_text(STAND_IN, encoding="utf-8")
    asked = {room: _asked(exercises) for room, exercises in sorted(rooms.items())}
    (build / "_withheld.py").write_text(WITHHELD_MODULE.format(rooms=asked), encoding="utf-8")
    changed = [build / "grading" / "__init__.py", build / "_withheld.py"]
    for room, exercises in sorted(rooms.items()):
        for source in room_files(room, exercises):
            path = build / source.relative_to(_PACKAGE)
            if path not in changed:
                _withhold_file(path, room, f"morolab.{room}, for {asked[room]}")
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
    rooms = withheld_rooms(exercises)
    for room, withholding in rooms.items():
        room_files(room, withholding)  # a room that is not in the package is refused before anything is built
    spec = sorted((room, sorted(ex.key for ex in exs)) for room, exs in rooms.items())
    key = hashlib.sha256(repr((_FORM, spec)).encode()).hexdigest()[:16]
    root = Path(root) if root is not None else _default_root()
    root.mkdir(parents=True, exist_ok=True)
    done = root / key / "morolab"
    if done.is_dir():
        return done
    work = Path(tempfile.mkdtemp(dir=root, prefix=".build-"))
    try:
        _make(work, rooms)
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
