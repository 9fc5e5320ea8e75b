"""Running an exercise's cases: ``check`` for students in a notebook cell, ``grade_namespace`` for
the grader. Neither ever raises: a failing or crashing function is a failed case with a message."""

from __future__ import annotations

import os
import signal
import traceback
from dataclasses import dataclass, field

from ..errors import InvalidInputError
from .exercises import EXERCISES, Exercise

__all__ = ["CaseResult", "Report", "check", "grade_namespace", "grading"]


def grading() -> bool:
    """True while an instructor's grader runs the notebook (hidden cases count then)."""
    return bool(os.environ.get("MOROLAB_GRADING"))


@dataclass(frozen=True)
class CaseResult:
    name: str
    passed: bool
    message: str
    hidden: bool


@dataclass
class Report:
    """The result of one exercise: points earned of points possible, and each case's outcome."""

    key: str
    title: str
    points: float
    cases: list[CaseResult] = field(default_factory=list)
    note: str = ""

    @property
    def earned(self) -> float:
        counted = [c for c in self.cases]
        if not counted:
            return 0.0
        return round(self.points * sum(c.passed for c in counted) / len(counted), 3)

    def __str__(self) -> str:
        lines = [f"{self.title}: {self.earned:g} / {self.points:g} points"]
        if self.note:
            lines.append(f"  {self.note}")
        for c in self.cases:
            mark = "ok  " if c.passed else "FAIL"
            lines.append(f"  {mark} {c.name}{' (hidden)' if c.hidden else ''}" + ("" if c.passed else f": {c.message}"))
        return "\n".join(lines)

    def _repr_pretty_(self, p, cycle):  # IPython shows the text, not the dataclass
        p.text(str(self))

    def to_dict(self) -> dict:
        return {
            "key": self.key, "title": self.title, "points": self.points, "earned": self.earned, "note": self.note,
            "cases": [c.__dict__ for c in self.cases],
        }


class _Timeout(Exception):
    pass


def _run_case(case, function, seconds: float) -> CaseResult:
    def alarm(signum, frame):
        raise _Timeout()

    use_alarm = hasattr(signal, "setitimer")
    previous = None
    try:
        if use_alarm:
            try:
                previous = signal.signal(signal.SIGALRM, alarm)
                signal.setitimer(signal.ITIMER_REAL, seconds)
            except ValueError:  # not in the main thread: run without a time limit
                use_alarm = False
        case.run(function)
        return CaseResult(case.name, True, "", case.hidden)
    except _Timeout:
        return CaseResult(case.name, False, f"took longer than {seconds:g} s (an endless loop?)", case.hidden)
    except AssertionError as err:
        return CaseResult(case.name, False, str(err) or "wrong result", case.hidden)
    except Exception as err:  # the student's code crashed: say where, briefly
        last = traceback.format_exception_only(type(err), err)[-1].strip()
        return CaseResult(case.name, False, f"your function raised {last}", case.hidden)
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            if previous is not None:
                signal.signal(signal.SIGALRM, previous)


def _exercise(key: str) -> Exercise:
    try:
        return EXERCISES[key]
    except KeyError:
        raise InvalidInputError(f"unknown exercise {key!r}: the exercises are {', '.join(EXERCISES)}.") from None


def check(key: str, function, *, hidden: bool | None = None) -> Report:
    """Run exercise ``key``'s cases against ``function`` and return the Report (it prints
    itself in a notebook). Hidden cases run only while grading unless ``hidden`` says otherwise.

    >>> import morolab as ml
    >>> report = check("via", lambda d_k, d_k1: 0.5 * (d_k + d_k1) if d_k * d_k1 > 0 else 0.0)
    >>> report.earned, report.points
    (1.0, 1.0)
    """
    exercise = _exercise(key)
    hidden = grading() if hidden is None else hidden
    report = Report(exercise.key, exercise.title, exercise.points)
    if not callable(function):
        report.note = f"expected a function named {exercise.function}, got {type(function).__name__}"
        return report
    for case in exercise.cases:
        if case.hidden and not hidden:
            continue
        report.cases.append(_run_case(case, function, exercise.timeout))
    return report


def grade_namespace(namespace: dict, keys=None) -> list[Report]:
    """Grade every exercise (or ``keys``) against the functions defined in ``namespace`` (a
    notebook's globals), hidden cases included. A missing function scores 0 and says so."""
    reports = []
    for key in keys or EXERCISES:
        exercise = _exercise(key)
        function = namespace.get(exercise.function)
        if function is None:
            report = Report(exercise.key, exercise.title, exercise.points,
                            note=f"no function named {exercise.function} was defined")
            report.cases = [CaseResult(c.name, False, "not attempted", c.hidden) for c in exercise.cases]
        else:
            report = check(key, function, hidden=True)
        reports.append(report)
    return reports
