"""Hand-given points: what an instructor scored by hand (the answers in words, each with its
rubric) brought back into the grades, from a CSV or from nbgrader's gradebook.

``morolab grade ... --manual scores.csv`` takes a CSV with a ``student`` column, one column per
question graded by hand (the exercise's key, e.g. ``overshoot``) holding the points given (empty:
not graded yet), and optionally ``assignment`` (when a student's notebooks of several assignments
are graded together) and ``comment`` or ``<key> comment``. With nbgrader's layout, ``--manual
gradebook.db`` reads the points given in nbgrader's formgrader instead (its answer cells are
named ``answer-<key>``). A file that names an unknown student or question, gives something that
is not a number, or more points than a question is worth is refused with a one-line reason,
before anything is graded.
"""

from __future__ import annotations

import csv
import math
import sqlite3
from pathlib import Path

from ..errors import InvalidInputError
from .exercises import EXERCISES

__all__ = ["read_manual", "check_manual", "apply_manual"]

_FIXED = ("student", "assignment", "comment")


def _refuse(path, why: str):
    raise InvalidInputError(f"the manual scores {Path(path).name}: {why}")


def _points(text, path, row: int, key: str):
    """The points a cell gives, None for an empty one (not graded yet)."""
    text = (text or "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        _refuse(path, f"row {row} gives {key} {text[:20]!r}: give a number of points, or leave it empty")
    return value


def _csv_scores(path: Path) -> dict:
    try:
        with path.open(encoding="utf-8-sig", newline="") as f:
            rows = list(csv.DictReader(f))
            header = [c.strip() for c in (rows[0].keys() if rows else [])]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        _refuse(path, f"cannot be read ({err})")
    if "student" not in header:
        _refuse(path, "needs a column 'student' and one per question graded by hand (for example 'overshoot')")
    manual = {k for k, e in EXERCISES.items() if e.kind == "manual"}
    for column in header:
        key = column[: -len(" comment")] if column.endswith(" comment") else column
        if column not in _FIXED and key not in manual:
            kind = "graded by its cases, not by hand" if key in EXERCISES else "no exercise"
            _refuse(path, f"has a column {column!r}, which is {kind}; the questions graded by hand are "
                          f"{', '.join(sorted(manual))}")
    scores: dict = {}
    for n, raw in enumerate(rows, start=2):
        row = {k.strip(): (v or "") for k, v in raw.items() if k is not None}
        student, assignment = row["student"].strip(), row.get("assignment", "").strip() or None
        if not student:
            _refuse(path, f"row {n} names no student")
        if (student, assignment) in scores:
            _refuse(path, f"gives {student}" + (f" ({assignment})" if assignment else "") + f" twice (row {n} again)")
        given = {}
        for key in sorted(manual & set(row)):
            points = _points(row[key], path, n, key)
            comment = (row.get(f"{key} comment") or row.get("comment") or "").strip()
            if points is not None:
                given[key] = (points, comment, n)
        scores[(student, assignment)] = given
    return scores


#: nbgrader's gradebook: from a grade (or a comment) of a cell to its student and assignment.
_JOINS = """
JOIN base_cell ON {0}.cell_id = base_cell.id
JOIN submitted_notebook ON {0}.notebook_id = submitted_notebook.id
JOIN submitted_assignment ON submitted_notebook.assignment_id = submitted_assignment.id
JOIN assignment ON submitted_assignment.assignment_id = assignment.id
JOIN student ON submitted_assignment.student_id = student.id
WHERE base_cell.name LIKE 'answer-%'
"""
_GRADEBOOK = ("SELECT student.id, assignment.name, base_cell.name, grade.manual_score FROM grade"
              + _JOINS.format("grade"))
_COMMENTS = ("SELECT student.id, assignment.name, base_cell.name, comment.manual_comment FROM comment"
             + _JOINS.format("comment"))


def _gradebook_scores(path: Path) -> dict:
    """Points given in nbgrader's formgrader: the manual score of each answer cell."""
    try:
        db = sqlite3.connect(f"file:{path.resolve()}?mode=ro", uri=True)
        try:
            grades = db.execute(_GRADEBOOK).fetchall()
            comments = {row[:3]: row[3] for row in db.execute(_COMMENTS).fetchall()}
        finally:
            db.close()
    except sqlite3.Error as err:
        _refuse(path, f"is not nbgrader's gradebook ({err}): give its gradebook.db, or a CSV")
    scores: dict = {}
    for student, assignment, cell, points in grades:
        key = cell[len("answer-"):]
        if key not in EXERCISES or EXERCISES[key].kind != "manual" or points is None:
            continue
        comment = (comments.get((student, assignment, cell)) or "").strip()
        scores.setdefault((student, assignment), {})[key] = (float(points), comment, None)
    return scores


def read_manual(path) -> dict:
    """The hand-given points in ``path`` (a CSV, or nbgrader's ``gradebook.db``): by (student,
    assignment or None) the points, comment and row given per question."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"no manual scores file at {path}.")
    return _gradebook_scores(path) if path.suffix == ".db" else _csv_scores(path)


def _assignment_of(student: str, assignment, graded: dict):
    """The assignment a row's points go to, or None where the row does not fit the batch."""
    mine = {a.name: a for (s, _), a in graded.items() if s == student and a is not None}
    if assignment is not None:
        return mine.get(assignment)
    return next(iter(mine.values())) if len(mine) == 1 else None


def check_manual(path, scores: dict, graded: dict, *, strict: bool = True) -> None:
    """Refuse ``scores`` (from :func:`read_manual`) that do not fit the batch: ``graded`` maps
    (student, assignment name) to the Assignment each hand-in is graded as. ``strict`` (a CSV)
    also refuses students not in the batch; nbgrader's gradebook holds the whole course."""
    for (student, assignment), given in scores.items():
        row = min((r for _, _, r in given.values() if r), default=None)
        where = f"row {row} gives {student}" if row else f"it gives {student}"
        chosen = _assignment_of(student, assignment, graded)
        if chosen is None:
            if not strict:
                continue
            if not any(s == student for s, _ in graded):
                _refuse(path, f"{where} points, but {student} has no hand-in among these notebooks")
            _refuse(path, f"{where} points without saying for which assignment: add an 'assignment' column")
        for key, (points, _, _) in given.items():
            item = next((i for i in chosen.items if i.key == key), None)
            if item is None:
                _refuse(path, f"{where} points for {key}, but {chosen.name} has no such question")
            if not 0 <= points <= item.points:
                _refuse(path, f"{where} {points:g} points for {key}, which is worth {item.points:g}")


def apply_manual(results, scores: dict) -> None:
    """Put the hand-given points into the results (checked first with :func:`check_manual`):
    each manual exercise gets ``earned``, ``graded`` and ``comment``, each result
    ``manual_earned`` (the sum of the points given, None where none were)."""
    for r in results:
        given = scores.get((r["student"], r.get("assignment"))) or scores.get((r["student"], None)) or {}
        total = None
        for e in r["exercises"]:
            if e.get("kind") != "manual" or e["key"] not in given:
                continue
            points, comment, _ = given[e["key"]]
            e.update(earned=points, graded=True, comment=comment)
            total = (total or 0.0) + points
        r["manual_earned"] = total
