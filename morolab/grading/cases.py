"""Running an exercise's cases: :func:`check` for students in a notebook cell (visible cases only),
and :func:`run_case`, which the grader uses with its sandboxed ``call``. Neither ever raises on
the student's account, and both fail closed: a failing, crashing or slow function, an answer that
is not numbers of the asked shape, or anything else that stops its reading or comparison is a
failed case with a message. Only the grader's own failure (:class:`ReferenceFailed`) leaves a
case uncounted, and the report says so for the instructor."""

from __future__ import annotations

import os
import signal
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError
from .exercises import BACKEND, EXERCISES, CallFailed, Exercise, ReferenceFailed
from .runner import _BackendProxy, plain

__all__ = ["CaseResult", "Report", "check", "grading", "run_case", "run_cases", "exercise", "NOT_AN_ANSWER"]

#: What a student reads when their function returned something that is not an answer.
NOT_AN_ANSWER = "your function returned something that is not numbers"


def grading() -> bool:
    """True while the instructor's grader runs the notebook (its sandbox sets ``MOROLAB_GRADING``);
    the students' :func:`check` cells then skip their work, since the grader scores on its own."""
    return bool(os.environ.get("MOROLAB_GRADING"))


@dataclass(frozen=True)
class CaseResult:
    """One case's outcome; ``uncounted`` marks the grader's own failure (weight 0)."""

    name: str
    passed: bool
    message: str
    hidden: bool
    weight: float = 1.0
    uncounted: bool = False


@dataclass
class Report:
    """The result of one exercise: points earned of points possible, and each case's outcome.

    Visible cases are practice, hidden cases are the grade: ``earned`` is the points times the
    passed share of the hidden cases' weights, never more than ``points``. Only a report without
    hidden cases (what :func:`check` shows a student) is scored on its visible cases. A hidden
    case shows only whether it passed.
    """

    key: str
    title: str
    points: float
    cases: list[CaseResult] = field(default_factory=list)
    note: str = ""
    kind: str = "function"

    @property
    def earned(self) -> float:
        graded = [c for c in self.cases if c.hidden] or self.cases
        total = sum(c.weight for c in graded)
        if self.kind == "manual" or total <= 0:
            return 0.0
        share = sum(c.weight for c in graded if c.passed) / total
        return round(min(self.points, max(0.0, self.points * share)), 3)

    def __str__(self) -> str:
        if self.kind == "manual":
            return f"{self.title}: graded by hand ({self.points:g} points)" + (f"\n  {self.note}" if self.note else "")
        lines = [f"{self.title}: {self.earned:g} / {self.points:g} points"]
        if self.note:
            lines.append(f"  {self.note}")
        for c in self.cases:
            mark = "ok  " if c.passed else "FAIL"
            why = "" if c.passed or c.hidden else f": {c.message}"
            lines.append(f"  {mark} {c.name}{' (hidden)' if c.hidden else ''}{why}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        passed = sum(c.passed for c in self.cases)
        return (f"Report({self.key!r}, {self.earned:g} / {self.points:g} points, "
                f"{passed} of {len(self.cases)} cases passed)")

    def _repr_pretty_(self, p, cycle):  # IPython shows the text, not the dataclass
        p.text(str(self))

    def to_dict(self) -> dict:
        return {
            "key": self.key, "title": self.title, "points": self.points, "earned": self.earned, "note": self.note,
            "kind": self.kind, "cases": [dict(c.__dict__) for c in self.cases],
        }


def exercise(key: str) -> Exercise:
    """The exercise named ``key``, or a clear error listing the names."""
    try:
        return EXERCISES[key]
    except (KeyError, TypeError):
        raise InvalidInputError(f"unknown exercise {key!r}: the exercises are {', '.join(EXERCISES)}.") from None


def run_case(case, call, rng, weight: float) -> CaseResult:
    """Run one case with ``call(*args, backend=None)`` (the student's function behind whatever
    channel) and return its outcome, failing closed: only :class:`ReferenceFailed` (the grader's
    inputs or reference could not be computed) leaves it uncounted."""
    try:
        case.run(call, rng)
        return CaseResult(case.name, True, "", case.hidden, weight)
    except ReferenceFailed as err:
        return CaseResult(case.name, False, f"not counted: the grader could not compute this case ({err})"[:300],
                          case.hidden, 0.0, uncounted=True)
    except (AssertionError, CallFailed) as err:
        message = str(err) or "wrong result"
    except Exception as err:  # the answer broke its own reading or comparison: it fails
        message = f"your answer could not be read or compared ({type(err).__name__})"
    return CaseResult(case.name, False, message[:300], case.hidden, weight)


def run_cases(ex: Exercise, call, rng, *, points: float | None = None, hidden: bool = True, weights=None) -> Report:
    """Run ``ex``'s cases with ``call`` (see :func:`run_case`) and return the Report. ``weights``
    maps case names to weights that replace the exercise's own; ``hidden`` False leaves the
    hidden cases out."""
    weights = weights or {}
    report = Report(ex.key, ex.title, ex.points if points is None else float(points), kind=ex.kind)
    for case in ex.cases:
        if case.hidden and not hidden:
            continue
        report.cases.append(run_case(case, call, rng, float(weights.get(case.name, case.weight))))
    return report


class _Timeout(BaseException):
    pass


class _LocalBackend(_BackendProxy):
    """The simulator a student's check plays on, behind the same five methods and the same
    validation as the grader's (so what passes here passes there)."""

    def __init__(self, host):
        self._host = host

    def _ask(self, method, *args):
        try:
            return self._host(method, [plain(a) for a in args])
        except ValueError as err:
            raise RuntimeError(str(err)) from None


def _local_call(function, ex: Exercise):
    """``call`` for a student's check: the function itself, under an alarm, its answer turned into
    plain numbers exactly as the grader's sandbox does."""

    def call(*args, backend=None):
        if backend is not None:
            args = tuple(_LocalBackend(backend) if a == BACKEND else a for a in args)

        def alarm(signum, frame):
            raise _Timeout()

        use_alarm = hasattr(signal, "setitimer")
        if use_alarm:
            try:
                previous = signal.signal(signal.SIGALRM, alarm)
                signal.setitimer(signal.ITIMER_REAL, ex.timeout)
            except ValueError:  # not in the main thread: run without a time limit
                use_alarm = False
        try:
            value = function(*args)
        except _Timeout:
            raise CallFailed(f"took longer than {ex.timeout:g} s (an endless loop?)") from None
        except Exception as err:
            raise CallFailed(f"your function raised {type(err).__name__}: {err}"[:300]) from None
        finally:
            if use_alarm:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, previous)
        try:
            return None if value is None else plain(value)
        except TypeError as err:
            raise CallFailed(f"{NOT_AN_ANSWER}: {err}"[:300]) from None

    return call


def check(key: str, function, *, hidden: bool = False) -> Report:
    """Run exercise ``key``'s visible cases against ``function`` and return the Report (it prints
    itself in a notebook). Hidden cases run only in the instructor's grader.

    >>> report = check("via", lambda d_k, d_k1: 0.5 * (d_k + d_k1) if d_k * d_k1 > 0 else 0.0)
    >>> report.earned, report.points
    (1.0, 1.0)
    """
    ex = exercise(key)
    if hidden:
        raise InvalidInputError("hidden cases run only in the instructor's grader, drawn afresh each time: "
                                "check(...) runs the visible ones; make the function right for every input.")
    if ex.kind == "manual":
        return Report(ex.key, ex.title, ex.points, kind="manual", note="your instructor reads this answer")
    if grading():
        return Report(ex.key, ex.title, ex.points, note="the grader scores this exercise on its own")
    if not callable(function):
        report = Report(ex.key, ex.title, ex.points)
        report.note = f"expected a function named {ex.function}, got {type(function).__name__}"
        return report
    report = run_cases(ex, _local_call(function, ex), np.random.default_rng(), hidden=False)
    hidden = sum(c.hidden for c in ex.cases)
    if hidden:
        report.note = (f"visible cases only: the grader also runs {hidden} hidden case{'s' * (hidden != 1)}, "
                       "drawn afresh each time")
    return report
