"""Graded exercises: checks students run in their notebook, and the instructor's grader.

In an exercise notebook::

    def cubic_coefficients(q0, q1, v0, v1, t1):
        # YOUR CODE HERE
        return [0.0, 0.0, 0.0, 0.0]

    ml.grading.check("cubic", cubic_coefficients)      # the visible cases: what passes and what not

The instructor grades a class with one command, ``morolab grade submissions/ --csv grades.csv``:
each notebook runs in a sandbox, the grader calls its functions through a narrow channel (plain
numbers in and out) and scores them in its own process on freshly drawn hidden cases (the visible
ones, which ``check()`` runs, are practice). ``morolab exercises`` writes ``exercises/`` from
``solutions/``.

The rooms of the grader: ``kit`` (what an exercise is made of), ``sets_paper``, ``sets_robot``,
``sets_design`` and ``sets_profiles`` (the exercises, listed in ``exercises``), ``assignments``
(what is graded), ``cases`` (running them), ``runner`` (the program inside the sandbox),
``sandbox`` and ``builds`` (what the notebook runs in and sees), ``reading`` (a hand-in read under limits, in a process of
its own), ``session`` and ``grader`` (one notebook), ``variants`` (each student's own numbers),
``integrity`` (flags), ``hand_ins`` (who handed in what), ``classroom`` (a class, N at a time),
``manual`` (points given by hand), ``reports`` (CSV, feedback, summary).
"""

from . import classroom, hand_ins, reports
from .assignments import ASSIGNMENTS, Assignment, load_assignment
from .cases import CaseResult, Report, check, grading
from .exercises import EXERCISES, Case, Exercise
from .grader import grade_notebook
from .notebooks import generate, to_exercise
from .sandbox import Limits, protections

__all__ = [
    "ASSIGNMENTS", "Assignment", "EXERCISES", "Case", "CaseResult", "Exercise", "Limits", "Report",
    "check", "generate", "grade_notebook", "grading", "load_assignment", "protections", "to_exercise",
]
