"""Grading one submission: its cells run in a sandbox, then the grader calls the student's
functions through the narrow channel and scores the answers in its own process.

Nothing the notebook prints, stores or claims is read as a score. A cell that errors is noted; a
cell that runs too long is interrupted (Python loops) or its sandbox is killed and started again
without it (loops in C, a process that ends itself), and grading goes on with what was defined.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .assignments import ASSIGNMENTS, Assignment, load_assignment
from .checks import Report, run_cases
from .exercises import EXERCISES, CallFailed
from .integrity import answer_hash, forbidden_uses, parse_cells
from .sandbox import Limits, Sandbox, SandboxError

__all__ = ["grade_notebook", "resolve_assignment"]

_RESTARTS = 4


def resolve_assignment(nb: dict, path: Path, *, assignment=None, hint: str | None = None, assignments=None):
    """Which assignment grades ``nb``, and how that was decided (a short note or ""): the one the
    instructor gave; else the folder's (nbgrader's layout); else the one its metadata names; else
    a file name that is an assignment's name; else the assignment whose functions it defines."""
    known = dict(ASSIGNMENTS)
    known.update(assignments or {})
    if assignment is not None:
        return (assignment if isinstance(assignment, Assignment) else load_assignment(assignment)), ""
    if hint in known:
        return known[hint], ""
    meta = nb.get("metadata", {}).get("morolab", {}) if isinstance(nb.get("metadata"), dict) else {}
    named = meta.get("assignment") if isinstance(meta, dict) else None
    if isinstance(named, str) and named in known:
        return known[named], ""
    for name in (path.stem, path.stem.split("_")[0]):
        if name in known:
            return known[name], f"assignment {name} taken from the file name"
    defined = _defined_functions(nb)
    fits = [a for a in known.values() if any(i.exercise.function in defined for i in a.items if i.exercise.function)]
    if len(fits) == 1:
        why = f"the notebook names no known assignment ({named!r})" if named else "the notebook names no assignment"
        return fits[0], f"{why}: graded as {fits[0].name}, whose functions it defines"
    return None, ("the notebook names no assignment and its functions fit "
                  + (f"{len(fits)} assignments ({', '.join(a.name for a in fits)})" if fits else "none")
                  + ": give one with --assignment")


def _mismatch(nb: dict, chosen: Assignment, assignments=None) -> list[str]:
    """A flag when the notebook holds none of its assignment's functions but all of another's."""
    defined = _defined_functions(nb)
    own = [i.exercise.function for i in chosen.items if i.exercise.function]
    if any(f in defined for f in own):
        return []
    known = dict(ASSIGNMENTS)
    known.update(assignments or {})
    for other in known.values():
        theirs = [i.exercise.function for i in other.items if i.exercise.function]
        if other is not chosen and theirs and all(f in defined for f in theirs):
            return [f"the notebook is graded as {chosen.name} (its metadata or name), but it defines the functions of "
                    f"{other.name}: grade it with --assignment {other.name} if that is what was set"]
    return []


def _code_cells(nb: dict) -> list[str]:
    cells = nb.get("cells", [])
    out = []
    for cell in cells if isinstance(cells, list) else []:
        if isinstance(cell, dict) and cell.get("cell_type") == "code":
            source = cell.get("source", "")
            out.append("".join(source) if isinstance(source, list) else str(source))
    return out


def _defined_functions(nb: dict) -> set[str]:
    names = set()
    for tree in parse_cells(_code_cells(nb)):
        for node in tree.body if tree is not None else ():
            if hasattr(node, "name") and not hasattr(node, "names"):
                names.add(node.name)
    return names


def _manual_answer(nb: dict, key: str) -> str:
    """The text of the answer cell for manual exercise ``key``: the markdown cell whose metadata
    says ``{"morolab": {"answer": key}}``, else the cell after the question's marker."""
    cells = [c for c in nb.get("cells", []) if isinstance(c, dict)]
    text = lambda c: "".join(c.get("source", "")) if isinstance(c.get("source"), list) else str(c.get("source", ""))
    for cell in cells:
        meta = cell.get("metadata", {}).get("morolab", {}) if isinstance(cell.get("metadata"), dict) else {}
        if isinstance(meta, dict) and meta.get("answer") == key:
            return text(cell).strip()
    for i, cell in enumerate(cells[:-1]):
        if f"<!-- answer: {key} -->" in text(cell):
            return text(cells[i + 1]).strip()
    return ""


class _Session:
    """The notebook's sandbox, started again (its cells replayed, the bad ones left out) when a
    cell or call kills or hangs it.

    ``timeout`` bounds the first run of the cells; a replay after a restart gets twice what that
    run took plus 10 s; each call to a student's function has its own limit on top.
    """

    def __init__(self, text: str, cells: list[str], *, cell_timeout: float, timeout: float, limits: Limits, problems: list):
        self.text, self.cells, self.cell_timeout, self.timeout = text, cells, cell_timeout, timeout
        self.limits, self.problems = limits, problems
        self.skipped: set[int] = set()
        self.ran = 0  # cells run (or skipped) in the first run; replays go up to here
        self.restarts = 0
        self.box: Sandbox | None = None
        self.off: list[str] = []
        self.replay_budget = timeout

    def _cell(self, i: int, deadline: float, replay: bool = False) -> None:
        """Run cell ``i``; SandboxError("ended"/"timeout") when its sandbox had to be stopped."""
        seconds = min(self.cell_timeout, deadline - time.monotonic())
        if seconds <= 0:
            raise SandboxError("out of time")
        try:
            reply = self.box.request({"op": "cell", "code": self.cells[i], "index": i + 1}, seconds)
        except SandboxError as err:
            self.skipped.add(i)
            why = {"timeout": f"ran longer than {seconds:.3g} s and did not stop when interrupted, so its sandbox was killed",
                   "ended": "ended the notebook's own process (os._exit, a signal, or running out of memory)"}.get(str(err), str(err))
            self.problems.append(f"code cell {i + 1} {why}; the notebook was run again without it")
            raise
        if not reply.get("ok") and not replay:
            error = str(reply.get("error", "an error"))
            if error == "timeout":
                self.problems.append(f"code cell {i + 1} ran longer than {seconds:.3g} s and was interrupted (an endless loop?)")
            else:
                self.problems.append(f"code cell {i + 1} raised {error}"[:240])

    def _start(self) -> bool:
        """A fresh sandbox with the cells run so far replayed (the skipped ones left out)."""
        while self.restarts <= _RESTARTS:
            self.restarts += 1
            deadline = time.monotonic() + self.replay_budget
            try:
                self.box = Sandbox(self.text, limits=self.limits)
                self.off = self.box.off
                for i in range(self.ran):
                    if i not in self.skipped:
                        self._cell(i, deadline, replay=True)
                return True
            except SandboxError:
                if self.box is not None:
                    self.box.stop()
        self.box = None
        self.problems.append("the notebook's process could not be started again: the rest was not graded")
        return False

    def run_cells(self) -> None:
        started = time.monotonic()
        deadline = started + self.timeout
        if not self._start():
            return
        self.restarts = 0
        while self.ran < len(self.cells):
            if time.monotonic() >= deadline:
                self.problems.append(f"the notebook did not finish within {self.timeout:g} s: code cells "
                                     f"{self.ran + 1} to {len(self.cells)} were not run")
                break
            i = self.ran
            try:
                self._cell(i, deadline)
                self.ran += 1
            except SandboxError:
                self.ran += 1
                self.box.stop()
                self.replay_budget = min(self.timeout, 2 * (time.monotonic() - started) + 10.0)
                if not self._start():
                    return
        self.replay_budget = min(self.timeout, 2 * (time.monotonic() - started) + 10.0)

    def call(self, name: str, args, seconds: float, backend=None):
        if self.box is None:
            raise CallFailed("not run: the notebook's process could not be started again")
        try:
            reply = self.box.request({"op": "call", "name": name, "args": list(args)}, seconds, on_backend=backend)
        except SandboxError:
            self.box.stop()
            self._start()
            raise CallFailed(f"your function took longer than {seconds:g} s and did not stop, or ended its process") from None
        if reply.get("ok"):
            return reply.get("value")
        error = str(reply.get("error", ""))
        if error == "missing":
            raise CallFailed(f"no function named {name} was defined")
        if error == "timeout":
            raise CallFailed(f"took longer than {seconds:g} s (an endless loop?)")
        raise CallFailed(f"your function raised {error}"[:300])

    def defined(self, name: str) -> bool:
        if self.box is None:
            return False
        try:
            reply = self.box.request({"op": "defined", "name": name}, 5.0)
        except SandboxError:
            self.box.stop()
            self._start()
            return False
        return reply.get("ok") is True and reply.get("value") == 1

    def close(self) -> None:
        if self.box is not None:
            self.box.close()


def _empty(assignment: Assignment | None, note: str) -> list[dict]:
    if assignment is None:
        return []
    return [Report(i.key, i.exercise.title, i.points, note=note, kind=i.exercise.kind).to_dict() for i in assignment.items]


def grade_notebook(path, assignment=None, *, seed: int | None = None, cell_timeout: float = 30.0, timeout: float = 300.0,
                   limits: Limits | None = None, student: str | None = None, hint: str | None = None, assignments=None) -> dict:
    """Grade one submission and return a plain dict: ``student``, ``assignment``, ``score``,
    ``possible``, ``manual`` (points left to grade by hand), ``exercises`` (each with its cases),
    ``problems`` (one line each), ``notes`` (how it was graded, e.g. where the assignment came
    from), ``flags`` (integrity, for the instructor), ``hashes`` (per
    exercise, to compare across the class), ``answers`` (manual answers' text), ``protections_off``.

    Never raises on the student's account: an unreadable or broken notebook scores 0 with a reason.
    """
    path = Path(path)
    started = time.monotonic()
    seed = int(np.random.SeedSequence().entropy % 2**32) if seed is None else int(seed)
    result = {"notebook": str(path), "student": student or path.stem, "assignment": None, "score": 0.0, "possible": 0.0,
              "manual": 0.0, "exercises": [], "problems": [], "notes": [], "flags": [], "hashes": {}, "answers": {},
              "protections_off": [], "seed": seed, "seconds": 0.0}
    text, nb = _read_notebook(path, assignment, result)
    if nb is None:
        return result
    chosen, how = resolve_assignment(nb, path, assignment=assignment, hint=hint, assignments=assignments)
    if how:
        result["problems" if chosen is None else "notes"].append(how)
    if chosen is None:
        return result
    result.update(assignment=chosen.name, possible=chosen.possible, manual=chosen.manual)
    if assignment is None:
        result["flags"] += _mismatch(nb, chosen, assignments)
    meta = nb.get("metadata", {}).get("morolab", {}) if isinstance(nb.get("metadata"), dict) else {}
    if isinstance(meta, dict) and "exercises" in meta:
        result["notes"].append("the notebook's metadata lists exercises; the assignment decides what is graded")
    cells = _code_cells(nb)
    trees = parse_cells(cells)
    session = _Session(text, cells, cell_timeout=cell_timeout, timeout=timeout, limits=limits or Limits(),
                       problems=result["problems"])
    rng = np.random.default_rng(seed)
    try:
        session.run_cells()
        result["protections_off"] = session.off
        for item in chosen.items:
            _grade_item(item, chosen, session, trees, nb, rng, result)
    finally:
        session.close()
    result["score"] = round(sum(min(e["earned"], e["points"]) for e in result["exercises"]), 3)
    result["seconds"] = round(time.monotonic() - started, 2)
    return result


def _read_notebook(path: Path, assignment, result: dict):
    """The notebook's text and JSON, or (None, None) with the reason in ``result`` (and the
    assignment's exercises listed as not graded, where it is known)."""
    try:
        text = path.read_text(encoding="utf-8")
        nb = json.loads(text)
        if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
            raise ValueError("it has no list of cells")
        return text, nb
    except (OSError, UnicodeDecodeError, ValueError) as err:
        result["problems"].append(f"cannot read it as a notebook ({str(err).splitlines()[0][:120]}): re-save it in Jupyter and hand it in again")
        if isinstance(assignment, (str, Assignment)):
            a = assignment if isinstance(assignment, Assignment) else load_assignment(assignment)
            result.update(assignment=a.name, possible=a.possible, manual=a.manual, exercises=_empty(a, "not graded: the notebook could not be read"))
        return None, None


def _grade_item(item, chosen, session, trees, nb, rng, result: dict) -> None:
    """Score one exercise of the assignment into ``result``: a manual answer kept for the
    instructor, or the cases run through the sandbox, with the integrity checks."""
    ex = item.exercise
    if ex.kind == "manual":
        answer = _manual_answer(nb, ex.key)
        result["answers"][ex.key] = answer
        report = Report(ex.key, ex.title, item.points, kind="manual",
                        note="graded by hand" + ("" if answer else ": no answer found"))
        result["exercises"].append(report.to_dict())
        return
    case_rng = np.random.default_rng(rng.integers(2**32))

    def call(*args, backend=None, _ex=ex):
        return session.call(_ex.function, list(args), _ex.timeout, backend)

    if session.defined(ex.function):
        report = run_cases(ex, call, case_rng, points=item.points, weights=dict(item.weights))
    else:
        report = run_cases(ex, _refuse, case_rng, points=item.points, weights=dict(item.weights))
        report.note = f"no function named {ex.function} was defined"
    entry = report.to_dict()
    uses = forbidden_uses(trees, ex.forbidden)
    if uses:
        result["flags"].append(f"{ex.key}: uses morolab's own {', '.join(uses)}, which the exercise asks students to write themselves")
        if chosen.on_forbidden == "zero":
            entry["earned"] = 0.0
            entry["note"] = f"scored 0: the answer uses {', '.join(uses)}, which this exercise asks you to write yourself"
    for case in entry["cases"]:
        if case["hidden"]:  # hidden cases are only counted: their inputs are never shown
            case["detail"], case["message"] = case["message"], ("" if case["passed"] else "failed")
    result["exercises"].append(entry)
    digest = answer_hash(trees, ex.function)
    if digest:
        result["hashes"][ex.key] = digest


def _refuse(*args, backend=None):
    raise CallFailed("not attempted")
