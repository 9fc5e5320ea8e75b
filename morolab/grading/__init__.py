"""Graded exercises: checks students run in their notebook, and the instructor's grader.

In an exercise notebook::

    def cubic_coefficients(q0, q1, v0, v1, t1):
        # YOUR CODE HERE
        return [0.0, 0.0, 0.0, 0.0]

    ml.grading.check("cubic", cubic_coefficients)      # prints what passes and what does not

The instructor grades every submission with one command, ``morolab grade submissions/*.ipynb``,
which runs each notebook in a fresh kernel and scores its functions on all cases, hidden ones
included. ``morolab exercises`` writes ``exercises/`` from ``solutions/``.
"""

from .checks import CaseResult, Report, check, grade_namespace, grading
from .exercises import EXERCISES, Case, Exercise
from .notebooks import generate, grade_notebook, to_exercise

__all__ = [
    "EXERCISES", "Case", "CaseResult", "Exercise", "Report",
    "check", "grade_namespace", "grading", "generate", "grade_notebook", "to_exercise",
]
