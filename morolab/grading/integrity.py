"""Integrity flags for the instructor to look at (never a grade by themselves, unless the
assignment says ``on_forbidden = "zero"``): answers that use a morolab function the exercise asks
students to write themselves, code that reaches for things dynamically (where no reading of the
source can tell what it uses), and answers identical across the class once names, comments and
docstrings are set aside.

A forbidden name is caught however it is reached by name: ``ml.cubic_coefficients``,
``from morolab.profiles import cubic_coefficients as c``, an alias (``m = ml``,
``def f(m): m.cubic_coefficients``), ``getattr(x, "cubic_coefficients")``; so is any use of a
room the sandbox's build withholds (``from morolab import symbolic``, ``ml.robots.scara``).
Dynamic access is flagged wherever it appears: ``exec``, ``eval``, ``compile``, ``__import__``,
importlib, ``vars``, ``globals``, ``getattr`` with a computed name, ``sys.modules``, pickle,
marshal, base64, pydoc, timeit, reading files (the package's among them), sympy's parsing of
text, and reaching into the grader (``ml.grading.exercises``). These are a second line: the
build is what keeps the implementations out of reach.

Only the standard library is used here, so the grader can read a notebook in a small process of
its own (:mod:`~morolab.grading.reading`).
"""

from __future__ import annotations

import ast
import hashlib

from .runner import strip_magics

__all__ = ["forbidden_uses", "Survey", "dynamic_uses", "answer_hash", "parse_cells"]

#: Built-in functions that run or reach code by a name computed at run time.
DYNAMIC_CALLS = frozenset({"exec", "eval", "compile", "__import__", "vars", "globals", "locals", "open",
                           "breakpoint", "attrgetter", "methodcaller"})
#: Modules whose use hides what a notebook calls, or reads code or data from files.
DYNAMIC_MODULES = frozenset({"importlib", "imp", "pickle", "cPickle", "marshal", "base64", "binascii", "codecs",
                             "zlib", "bz2", "lzma", "gzip", "zipfile", "tarfile", "zipimport", "pkgutil", "runpy",
                             "inspect", "dis", "types", "ctypes", "gc", "builtins", "__builtin__", "linecache",
                             "shelve", "copyreg", "dill", "cloudpickle", "joblib", "io", "pathlib", "glob", "shutil",
                             "subprocess", "site", "sysconfig", "operator", "code", "codeop", "pydoc", "timeit",
                             "cProfile", "profile", "pdb", "bdb", "doctest", "trace", "logging.config",
                             "multiprocessing"})
#: Attributes that open a module's or a function's insides.
DYNAMIC_ATTRIBUTES = frozenset({"__dict__", "__file__", "__path__", "__spec__", "__loader__", "__code__", "__globals__",
                                "__builtins__", "__subclasses__", "__closure__", "__getattribute__", "__reduce__",
                                "__reduce_ex__", "__wrapped__", "__func__", "__self__", "__module__", "f_back",
                                "f_globals", "f_locals", "f_code", "gi_frame", "tb_frame", "_getframe", "modules",
                                "meta_path", "path_hooks", "read_text", "read_bytes", "get_data", "getsource",
                                "__import__", "sympify", "parse_expr", "lambdastr", "get_field", "get_type_hints"})
#: What the students' notebooks may use of the grading room: the check and the flag.
STUDENT_GRADING = frozenset({"check", "grading"})


def parse_cell(source: str) -> tuple[ast.Module | None, str]:
    """One code cell parsed as the runner compiles it, or None and why the grader cannot read it."""
    try:
        return ast.parse(strip_magics(source)), ""
    except SyntaxError as err:
        where = f", line {err.lineno}" if err.lineno else ""
        return None, f"it is not valid Python ({str(err.msg)[:80]}{where})"
    except (RecursionError, MemoryError):
        return None, "it is nested too deeply for the grader to read"
    except ValueError as err:
        return None, f"it is not valid Python ({str(err)[:80]})"


def parse_cells(sources: list[str]) -> list[ast.Module | None]:
    """Each code cell parsed (None where it is not valid Python)."""
    return [parse_cell(source)[0] for source in sources]


def _root(node):
    """The name an attribute chain starts from, through calls and subscripts (``ml.robot(x).ik``
    starts from ``ml``), and the chain as text; (None, "") when it starts elsewhere."""
    names = []
    while True:
        if isinstance(node, ast.Attribute):
            names.append(node.attr)
            node = node.value
        elif isinstance(node, ast.Call):
            node = node.func
        elif isinstance(node, ast.Subscript):
            node = node.value
        elif isinstance(node, ast.Name):
            return node.id, ".".join([node.id, *names[::-1]])
        else:
            return None, ""


def _other_modules(trees) -> set[str]:
    """Names bound by importing a module that is not morolab (``np``, ``sp``, ``math``):
    attributes reached from these are not morolab's."""
    names, morolab = set(), set()
    for tree in trees:
        for node in ast.walk(tree) if tree is not None else ():
            if isinstance(node, ast.Import):
                for a in node.names:
                    bound = (a.asname or a.name).split(".")[0]
                    (morolab if a.name.split(".")[0] == "morolab" else names).add(bound)
            elif isinstance(node, ast.ImportFrom):
                for a in node.names:
                    (morolab if (node.module or "").split(".")[0] == "morolab" else names).add(a.asname or a.name)
    return names - morolab - _rebound(trees)


def _rebound(trees) -> set[str]:
    """Names the notebook also assigns or takes as parameters: no longer known to be a module."""
    out = set()
    for tree in trees:
        for node in ast.walk(tree) if tree is not None else ():
            if isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
                out.add(node.id)
            elif isinstance(node, ast.arg):
                out.add(node.arg)
    return out


def _in_room(path: str, rooms) -> bool:
    """Whether the module ``morolab.<path>`` is (in) one of ``rooms`` (dotted paths)."""
    return any(path == room or path.startswith(room + ".") for room in rooms)


def _import_hits(node, forbidden: set[str], rooms=()) -> list[str]:
    hits = []
    if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "morolab":
        parts = set((node.module or "").split("."))
        inside = (node.module or "").partition(".")[2]
        for a in node.names:
            if a.name == "*":
                hits.append(f"from {node.module} import *")
            elif a.name in forbidden or parts & forbidden or _in_room(f"{inside}.{a.name}".lstrip("."), rooms):
                hits.append(f"{node.module}.{a.name}")
    elif isinstance(node, ast.Import):
        hits += [a.name for a in node.names if a.name.split(".")[0] == "morolab"
                 and (set(a.name.split(".")) & forbidden or _in_room(a.name.partition(".")[2], rooms))]
    return hits


def _room_reached(node: ast.Attribute, rooms) -> bool:
    """``ml.robots`` or ``m.planner.line``: an attribute chain whose last steps name a room."""
    _, chain = _root(node)
    parts = chain.split(".")[1:]
    return any(parts[-len(r.split(".")):] == r.split(".") and len(parts) >= len(r.split(".")) for r in rooms)


def forbidden_uses(trees, forbidden, rooms=(), *, limit: int | None = None) -> list[str]:
    """Where the notebook reaches a forbidden morolab name, or any room of ``rooms`` (dotted
    paths under morolab: what the sandbox's build withholds; see the module's note). An attribute
    counts unless its chain starts from another module (``np.linalg.solve``). Returns short
    descriptions (cell numbers count from 1, code cells only), in the order met, the first
    ``limit`` of them (all, by default).

    >>> forbidden_uses(parse_cells(["import morolab as ml", "ml.cubic_coefficients(0, 1, 1)"]),
    ...                ["cubic_coefficients"])
    ['ml.cubic_coefficients (code cell 2)']
    """
    return Survey(trees).forbidden_uses(forbidden, rooms, limit=limit)


class Survey:
    """One walk of a notebook's code cells that answers :func:`forbidden_uses` for any number of
    exercises: the grader asks it for each of the class's exercises, and a notebook of tens of
    thousands of lines costs one walk (and a look-up per exercise), not one walk per exercise.

    >>> survey = Survey(parse_cells(["import morolab as m", "m.robots.scara.ik(1)", "import numpy as np; np.ptp"]))
    >>> survey
    Survey(4 attributes, 2 imports and getattrs)
    >>> survey.forbidden_uses(["ptp"], ["robots"])
    ['m.robots (code cell 2)']
    """

    def __init__(self, trees):
        self.safe = _other_modules(trees)
        # each use as (its place in the walk, its cell, its node): sorted on the place, the uses
        # of any set of names come out in the walk's order
        self._attributes: dict[str, list] = {}    # attribute name -> its uses
        self._others: list = []                   # imports and getattr calls
        self._text: dict[int, str | None] = {}   # an attribute's hit text by place (None: not morolab's)
        place = 0
        for i, tree in enumerate(trees, start=1):
            for node in ast.walk(tree) if tree is not None else ():
                if isinstance(node, ast.Attribute):
                    self._attributes.setdefault(node.attr, []).append((place, i, node))
                elif isinstance(node, (ast.Import, ast.ImportFrom)) or _is_getattr(node):
                    self._others.append((place, i, node))
                else:
                    continue
                place += 1

    def __repr__(self) -> str:
        attributes = sum(map(len, self._attributes.values()))
        return f"Survey({attributes} attributes, {len(self._others)} imports and getattrs)"

    def forbidden_uses(self, forbidden, rooms=(), *, limit: int | None = None) -> list[str]:
        """:func:`forbidden_uses` of the surveyed cells."""
        forbidden, rooms = set(forbidden), tuple(rooms)
        if not forbidden and not rooms:
            return []
        # a room is reached by an attribute named as its last part (ml.robots, m.planner.line)
        names = forbidden | {room.rsplit(".", 1)[-1] for room in rooms}
        met = [use for name in names for use in self._attributes.get(name, ())] + self._others
        found: dict[str, None] = {}  # in the order met, each once: a set's cost, not a list's
        for place, i, node in sorted(met, key=lambda use: use[0]):
            found.update((f"{hit} (code cell {i})", None) for hit in self._hits(place, node, forbidden, rooms))
            if limit is not None and len(found) >= limit:
                break
        return list(found)[:limit]

    def _hits(self, place: int, node, forbidden: set[str], rooms: tuple) -> list[str]:
        if isinstance(node, ast.Attribute):
            if not (node.attr in forbidden or _room_reached(node, rooms)):
                return []
            if place not in self._text:
                root, _ = _root(node)
                self._text[place] = None if root in self.safe else ast.unparse(node)[:80]
            return [] if self._text[place] is None else [self._text[place]]
        if isinstance(node, ast.Call):  # getattr(x, name): a computed name may be any of them
            name = node.args[1]
            if not isinstance(name, ast.Constant) or name.value in forbidden:
                return [f"getattr({ast.unparse(node.args[0])}, {ast.unparse(name)})"[:120]]
            return []
        return _import_hits(node, forbidden, rooms)


def _is_call(node, name: str) -> bool:
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == name


def _is_getattr(node) -> bool:
    """``getattr(x, name)``: a name reached through a value the notebook computes or spells out."""
    return _is_call(node, "getattr") and len(node.args) >= 2


def _dynamic(node) -> str | None:
    """What is dynamic about one node, or None."""
    if isinstance(node, ast.Name) and node.id in DYNAMIC_CALLS | {"getattr", "__builtins__"}:
        if node.id != "getattr":
            return node.id
    elif isinstance(node, (ast.Import, ast.ImportFrom)):
        modules = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
        bad = [m for m in modules if {m.split(".")[0], ".".join(m.split(".")[:2])} & DYNAMIC_MODULES]
        if bad:
            return f"import {bad[0]}"
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[:2] == ["morolab", "grading"]:
            hidden = [a.name for a in node.names if a.name not in STUDENT_GRADING]
            return f"from {node.module} import {hidden[0]}" if hidden else None
        grader = [a.name for a in node.names if isinstance(node, ast.Import) and a.name.startswith("morolab.grading.")]
        return f"import {grader[0]}" if grader else None
    elif isinstance(node, ast.Attribute):
        if node.attr in DYNAMIC_ATTRIBUTES:
            return _root(node)[1] or f"….{node.attr}"
        root, chain = _root(node.value)
        if chain.split(".")[-1:] == ["grading"] and node.attr not in STUDENT_GRADING:
            return f"{chain}.{node.attr}"
        if root == "sys" and node.attr == "path":
            return "sys.path"
    elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in DYNAMIC_ATTRIBUTES:
        return repr(node.value)
    return None


def dynamic_uses(trees) -> list[str]:
    """Where the notebook reaches for code by a name computed at run time, opens files or
    objects' insides, or reaches into the grader (see the module's note): short descriptions with
    their cells. ``getattr`` counts unless it is called with a constant name."""
    found: dict[str, None] = {}  # in the order met, each once
    for i, tree in enumerate(trees, start=1):
        if tree is None:
            continue
        plain_getattr = {id(n.func) for n in ast.walk(tree) if _is_call(n, "getattr") and len(n.args) >= 2
                         and isinstance(n.args[1], ast.Constant) and isinstance(n.args[1].value, str)}
        for node in ast.walk(tree):
            what = _dynamic(node)
            if isinstance(node, ast.Name) and node.id == "getattr" and id(node) not in plain_getattr:
                what = "getattr with a computed name"
            if what:
                found[f"{what} (code cell {i})"] = None
    return list(found)


class _Renamer(ast.NodeTransformer):
    def __init__(self):
        self.names: dict[str, str] = {}

    def _name(self, name: str) -> str:
        return self.names.setdefault(name, f"_{len(self.names)}")

    def visit_arg(self, node):
        node.arg = self._name(node.arg)
        node.annotation = None
        return node

    def visit_Name(self, node):
        if isinstance(node.ctx, ast.Store) or node.id in self.names:
            node.id = self._name(node.id)
        return node


def answer_hash(trees, function: str) -> str | None:
    """A short hash of the (last) definition of ``function`` with its docstring, comments,
    annotations and local names set aside; None when the notebook does not define it."""
    found = None
    for tree in trees:
        for node in tree.body if tree is not None else ():
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == function:
                found = node
    if found is None:
        return None
    node = ast.parse(ast.unparse(found)).body[0]  # a copy
    body = node.body
    first = body[0] if body else None
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        node.body = body[1:] or [ast.Pass()]
    node.returns = None
    node.decorator_list = []
    node = _Renamer().visit(node)
    return hashlib.sha256(ast.dump(node, include_attributes=False).encode()).hexdigest()[:12]
