"""Grading one submission: the grader reads it in a process of its own under limits, its cells run
in a sandbox that sees a build of morolab without the rooms that compute the assignment's answers
and without the grader, then the grader calls the student's functions through the narrow channel
and scores the answers in its own process.

Nothing the notebook prints, stores or claims is read as a score. A cell the grader cannot read
(too large, not Python, nested too deeply) is not run; a cell that errors is noted; a cell that
runs too long is interrupted (Python loops) or its sandbox is killed and started again without it
(loops in C, a process that ends itself), and grading goes on with what was defined. Every
visible case of the assignment runs before any hidden one, so nothing a message shows the student
can hold a hidden input, and what goes wrong while hidden cases run reaches the instructor only.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np

from .assignments import ASSIGNMENTS, Assignment, load_assignment
from .builds import build_package
from .cases import Report, case_generators, run_case
from .exercises import CallFailed
from .hand_ins import HandInError, printable, read_hand_in
from .reading import read
from .sandbox import Limits
from .session import Session
from .variants import parameter_source, parametrised, run_with_parameters, student_params

__all__ = ["grade_notebook", "resolve_assignment"]


def resolve_assignment(reading: dict, path: Path, *, assignment=None, hint: str | None = None, assignments=None):
    """Which assignment grades the notebook read as ``reading`` (:func:`~morolab.grading.reading.read`),
    and how that was decided (a short note or ""): the one the instructor gave; else the folder's
    (nbgrader's layout); else the one its metadata names; else a file name that is an
    assignment's name; else the assignment whose functions it defines."""
    known = dict(ASSIGNMENTS)
    known.update(assignments or {})
    if assignment is not None:
        return (assignment if isinstance(assignment, Assignment) else load_assignment(assignment)), ""
    if hint in known:
        return known[hint], ""
    named = reading.get("assignment")
    if isinstance(named, str) and named in known:
        return known[named], ""
    for name in (path.stem, path.stem.split("_")[0]):
        if name in known:
            return known[name], f"assignment {printable(name)} taken from the file name"
    defined = set(reading.get("defined", []))
    fits = [a for a in known.values() if any(i.exercise.function in defined for i in a.items if i.exercise.function)]
    if len(fits) == 1:
        why = (f"the notebook names no known assignment ({printable(repr(named))})" if named
               else "the notebook names no assignment")
        return fits[0], f"{why}: graded as {fits[0].name}, whose functions it defines"
    return None, ("the notebook names no assignment and its functions fit "
                  + (f"{len(fits)} assignments ({', '.join(a.name for a in fits)})" if fits else "none")
                  + ": give one with --assignment")


def _mismatch(reading: dict, chosen: Assignment, assignments=None) -> list[str]:
    """A flag when the notebook holds none of its assignment's functions but all of another's."""
    defined = set(reading.get("defined", []))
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


def _empty(assignment: Assignment | None, note: str) -> list[dict]:
    if assignment is None:
        return []
    return [Report(i.key, i.exercise.title, i.points, note=note, kind=i.exercise.kind).to_dict()
            for i in assignment.items]


def _blank(path: Path, student: str | None, seed: int) -> dict:
    return {"notebook": printable(path), "student": student or printable(path.stem), "assignment": None, "score": 0.0,
            "possible": 0.0, "manual": 0.0, "exercises": [], "problems": [], "hidden_problems": [], "notes": [],
            "flags": [], "hashes": {}, "answers": {}, "protections_off": [], "seed": seed, "seconds": 0.0,
            "grader_cpu_s": 0.0, "parameters": {}, "manual_earned": None}


def grade_notebook(path, assignment=None, *, seed: int | None = None, cell_timeout: float = 30.0,
                   timeout: float = 300.0, limits: Limits | None = None, student: str | None = None,
                   hint: str | None = None, assignments=None, builds=None) -> dict:
    """Grade one submission and return a plain dict: ``student``, ``assignment``, ``score``,
    ``possible``, ``manual`` (points left to grade by hand), ``exercises`` (each with its cases),
    ``problems`` (one line each, for the student too), ``hidden_problems`` (what went wrong while
    hidden cases ran: for the instructor only), ``notes`` (how it was graded, e.g. where the
    assignment came from), ``flags`` (integrity, for the instructor), ``hashes`` (per exercise, to
    compare across the class), ``answers`` (manual answers' text), ``protections_off``,
    ``seconds`` and ``grader_cpu_s`` (the grader's own CPU time for it). ``timeout`` bounds the
    notebook's whole run, its reading included; ``builds`` is a folder for the package builds the
    sandbox sees (a temporary one by default).

    Never raises on the student's account: an unreadable or broken notebook scores 0 with a reason.
    """
    path = Path(path)
    started, cpu = time.monotonic(), time.process_time()
    seed = int(np.random.SeedSequence().entropy % 2**32) if seed is None else int(seed)
    result = _blank(path, student, seed)
    known = {**ASSIGNMENTS, **(assignments or {})}
    text, got = _read_notebook(path, assignment if assignment is not None else known.get(hint), result, timeout)
    if got is None:
        return result
    chosen, how = resolve_assignment(got, path, assignment=assignment, hint=hint, assignments=assignments)
    if how:
        result["problems" if chosen is None else "notes"].append(how)
    if chosen is None:
        return result
    result.update(assignment=chosen.name, possible=chosen.possible, manual=chosen.manual)
    if assignment is None:
        result["flags"] += _mismatch(got, chosen, assignments)
    if got["lists_exercises"]:
        result["notes"].append("the notebook's metadata lists exercises; the assignment decides what is graded")
    skipped = {int(i): why for i, why in got["unreadable"].items()}
    result["problems"] += [f"code cell {i + 1} was not run: the grader cannot read it ({why})"
                           for i, why in sorted(skipped.items()) if i not in got["parameters"]]
    params, cells, skip = _parameters(chosen, got, skipped, result)
    package = build_package([i.exercise for i in chosen.items], builds)
    session = Session(text, cells, cell_timeout=cell_timeout, timeout=timeout, started=started,
                      limits=limits or Limits(), problems=result["problems"], package=package, skip=skip,
                      hidden_problems=result["hidden_problems"])
    try:
        session.run_cells()
        result["protections_off"] = session.off
        reports = _run_exercises(chosen, session, _student_rng(seed, result["student"]), params)
    finally:
        session.close()
    for item in chosen.items:
        _record(item, chosen, reports.get(item.key), got, result)
    _dynamic_flags(chosen, got, result)
    result["score"] = round(sum(min(e["earned"], e["points"]) for e in result["exercises"]), 3)
    result["seconds"] = round(time.monotonic() - started, 2)
    result["grader_cpu_s"] = round(time.process_time() - cpu, 2)
    return result


def _parameters(chosen: Assignment, got: dict, skipped: dict, result: dict):
    """The student's own numbers for the assignment's exercises that give them (by key), the code
    cells to run (the parameters cell holding those numbers) and the cells not to run (indices
    into them); no numbers where no exercise gives any. A notebook whose parameters cell held
    other numbers, or that had none, is flagged."""
    exercises = parametrised([i.exercise for i in chosen.items])
    if not exercises:
        return {}, got["cells"], set(skipped)
    student = result["student"]
    params = {ex.key: student_params(ex, student, chosen.variants) for ex in exercises}
    marked = [i for i in got["parameters"] if 0 <= i < len(got["cells"])]
    cells, problem, moved = run_with_parameters(got["cells"], marked,
                                                parameter_source(exercises, params, own=chosen.variants))
    result["parameters"] = {ex.parameters.name: params[ex.key] for ex in exercises}
    whose = f"{student}'s own" if chosen.variants else "the exercise's"
    if problem:
        said = "holds other numbers than" if problem == "other" else "has no parameters cell, so it lacks"
        result["flags"].append(f"the notebook {said} {whose} (a copy of another student's notebook, or an edited "
                               f"cell?): it was graded with {whose} numbers")
    return params, cells, {i + moved for i in skipped if i not in marked}


def _read_notebook(path: Path, assignment, result: dict, timeout: float):
    """The notebook's text and what the grader reads from it (:func:`~morolab.grading.reading.read`,
    in its reading process), or (None, None) with the reason in ``result`` (and the assignment's
    exercises listed as not graded, where it is known: given, or the nbgrader folder's)."""
    try:
        text = read_hand_in(path)
        got = read(text, seconds=timeout)
        if not got["problem"]:
            return text, got
        problem = got["problem"]
        if problem.startswith("cannot read it as a notebook"):
            problem += ": re-save it in Jupyter and hand it in again"
        result["problems"].append(problem)
    except HandInError as err:
        result["problems"].append(f"not graded: the hand-in {err}")
    if isinstance(assignment, (str, Assignment)):
        a = assignment if isinstance(assignment, Assignment) else load_assignment(assignment)
        result.update(assignment=a.name, possible=a.possible, manual=a.manual,
                      exercises=_empty(a, "not graded: the notebook could not be read"))
    return None, None


def _student_rng(seed: int, student: str):
    """The hidden cases' draws for one student: the batch's seed and the student's id together, so
    a run is repeated with its seed, and one student's hidden inputs tell nothing about another's."""
    digest = hashlib.sha256(str(student).encode("utf-8", "surrogatepass")).digest()
    return np.random.default_rng([int(seed), int.from_bytes(digest[:8], "little")])


def _run_exercises(chosen: Assignment, session: Session, rng, params: dict) -> dict[str, Report]:
    """Each graded exercise's Report: every visible case of the assignment first, then every
    hidden one, so no hidden input exists in the notebook's process while a case whose message
    the student reads runs; what goes wrong while hidden cases run is the instructor's to read
    (``session.hidden``). ``params`` are the student's own numbers, by exercise key."""
    plans = []
    for item in chosen.items:
        ex = item.exercise
        if ex.kind == "manual":
            continue
        case_rngs = case_generators(ex, np.random.default_rng(rng.integers(2**32)))
        defined = session.defined(ex.function)
        note = "" if defined else f"no function named {ex.function} was defined"
        report = Report(ex.key, ex.title, item.points, kind=ex.kind, note=note)

        def call(*args, backend=None, _ex=ex):
            return session.call(_ex.function, list(args), _ex.timeout, backend)

        plans.append((item, report, call if defined else _refuse, case_rngs, {}))
    for hidden in (False, True):
        session.hidden = hidden
        for item, report, call, case_rngs, outcomes in plans:
            weights, criteria = dict(item.weights), tuple(item.criteria_weights.items())
            for index, case in enumerate(item.exercise.cases):
                if case.hidden == hidden:
                    outcomes[index] = run_case(case, call, case_rngs[index], float(weights.get(case.name, case.weight)),
                                               params.get(item.key), criteria)
    for item, report, _, _, outcomes in plans:
        report.cases = [outcomes[i] for i in sorted(outcomes)]
    return {item.key: report for item, report, *_ in plans}


def _record(item, chosen, report, got: dict, result: dict) -> None:
    """One exercise's entry in ``result``: a manual answer kept for the instructor, or the
    cases' report with the integrity checks, hidden cases' messages kept from the student."""
    ex = item.exercise
    if ex.kind == "manual":
        answer, said = got["answers"].get(ex.key, ""), got.get("answer_notes", {}).get(ex.key, "")
        result["answers"][ex.key] = answer
        note = "graded by hand" + (f": {said}" if said else "" if answer else ": no answer found")
        if said:  # not answered is the student's to know; an answer found below its cell, the instructor's to check
            result["problems" if not answer else "flags"].append(f"{ex.key}: {said}")
        entry = Report(ex.key, ex.title, item.points, kind="manual", note=note).to_dict()
        entry.update(rubric=[list(line) for line in item.rubric], graded=None)
        result["exercises"].append(entry)
        return
    entry = report.to_dict()
    uses = got["forbidden"].get(ex.key, [])
    if uses:
        named = ", ".join(uses)
        result["flags"].append(f"{ex.key}: uses morolab's own {named}, which the exercise asks students to write "
                               "themselves")
        if chosen.on_forbidden == "zero":
            entry["earned"] = 0.0
            entry["note"] = f"scored 0: the answer uses {named}, which this exercise asks you to write yourself"
    uncounted = [c["name"] for c in entry["cases"] if c.get("uncounted")]
    if uncounted:
        result["problems"].append(f"{ex.key}: the grader could not compute its own answer for {', '.join(uncounted)}, "
                                  "so those cases were not counted: this exercise's grade is wrong for everyone (a bug "
                                  "in the grader: report it)")
    for case in entry["cases"]:
        if case["hidden"]:  # a hidden case shows its category only: its inputs are never shown
            case["detail"], case["message"] = case["message"], ("" if case["passed"] else "failed")
            for part in case["parts"]:
                part["detail"], part["message"] = part["message"], ("" if part["passed"] else "failed")
    result["exercises"].append(entry)
    digest = got["hashes"].get(ex.function)
    if digest:
        result["hashes"][ex.key] = digest


def _dynamic_flags(chosen: Assignment, got: dict, result: dict) -> None:
    """A flag for code that reaches for things dynamically (what it uses cannot be read from its
    source); with ``on_forbidden = "zero"`` every exercise it could answer scores 0."""
    uses = got["dynamic"]
    if not uses:
        return
    shown = ", ".join(uses[:6]) + (f" and {len(uses) - 6} more" if len(uses) > 6 else "")
    result["flags"].append(f"the notebook reaches for code or files dynamically ({shown}): what it uses cannot be "
                           "read from its source")
    if chosen.on_forbidden == "zero":
        for entry in result["exercises"]:
            if entry.get("kind") != "manual":
                entry["earned"] = 0.0
                entry["note"] = f"scored 0: the notebook uses {shown}, which this assignment does not allow"


def _refuse(*args, backend=None):
    raise CallFailed("not attempted")
