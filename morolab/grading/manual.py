"""Hand-given points: what an instructor scored by hand (the answers in words, each with its
rubric) brought back into the grades, from a CSV or from nbgrader's gradebook.

``morolab grade ... --manual scores.csv`` takes a CSV (UTF-8) with a ``student`` column, one
column per question graded by hand (the exercise's key, e.g. ``overshoot``) holding the points
given (empty: not graded yet), and optionally ``assignment`` (when a student's notebooks of
several assignments are graded together) and ``comment`` or ``<key> comment``. With nbgrader's
layout, ``--manual gradebook.db`` reads the points given in nbgrader's formgrader instead (its
answer cells are named ``answer-<key>``; its assignments are the course folder's
``submitted/<student>/<assignment>/``).

Points go to one hand-in each, or the file is refused with one line saying what is wrong and
what to do, before anything is graded: a file that is not UTF-8, a column twice, a row with more
fields than the header, a header without rows, an unknown student or question, an assignment
that is not the one a student's hand-in is graded as, two rows for the same hand-in, something
that is not a number, or more points than a question is worth.
"""

from __future__ import annotations

import codecs
import csv
import io
import math
import sqlite3
from pathlib import Path

from ..errors import InvalidInputError
from .exercises import EXERCISES

__all__ = ["read_manual", "check_manual", "apply_manual"]

_FIXED = ("student", "assignment", "comment")
_SAVE = "save it as UTF-8 (a spreadsheet's \"CSV UTF-8\") and give it again"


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


def _text(path: Path) -> str:
    """The file's text: UTF-8 (with or without a byte-order mark), or a refusal saying how to save it."""
    try:
        data = path.read_bytes()
    except OSError as err:
        _refuse(path, f"cannot be read ({err.strerror or err})")
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)) or b"\x00" in data[:400]:
        _refuse(path, f"is UTF-16 text: {_SAVE}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        _refuse(path, f"is not UTF-8 text (byte {err.start + 1} is not): {_SAVE}")


def _records(path: Path) -> list[tuple[int, list[str]]]:
    """The CSV's records with their row numbers (the header is row 1), blank lines left out."""
    try:
        rows = list(csv.reader(io.StringIO(_text(path), newline="")))
    except csv.Error as err:
        _refuse(path, f"cannot be read as CSV ({err}): {_SAVE}")
    return [(n, row) for n, row in enumerate(rows, start=1) if any(cell.strip() for cell in row)]


def _header(path: Path, header: list[str], rows) -> list[str]:
    """The header's column names, each checked: named (a blank one only over empty cells), once,
    and known (``student``, ``assignment``, ``comment``, a question graded by hand or its comment)."""
    names = [c.strip() for c in header]
    for i, name in enumerate(names):
        if not name and any(len(r) > i and r[i].strip() for _, r in rows):
            _refuse(path, f"column {i + 1} has no name in the header row: name it or remove it")
        if name and names.index(name) != i:
            _refuse(path, f"has the column {name!r} twice (columns {names.index(name) + 1} and {i + 1}): keep one")
    if "student" not in names:
        _refuse(path, "needs a column 'student' and one per question graded by hand (for example 'overshoot')")
    manual = {k for k, e in EXERCISES.items() if e.kind == "manual"}
    for column in filter(None, names):
        key = column[: -len(" comment")] if column.endswith(" comment") else column
        if column not in _FIXED and key not in manual:
            kind = "graded by its cases, not by hand" if key in EXERCISES else "no exercise"
            _refuse(path, f"has a column {column!r}, which is {kind}; the questions graded by hand are "
                          f"{', '.join(sorted(manual))}")
    return names


def _csv_scores(path: Path) -> dict:
    records = _records(path)
    if not records:
        _refuse(path, "is empty: give a header row ('student', then a column per question graded by hand, "
                      "such as 'overshoot') and a row per student")
    (_, header), rows = records[0], records[1:]
    names = _header(path, header, rows)
    if not rows:
        _refuse(path, "has a header but no rows: add a row per student graded by hand (student, points), or "
                      "leave --manual out")
    manual = {k for k, e in EXERCISES.items() if e.kind == "manual"}
    scores: dict = {}
    for n, raw in rows:
        if len(raw) > len(names):
            _refuse(path, f"row {n} has {len(raw)} fields but the header {len(names)}: a comma inside a comment? "
                          "Put the comment in double quotes")
        row = dict(zip(names, [cell.strip() for cell in raw] + [""] * (len(names) - len(raw))))
        student, assignment = row["student"], row.get("assignment", "") or None
        if not student:
            _refuse(path, f"row {n} names no student")
        if (student, assignment) in scores:
            _refuse(path, f"gives {student}" + (f" ({assignment})" if assignment else "") + f" twice (row {n} again)")
        given = {}
        for key in sorted(manual & set(row)):
            points = _points(row[key], path, n, key)
            if points is not None:
                given[key] = (points, row.get(f"{key} comment") or row.get("comment") or "", n)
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


def _hand_ins(student: str, graded: dict) -> dict:
    """The assignments ``student``'s hand-ins are graded as, by every name a row may give them
    (the assignment's own, and its nbgrader folder's): name -> Assignment."""
    return {name: a for (s, name), a in graded.items() if s == student and a is not None and name is not None}


def _target(path, student: str, assignment, graded: dict, where: str, strict: bool):
    """The Assignment a row's points go to, None for a gradebook's row that is not this batch's,
    or a refusal saying why the row fits no hand-in."""
    mine = _hand_ins(student, graded)
    if not any(s == student for s, _ in graded):
        if not strict:
            return None
        _refuse(path, f"{where} points, but {student} has no hand-in among these notebooks")
    own = sorted({a.name for a in mine.values()})
    if assignment is not None:
        if assignment in mine:
            return mine[assignment]
        if not strict:
            return None
        _refuse(path, f"{where} points for the assignment {assignment}, but {student}'s hand-in is graded as "
                      f"{' and '.join(own) or 'no assignment'}: write that in its assignment column, or leave it empty")
    if len(own) == 1:
        return next(iter(mine.values()))
    _refuse(path, f"{where} points without saying for which assignment, and {student}'s hand-ins are graded as "
                  f"{' and '.join(own)}: add an 'assignment' column")


def check_manual(path, scores: dict, graded: dict, *, strict: bool = True, left_out: list | None = None) -> dict:
    """The points of ``scores`` (from :func:`read_manual`) by the hand-in each goes to, (student,
    assignment name), or a refusal of the whole file: ``graded`` maps (student, name) to the
    Assignment each hand-in is graded as, under the assignment's own name and any other a row
    may give it (its nbgrader folder's). Two rows that go to the same hand-in, points for a
    question its assignment lacks or beyond what it is worth are refused. ``strict`` (a CSV) also
    refuses students and assignments not in the batch; nbgrader's gradebook holds the whole course,
    so its other assignments are left out, and ``left_out`` (a list) gets a line for each of them
    that gives points to a student of the batch."""
    placed: dict = {}
    rows: dict = {}
    for (student, assignment), given in scores.items():
        row = min((r for _, _, r in given.values() if r), default=None)
        where = f"row {row} gives {student}" if row else f"it gives {student}"
        chosen = _target(path, student, assignment, graded, where, strict)
        if chosen is None and given and left_out is not None and any(s == student for s, _ in graded):
            left_out.append(f"{student}'s points for {assignment}, which no hand-in here is graded as or handed in "
                            "under")
        if chosen is None or not given:
            continue
        for key, (points, _, _) in given.items():
            item = next((i for i in chosen.items if i.key == key), None)
            if item is None:
                _refuse(path, f"{where} points for {key}, but {chosen.name} has no such question")
            if not 0 <= points <= item.points:
                _refuse(path, f"{where} {points:g} points for {key}, which is worth {item.points:g}")
        target = (student, chosen.name)
        if target in placed:
            other = rows[target]
            _refuse(path, f"{'rows ' + str(other) + ' and ' + str(row) if other and row else 'two rows'} both give "
                          f"{student}'s {chosen.name} points (one of them names no assignment, or another name of "
                          "it): keep one")
        placed[target], rows[target] = given, row
    return placed


def apply_manual(results, scores: dict) -> None:
    """Put the hand-given points into the results: ``scores`` as :func:`check_manual` returns them,
    by (student, assignment name). Each manual exercise gets ``earned``, ``graded`` and
    ``comment``, each result ``manual_earned`` (the sum of the points given, None where none were)."""
    for r in results:
        given = scores.get((r["student"], r.get("assignment"))) or {}
        total = None
        for e in r["exercises"]:
            if e.get("kind") != "manual" or e["key"] not in given:
                continue
            points, comment, _ = given[e["key"]]
            e.update(earned=points, graded=True, comment=comment)
            total = (total or 0.0) + points
        r["manual_earned"] = total
