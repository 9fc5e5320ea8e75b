"""nbgrader interoperability: our solution notebooks as nbgrader source notebooks.

Our markers are nbgrader's (``### BEGIN SOLUTION`` / ``### END SOLUTION``), so nbgrader strips
the same answers. :func:`source_notebook` adds nbgrader's cell metadata: each answer cell becomes
a solution cell, and each ``ml.grading.check("key", f)`` cell a locked, autograded test cell
worth the exercise's points (all or nothing, as nbgrader scores a test cell), which passes when
every visible case does; an answer in words becomes a manually graded answer cell. nbgrader then
runs those checks in the student's own kernel, with no sandbox and no hidden cases: use it to hand
out and collect, and ``morolab grade`` to score.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

from ..errors import InvalidInputError
from .assignments import ASSIGNMENTS, load_assignment
from .notebooks import _marker

__all__ = ["source_notebook", "write_sources"]

_CHECK = re.compile(r"""^\s*ml\.grading\.check\(\s*["']([\w-]+)["']\s*,\s*(\w+)\s*(?:,\s*(\w+)\s*)?\)\s*$""")


def source_notebook(solution, assignment=None):
    """An nbgrader source notebook (a copy) from one of our solution notebooks (an nbformat node)."""
    nb = copy.deepcopy(solution)
    name = assignment or nb.metadata.get("morolab", {}).get("assignment")
    points = {i.key: i.points for i in load_assignment(name).items} if name else {}
    for n, cell in enumerate(nb.cells):
        meta = {"schema_version": 3, "grade": False, "solution": False, "locked": False, "grade_id": f"cell-{n}"}
        check = _CHECK.match(cell.source.strip()) if cell.cell_type == "code" else None
        answer = cell.metadata.get("morolab", {}).get("answer") if cell.cell_type == "markdown" else None
        if cell.cell_type == "code" and cell.metadata.get("morolab", {}).get("parameters"):
            meta.update(locked=True)  # the student's numbers: read-only in nbgrader as in our grader
        elif cell.cell_type == "code" and any(_marker(line) for line in cell.source.splitlines()):
            meta.update(solution=True)
        elif answer in points:  # an answer in words: nbgrader's manually graded answer cell
            meta.update(solution=True, grade=True, points=points[answer], grade_id=f"answer-{answer}")
        elif check:
            key, function, params = check.groups()
            if key not in points:
                raise InvalidInputError(f"cell {n + 1} checks {key!r}, which assignment {name!r} does not grade.")
            given = f", {params}" if params else ""
            cell.source = (f'report = ml.grading.check("{key}", {function}{given})\nprint(report)\n'
                           f'assert report.earned == report.points, "some cases fail: see above"')
            meta.update(grade=True, locked=True, points=points[key], grade_id=f"check-{key}")
        cell.metadata["nbgrader"] = meta
    return nb


def write_sources(solutions: str | Path, course_source: str | Path) -> list[Path]:
    """Write ``course_source/<assignment>/<name>.ipynb`` for every solution notebook that names a
    shipped assignment with graded functions; returns the files written."""
    import nbformat

    written = []
    for path in sorted(Path(solutions).glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        name = nb.metadata.get("morolab", {}).get("assignment")
        if name not in ASSIGNMENTS:
            continue
        target = Path(course_source) / name / path.name
        target.parent.mkdir(parents=True, exist_ok=True)
        nbformat.write(source_notebook(nb, name), target)
        written.append(target)
    return written
