"""The house rules of the morolab package, checked from its source (ARCHITECTURE.md explains them).

Every module belongs to a room; rooms sit in layers, and a module may import only from rooms in
lower layers (never sideways, never up), at module level or inside a function alike. Each
third-party toolkit has its rooms (``TOOLKITS``): matplotlib only in viz, the widget toolkits
only in widgets, pyserial only in the relay and the bus emulation. No two modules share a file
name, and none is a letter apart from another. A name that
starts with one underscore belongs to its room: importing it from another room, or reaching for
``obj._name`` on anything but ``self`` or ``cls``, breaks the contract. Functions stay at most
60 lines long.

Run as a script to check the package (exit status 1 on a violation):
``python tests/import_contract.py morolab``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

#: The layers, lowest first; each room is a module or a subpackage of morolab.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "version"),
    ("_checks",),
    ("viz",),  # drawing only: takes whatever offers the data, imports no result type
    ("profiles", "motor", "readout"),
    ("symbolic", "robots"),
    ("trajectory", "recording"),  # the results: plain data
    ("move_batch",),  # many moves' results as arrays, each row a Trajectory and a Schedule
    ("planner",),
    ("peers",),  # the planners a course compares with (Ruckig), as Trajectories for the same schedule
    ("backend",),  # the interface every backend implements
    ("sim", "relay", "controller"),  # the backends, and the controller interface, which know nothing of each other
    # the URL registry; the paper's stepping, a controller; profiles compared on many motors
    ("urls", "stepping", "comparison"),
    ("control",),  # the closed loops, controllers beyond the paper
    ("widgets", "grading"),
    ("cli",),
    ("__init__", "__main__"),
)
ROOM_LAYER = {room: i for i, layer in enumerate(LAYERS) for room in layer}
MAX_FUNCTION_LINES = 60

#: Third-party packages and the rooms (or single modules, ``room.module``) that may import them.
#: Every room may use numpy; a package missing here may not be imported anywhere until it is
#: given a room.
EVERYWHERE = frozenset({"numpy"})
TOOLKITS: dict[str, frozenset[str]] = {
    "matplotlib": frozenset({"viz"}),  # drawing: a result's .plot() hands its data to viz
    "ipywidgets": frozenset({"widgets"}),  # the lesson panels
    "bqplot": frozenset({"widgets"}),
    "IPython": frozenset({"viz", "widgets"}),  # display hooks of figures and panels
    "serial": frozenset({"relay", "sim.bus"}),  # pyserial: the relay's link, and the bus emulation
    "sympy": frozenset({"symbolic"}),  # the derivations
    "ruckig": frozenset({"peers"}),  # an optional extra: the time-optimal jerk-limited planner compared with
    "nbformat": frozenset({"grading"}),  # reading hand-ins
}


def room_of(module: str) -> str:
    """``morolab.planner.moves`` -> ``planner``; ``morolab`` -> ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(nodes: list[ast.AST], module: str, is_package: bool, package: str):
    """(line, imported module, names) for every import of the package's own modules."""
    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == package or alias.name.startswith(package + "."):
                    yield node.lineno, alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, is_package, node)
            if target == package or target.startswith(package + "."):
                names = tuple(a.name for a in node.names)
                if target == package:  # "from . import planner" names rooms, not objects
                    for name in names:
                        yield node.lineno, f"{package}.{name}", ()
                else:
                    yield node.lineno, target, names


def _check_arrow(where: str, own: str, target: str, names) -> list[str]:
    other = room_of(target)
    problems = []
    if other not in ROOM_LAYER:
        problems.append(f"{where}: imports {target}, which is in no room of the contract (add it to LAYERS)")
    elif other != own and ROOM_LAYER[other] >= ROOM_LAYER[own]:
        way = "sideways" if ROOM_LAYER[other] == ROOM_LAYER[own] else "up"
        problems.append(f"{where}: room '{own}' imports '{other}' ({target}), which points {way}")
    if other != own:
        for name in names:
            if name.startswith("_") and not name.startswith("__"):
                problems.append(f"{where}: room '{own}' imports the private name {name} from '{other}'")
    return problems


def _private_reaches(nodes: list[ast.AST], rel: Path) -> list[str]:
    out = []
    for node in nodes:
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                out.append(f"{rel}:{node.lineno}: reaches for the private {ast.unparse(node)}")
    return out


def _long_functions(nodes: list[ast.AST], rel: Path) -> list[str]:
    out = []
    for node in nodes:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                out.append(f"{rel}:{node.lineno}: {node.name}() is {length} lines, over {MAX_FUNCTION_LINES}")
    return out


def _third_party(nodes: list[ast.AST], package: str):
    """(line, top-level name) of every import of a package outside the standard library."""
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            top = name.split(".")[0]
            if top != package and top not in sys.stdlib_module_names and top != "__future__":
                yield node.lineno, top


def _check_toolkits(where: str, module: str, own: str, top: str) -> list[str]:
    if top in EVERYWHERE:
        return []
    rooms = TOOLKITS.get(top)
    if rooms is None:
        return [f"{where}: imports {top}, a package no room may use yet (give it a room in TOOLKITS)"]
    inner = ".".join(module.split(".")[1:3])
    if own in rooms or inner in rooms:
        return []
    return [f"{where}: room '{own}' imports {top}, which only {', '.join(sorted(rooms))} may use"]


def _same_names(root: Path) -> list[str]:
    """Module file names used twice in the package, or a letter apart (a leading underscore,
    a plural s or one changed letter), which a newcomer confuses."""
    names: dict[str, list[Path]] = {}
    for path in sorted(root.rglob("*.py")):
        if path.name != "__init__.py":
            names.setdefault(path.stem, []).append(path.relative_to(root.parent))
    for path in sorted(p for p in root.rglob("*") if (p / "__init__.py").is_file() and p != root):
        names.setdefault(path.name, []).append(path.relative_to(root.parent))
    problems = [f"{' and '.join(map(str, paths))}: {len(paths)} modules named {stem!r}"
                for stem, paths in names.items() if len(paths) > 1]
    stems = sorted(names)
    for i, a in enumerate(stems):
        for b in stems[i + 1:]:
            if _a_letter_apart(a.lstrip("_"), b.lstrip("_")):
                problems.append(f"{names[a][0]} and {names[b][0]}: module names {a!r} and {b!r} are a letter apart")
    return problems


def _a_letter_apart(a: str, b: str) -> bool:
    if a == b:
        return True
    if len(a) == len(b):
        return sum(x != y for x, y in zip(a, b)) == 1
    short, long = sorted((a, b), key=len)
    return len(long) == len(short) + 1 and any(long[:k] + long[k + 1:] == short for k in range(len(long)))


def check_package(root: Path) -> list[str]:
    """Every breach of the contract in the package at ``root`` (its folder), as readable lines."""
    root = Path(root)
    package = root.name
    problems: list[str] = []
    for path in sorted(root.rglob("*.py")):
        module = _module_name(root, path)
        own = room_of(module)
        rel = path.relative_to(root.parent)
        if own not in ROOM_LAYER:
            problems.append(f"{rel}: module {module} is in no room of the contract (add it to LAYERS)")
            continue
        nodes = list(ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))))
        for line, target, names in _imports(nodes, module, path.name == "__init__.py", package):
            problems += _check_arrow(f"{rel}:{line}", own, target, names)
        for line, top in _third_party(nodes, package):
            problems += _check_toolkits(f"{rel}:{line}", module, own, top)
        problems += _private_reaches(nodes, rel)
        problems += _long_functions(nodes, rel)
    return problems + _same_names(root)


if __name__ == "__main__":  # pragma: no cover - the tests call check_package
    found = check_package(Path(sys.argv[1] if len(sys.argv) > 1 else "morolab"))
    print("\n".join(found) or "the package keeps its contract")
    sys.exit(1 if found else 0)
