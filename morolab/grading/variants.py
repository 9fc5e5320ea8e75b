"""A variant per student: the numbers an exercise gives each student as their own (their servo,
their move, their line), drawn from their id.

The draw is a stable hash of the numbers' name (``SERVO``) and the student's id, so the same student gets
the same numbers every time (``morolab exercises --roster`` writes them into the student's copy,
and the grader draws them again when it grades). The numbers sit in one cell of the notebook,
marked ``{"morolab": {"parameters": true}}``, as plain assignments (``SERVO = {...}``). The grader
grades a notebook with its own student's numbers: it runs the notebook with that cell replaced by
the student's, compares with references computed from them, and flags a notebook whose cell held
other numbers (a copy of a classmate's notebook, or an edited cell). An answer that copies a
classmate's numbers into its code fails against the student's own.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .cases import default_params
from .reading import PARAMETERS_MARK as MARK

__all__ = ["student_params", "parameter_source", "run_with_parameters", "student_copies", "MARK", "parametrised"]

def parametrised(exercises) -> list:
    """The exercises among ``exercises`` that give each student numbers of their own."""
    return [ex for ex in exercises if ex.parameters is not None]


def _seed(name: str, student: str) -> int:
    """The seed of ``student``'s numbers called ``name`` (exercises that share their numbers, as
    E11's two share MEASURED, draw the same)."""
    return int(hashlib.sha256(f"morolab variant:{name}:{student}".encode()).hexdigest()[:16], 16)


def student_params(ex, student: str | None, variants: bool):
    """The numbers exercise ``ex`` gives ``student``: drawn from their id where ``variants`` is
    on (the same every time), else everyone's (the exercise's default); None for an exercise
    without parameters.

    >>> from morolab.grading import EXERCISES
    >>> student_params(EXERCISES["pwm"], "s001", False)
    {'slope': 3.5096, 'intercept': 8.974, 'v_min': 27.59}
    >>> student_params(EXERCISES["pwm"], "s001", True) == student_params(EXERCISES["pwm"], "s001", True)
    True
    """
    if ex.parameters is None:
        return None
    if not variants or student is None:
        return default_params(ex)
    drawn = ex.parameters.draw(np.random.default_rng(_seed(ex.parameters.name, str(student))))
    return json.loads(json.dumps(drawn))  # plain numbers and lists, as the notebook holds them


def parameter_source(exercises, params: dict, *, own: bool) -> str:
    """The parameters cell for ``exercises`` (those with parameters) and their numbers
    ``params`` (by exercise key): one assignment per exercise, under a comment saying whose the
    numbers are and that the code must use the names."""
    whose = ("# Your own numbers, drawn from your student id: the grader grades this notebook with them."
             if own else "# The numbers this exercise gives (your instructor may give each student their own).")
    lines = [whose, "# Use the names (for example SERVO[\"slope\"]), never the numbers themselves in your code."]
    named = {}
    for ex in parametrised(exercises):  # exercises sharing their numbers share a line
        named.setdefault(ex.parameters.name, f"{ex.parameters.name} = {json.dumps(params[ex.key])}  "
                                             f"# {ex.parameters.about}")
    return "\n".join(lines + list(named.values()))


def run_with_parameters(cells: list[str], marked: list[int], source: str) -> tuple[list[str], str, int]:
    """The code cells to run (``cells``, the notebook's sources as the grader read them) with the
    parameters cells (indices ``marked``) holding ``source``, or ``source`` as a new first cell
    where none is marked; what was wrong with the notebook's own: "" (it held ``source``),
    "other" (it held other numbers) or "missing" (it had no parameters cell); and by how many
    places the notebook's cells moved (1 where a first cell was added, else 0)."""
    out = list(cells)
    if not marked:
        return [source] + out, "missing", 1
    problem = ""
    for i in marked:
        if out[i].strip() != source.strip():
            problem = "other"
        out[i] = source
    return out, problem, 0


def student_copies(solutions, exercises, students) -> list:
    """Each student's own copy of every solution notebook, written to
    ``exercises/<student>/<name>.ipynb`` (the folder named from the id as the feedback's is):
    the student copy (solutions stripped) with the parameters cell holding that student's
    numbers for the notebook's assignment. Returns the files written."""
    import nbformat

    from .assignments import ASSIGNMENTS
    from .notebooks import to_exercise
    from .reports import folder_names

    written = []
    sources = sorted(Path(solutions).glob("*.ipynb"))
    for student, folder in zip(students, folder_names(students)):
        for path in sources:
            nb = to_exercise(nbformat.read(path, as_version=4))
            chosen = ASSIGNMENTS.get(nb.metadata.get("morolab", {}).get("assignment"))
            exercises_of = parametrised([i.exercise for i in chosen.items]) if chosen else []
            if exercises_of:
                params = {ex.key: student_params(ex, student, True) for ex in exercises_of}
                source = parameter_source(exercises_of, params, own=True)
                for cell in nb.cells:
                    if cell.cell_type == "code" and cell.metadata.get("morolab", {}).get(MARK) is True:
                        cell.source = source
            target = Path(exercises) / folder / path.name
            target.parent.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, target)
            written.append(target)
    return written
