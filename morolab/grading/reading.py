"""Reading a hand-in: its JSON, its code cells and everything the grader learns from their
source (integrity flags, the functions it defines, the answers' hashes), done under limits in a
small process of the grader's own, never in the grader's process itself.

A notebook is hostile text. Its code may hold at most :data:`MAX_CELL_CHARS` characters per
cell, :data:`MAX_CODE_CHARS` in all and :data:`MAX_CELLS` code cells; a cell over a cap, one that
is not valid Python, one nested too deeply or one whose reading fails in any other way is
*unreadable*: it is not run, and the row says why. The reading runs in a child process (only
the standard library, started once per grading process and reused) with a memory limit of
:data:`MEMORY_MB` and a deadline; a notebook whose reading overruns either is not graded, and
its row says so. The grader's process never parses a student's notebook.

The child speaks over its stdin and stdout: a request is a JSON line ``{"size": n, "checks":
...}`` followed by the notebook's ``n`` bytes (UTF-8); the reply is one JSON line (see
:func:`read_notebook`).
"""

from __future__ import annotations

import ast
import json
import os
import resource
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from . import integrity

__all__ = ["read_notebook", "read", "checks", "MAX_CELL_CHARS", "MAX_CODE_CHARS", "MAX_CELLS", "MEMORY_MB",
           "PARAMETERS_MARK"]

#: The most a code cell may hold (characters); our exercises' cells hold a few hundred.
MAX_CELL_CHARS = 100_000
#: The most code a notebook may hold in all (characters).
MAX_CODE_CHARS = 500_000
#: The most code cells a notebook may have.
MAX_CELLS = 1_000
#: The reading process's memory (address space), and its longest time for one notebook: CPU
#: seconds of its own, so that a busy machine does not fail a notebook another would read, and at
#: most :data:`WALL_FACTOR` times as long by the clock (a reading starved of the CPU fails closed).
MEMORY_MB, READ_S, WALL_FACTOR = 1024, 30.0, 5.0
#: The metadata key (under ``morolab``) of the cell that holds a student's own numbers.
PARAMETERS_MARK = "parameters"
#: The longest manual answer kept (characters), and the most flags kept per kind.
MAX_ANSWER_CHARS, MAX_FLAGS = 20_000, 50

_GRADING = Path(__file__).resolve().parent
_MAX_REPLY = 16 * 2**20


# ---- the child's side: plain functions of the text --------------------------------------------
def _source(cell: dict) -> str | None:
    source = cell.get("source", "")
    if isinstance(source, str):
        return source
    if isinstance(source, list) and all(isinstance(s, str) for s in source):
        return "".join(source)
    return None


#: What a student's copy holds in an answer cell until the student writes there.
STUB_ANSWER = "YOUR ANSWER HERE"


def _unanswered(text: str) -> bool:
    """An answer cell left empty, or still holding the student copy's stub."""
    return " ".join(text.split()).upper() in ("", STUB_ANSWER)


def _answer_meta(cell: dict):
    meta = cell.get("metadata", {}).get("morolab", {}) if isinstance(cell.get("metadata"), dict) else {}
    return meta.get("answer") if isinstance(meta, dict) else None


def _answer_cell(texts: list, key: str) -> int | None:
    """Where exercise ``key``'s answer cell is: the markdown cell whose metadata says
    ``{"morolab": {"answer": key}}``, else the cell after the question's marker."""
    for i, (cell, _) in enumerate(texts):
        if _answer_meta(cell) == key:
            return i
    return next((i + 1 for i, (_, text) in enumerate(texts[:-1]) if f"<!-- answer: {key} -->" in text), None)


def _below(texts: list, at: int) -> list[str]:
    """The answers written in markdown cells right below an answer cell, up to the next code cell,
    heading or question."""
    out = []
    for cell, text in texts[at + 1:]:
        if cell.get("cell_type") != "markdown" or text.lstrip().startswith("#") or "<!-- answer:" in text \
                or _answer_meta(cell) is not None:
            break
        if not _unanswered(text):
            out.append(text.strip())
    return out


def _answers(cells: list, keys) -> tuple[dict[str, str], dict[str, str]]:
    """The text of each manual exercise's answer cell (see :func:`_answer_cell`), and a note for
    each answer not found there: a cell left empty or as the student copy's stub is no answer; the
    markdown cells written right below it are taken instead, and the note says so."""
    texts = [(c, _source(c) or "") for c in cells if isinstance(c, dict)]
    found, notes = {}, {}
    for key in keys:
        at = _answer_cell(texts, key)
        answer = "" if at is None else texts[at][1].strip()
        if at is None:
            notes[key] = "the notebook has no answer cell for it"
        elif _unanswered(answer):
            below = _below(texts, at)
            left = "is empty" if not answer else f"still reads {STUB_ANSWER}"
            answer = "\n\n".join(below)
            notes[key] = (f"the answer cell {left}: the answer was taken from the cell below it" if below
                          else f"not answered: the answer cell {left}")
        found[key] = answer[:MAX_ANSWER_CHARS]
    return found, notes


def _marked(cell: dict) -> bool:
    """Whether ``cell`` is the notebook's parameters cell (its metadata says so)."""
    meta = cell.get("metadata", {})
    meta = meta.get("morolab", {}) if isinstance(meta, dict) else {}
    return isinstance(meta, dict) and meta.get(PARAMETERS_MARK) is True


def _code(cells: list) -> tuple[list[str], dict[int, str], list[int]]:
    """The code cells' sources as the runner gets them, why the grader reads some not at all, and
    which of them are marked as the parameters cell."""
    sources, unreadable, total, marked = [], {}, 0, []
    for cell in (c for c in cells if isinstance(c, dict) and c.get("cell_type") == "code"):
        i, source = len(sources), _source(cell)
        if _marked(cell) and i < MAX_CELLS:
            marked.append(i)
        if i >= MAX_CELLS:
            unreadable[i] = f"the notebook has more than {MAX_CELLS} code cells"
            source = ""
        elif source is None:
            unreadable[i] = "its source is not text"
            source = ""
        elif len(source) > MAX_CELL_CHARS:
            unreadable[i] = f"it holds {len(source):,} characters, more than a code cell may ({MAX_CELL_CHARS:,})"
            source = ""
        elif total + len(source) > MAX_CODE_CHARS:
            unreadable[i] = f"the notebook's code passes {MAX_CODE_CHARS:,} characters in all before its end"
            source = ""
        total += len(source)
        sources.append(source)
    return sources, unreadable, marked


def _flags(trees, checks: dict) -> dict:
    """What the source says, for every exercise of ``checks``."""
    survey = integrity.Survey(trees)  # one walk for every exercise's check
    forbidden = {key: survey.forbidden_uses(c["names"], c["rooms"], limit=MAX_FLAGS) for key, c in checks.items()}
    hashes = {c["function"]: integrity.answer_hash(trees, c["function"]) for c in checks.values() if c["function"]}
    kinds = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
    defined = sorted({n.name for t in trees if t is not None for n in t.body if isinstance(n, kinds)})
    return {"forbidden": forbidden, "dynamic": integrity.dynamic_uses(trees)[:MAX_FLAGS], "defined": defined,
            "hashes": {f: h for f, h in hashes.items() if h}}


def _analysed(sources: list[str], unreadable: dict[int, str], checks: dict) -> dict:
    """The flags of the readable cells; a cell whose analysis fails (its tree too deep for a walk
    that recurses, say) becomes unreadable and the rest is analysed again without it."""
    trees = []
    for i, source in enumerate(sources):
        tree, why = (None, "") if i in unreadable else integrity.parse_cell(source)
        if tree is None and i not in unreadable:
            unreadable[i] = why
        trees.append(tree)
    while True:
        try:
            return _flags(trees, checks)
        except (RecursionError, MemoryError, ValueError):
            pass
        for i, tree in enumerate(trees):  # which cell: each alone
            if tree is None:
                continue
            try:
                _flags([t if j == i else None for j, t in enumerate(trees)], checks)
            except (RecursionError, MemoryError, ValueError):
                trees[i], unreadable[i] = None, "it is nested too deeply for the grader to read"
                break
        else:  # no cell fails alone: none is read
            for i, tree in enumerate(trees):
                if tree is not None:
                    trees[i], unreadable[i] = None, "the grader could not read it"


def read_notebook(text: str, checks: dict) -> dict:
    """What the grader reads from one notebook's ``text``, as plain data: ``problem`` (why it is
    not a notebook at all, or ""), ``cells`` (the code cells' sources), ``unreadable`` (cell
    index as text -> why it is not run), ``parameters`` (the indices of the code cells marked as
    the parameters cell), ``assignment`` (what its metadata names, or None),
    ``lists_exercises``, ``answers`` (manual answers), ``answer_notes`` (where an answer was not
    found in its cell, why), ``defined`` (top-level names),
    ``forbidden`` (exercise key -> uses), ``dynamic`` and ``hashes`` (function -> hash).
    ``checks`` gives each exercise's ``function``, forbidden ``names``, withheld ``rooms`` and
    ``kind``."""
    out = {"problem": "", "cells": [], "unreadable": {}, "parameters": [], "assignment": None, "lists_exercises": False, "answers": {},
           "answer_notes": {}, "defined": [], "forbidden": {}, "dynamic": [], "hashes": {}}
    try:
        nb = json.loads(text)
    except (ValueError, RecursionError) as err:
        reason = str(err).splitlines()[0][:120] if str(err) else type(err).__name__
        return {**out, "problem": f"cannot read it as a notebook ({reason})"}
    if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
        return {**out, "problem": "cannot read it as a notebook (it has no list of cells)"}
    meta = nb.get("metadata", {}).get("morolab", {}) if isinstance(nb.get("metadata"), dict) else {}
    meta = meta if isinstance(meta, dict) else {}
    named = meta.get("assignment")
    sources, unreadable, marked = _code(nb["cells"])
    manual = [key for key, c in checks.items() if c["kind"] == "manual"]
    answers, notes = _answers(nb["cells"], manual)
    out.update(cells=sources, parameters=marked, assignment=named[:100] if isinstance(named, str) else None,
               lists_exercises="exercises" in meta, answers=answers, answer_notes=notes)
    out.update(_analysed(sources, unreadable, checks))
    out["unreadable"] = {str(i): why for i, why in sorted(unreadable.items())}
    return out


def serve() -> None:
    """The child's loop: a request in, a reply out, until the grader closes the pipe."""
    reader = sys.stdin.buffer
    while True:
        header = reader.readline(1 << 20)
        if not header:
            return
        request = json.loads(header)
        data = reader.read(int(request["size"]))
        try:
            reply = read_notebook(data.decode("utf-8"), request["checks"])
        except (RecursionError, MemoryError, ValueError) as err:
            reply = {"problem": f"the grader could not read it within its limits ({MEMORY_MB} MB of memory; "
                                f"{type(err).__name__}): it was not run"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


# ---- the grader's side --------------------------------------------------------------------------
_BOOT = f"""import sys, types
for name, path in (("morolab", {str(_GRADING.parent)!r}), ("morolab.grading", {str(_GRADING)!r})):
    module = types.ModuleType(name)
    module.__path__ = [path]
    sys.modules[name] = module
from morolab.grading import reading
reading.serve()
"""


def _limit(pid: int) -> None:
    """The reading process's limits, set from here before it is sent anything (no code runs in
    the child between its fork and its exec, whatever threads this process has)."""
    for which, value in ((resource.RLIMIT_AS, MEMORY_MB * 2**20), (resource.RLIMIT_FSIZE, 0), (resource.RLIMIT_CORE, 0),
                         (resource.RLIMIT_CPU, 3600)):
        resource.prlimit(pid, which, (value, value))


class _Child:
    """The reading process of this grading process (started when first needed, again after it
    failed)."""

    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, "-I", "-S", "-B", "-c", _BOOT], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd="/", close_fds=True)
        self.pid = os.getpid()
        try:
            _limit(self.proc.pid)
        except OSError:
            self.stop()
            raise

    def ask(self, data: bytes, checks: dict, budget: "_Budget") -> dict:
        header = (json.dumps({"size": len(data), "checks": checks}) + "\n").encode()
        self._write(header + data, budget)
        buffer = b""
        fd = self.proc.stdout.fileno()
        while not buffer.endswith(b"\n"):
            left = budget.left(self.proc.pid)
            if left <= 0 or len(buffer) > _MAX_REPLY:
                raise TimeoutError
            if select.select([fd], [], [], min(left, _POLL_S))[0]:
                chunk = os.read(fd, 1 << 20)
                if not chunk:
                    raise EOFError
                buffer += chunk
        return json.loads(buffer)

    def _write(self, data: bytes, budget: "_Budget") -> None:
        fd, view = self.proc.stdin.fileno(), memoryview(data)
        while view:
            left = budget.left(self.proc.pid)
            if left <= 0:
                raise TimeoutError
            if select.select([], [fd], [], min(left, _POLL_S))[1]:
                view = view[os.write(fd, view[: 1 << 16]):]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            stream.close()


_OWN = threading.local()
#: How often a reading's CPU time is looked at (s).
_POLL_S = 0.1


def _cpu_seconds(pid: int) -> float | None:
    """The CPU time (user and system, s) process ``pid`` has used, or None where /proc cannot say."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


class _Budget:
    """What is left of a reading's time: ``seconds`` of the reading process's own CPU time, and
    :data:`WALL_FACTOR` times that by the clock; by the clock alone where /proc cannot say."""

    def __init__(self, seconds: float, pid: int):
        self.seconds, self.cpu0 = seconds, _cpu_seconds(pid)
        self.wall_end = time.monotonic() + (seconds if self.cpu0 is None else WALL_FACTOR * seconds)

    def left(self, pid: int) -> float:
        wall = self.wall_end - time.monotonic()
        used = None if self.cpu0 is None else _cpu_seconds(pid)
        return wall if used is None else min(wall, self.seconds - (used - self.cpu0))


def _child() -> _Child:
    """This thread's reading process: one per thread, since a reply on a shared pipe would reach
    whichever thread reads first (and a thread would take another hand-in's reading for its own)."""
    child = getattr(_OWN, "child", None)
    if child is not None and child.pid == os.getpid() and child.proc.poll() is None:
        return child
    _OWN.child = _Child()  # a child inherited from the process this one was forked from is not ours
    return _OWN.child


def _forget_child() -> None:
    child = getattr(_OWN, "child", None)
    if child is not None and child.pid == os.getpid():
        child.stop()
    _OWN.child = None


def read(text: str, *, seconds: float = READ_S) -> dict:
    """Read ``text`` (a hand-in's whole text) in the reading process, within ``seconds`` (at most
    :data:`READ_S`) of its CPU time: see :func:`read_notebook`. A reading that overruns the time or
    the memory comes back as a ``problem``."""
    seconds = max(0.0, min(seconds, READ_S))
    data, wanted = text.encode("utf-8", "surrogatepass"), checks()
    try:
        child = _child()
        return child.ask(data, wanted, _Budget(seconds, child.proc.pid))
    except (OSError, EOFError, TimeoutError, ValueError):
        _forget_child()
        return {"problem": f"the grader could not read it within its limits ({MEMORY_MB} MB of memory, "
                           f"{seconds:.0f} s of its CPU time): it was not run", "cells": []}


_CHECKS: list[dict] = []


def checks() -> dict:
    """Each exercise's function, its forbidden names (its own list, and every public function and
    class of the rooms the build withholds for it), its withheld rooms and its kind."""
    if not _CHECKS:
        from .exercises import EXERCISES

        _CHECKS.append({key: {"function": ex.function, "names": sorted(set(ex.forbidden) | _room_names(ex.withheld)),
                              "rooms": list(ex.withheld), "kind": ex.kind} for key, ex in EXERCISES.items()})
    return _CHECKS[0]


def _room_names(rooms) -> set[str]:
    """The public functions and classes each room offers (its ``__all__``), read from its source
    (the grader's own: nothing is imported for it)."""
    from .builds import room_files

    names = set()
    for room in rooms:
        files = room_files(room)
        top = next(p for p in files if p.stem == "__init__" and p.parent == files[0].parent) if len(files) > 1 \
            else files[0]
        defined = {n.name for p in files for n in ast.parse(p.read_text(encoding="utf-8")).body
                   if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_")}
        for node in ast.parse(top.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
                names |= {e.value for e in getattr(node.value, "elts", []) if isinstance(e, ast.Constant)} & defined
    return names
