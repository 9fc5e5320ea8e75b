"""Running an exercise's cases: :func:`check` for students in a notebook cell (visible cases only),
and :func:`run_case`, which the grader uses with its sandboxed ``call``. Neither ever raises on
the student's account, and both fail closed: a failing, crashing or slow function, an answer that
is not numbers of the asked shape, or anything else that stops its reading or comparison is a
failed case with a message. Only the grader's own failure (:class:`ReferenceFailed`) leaves a
case uncounted, and the report says so for the instructor."""

from __future__ import annotations

import json
import os
import signal
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError
from .exercises import BACKEND, EXERCISES, CallFailed, Exercise, ReferenceFailed
from .runner import _BackendProxy, plain

__all__ = ["CaseResult", "Report", "check", "grading", "run_case", "run_cases", "exercise", "default_params",
           "hidden_categories", "case_generators", "NOT_AN_ANSWER"]

#: What a student reads when their function returned something that is not an answer.
NOT_AN_ANSWER = "your function returned something that is not numbers"


def grading() -> bool:
    """True while the instructor's grader runs the notebook (its sandbox sets ``MOROLAB_GRADING``);
    the students' :func:`check` cells then skip their work, since the grader scores on its own."""
    return bool(os.environ.get("MOROLAB_GRADING"))


@dataclass(frozen=True)
class CaseResult:
    """One case's outcome: ``score`` is its share earned (0 to 1; for a case judged on several
    criteria, the weights of those met, each of ``parts`` a criterion with whether it was met and
    why not); ``uncounted`` marks the grader's own failure (weight 0)."""

    name: str
    passed: bool
    message: str
    hidden: bool
    weight: float = 1.0
    uncounted: bool = False
    score: float | None = None
    parts: tuple = ()

    @property
    def share(self) -> float:
        return float(self.passed) if self.score is None else self.score


@dataclass
class Report:
    """The result of one exercise: points earned of points possible, and each case's outcome.

    Visible cases are practice, hidden cases are the grade: ``earned`` is the points times the
    hidden cases' weighted share (a case judged on several criteria counts the share of them it
    met), never more than ``points``. Only a report without hidden cases (what :func:`check` shows
    a student) is scored on its visible cases. A hidden case shows only its category (its name)
    and whether it passed.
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
        share = sum(c.weight * c.share for c in graded) / total
        return round(min(self.points, max(0.0, self.points * share)), 3)

    def __str__(self) -> str:
        if self.kind == "manual":
            return f"{self.title}: graded by hand ({self.points:g} points)" + (f"\n  {self.note}" if self.note else "")
        lines = [f"{self.title}: {self.earned:g} / {self.points:g} points"]
        if self.note:
            lines.append(f"  {self.note}")
        for c in self.cases:
            mark = "ok  " if c.passed else ("PART" if c.share > 0 else "FAIL")
            why = "" if c.passed or c.hidden or c.parts else f": {c.message}"
            lines.append(f"  {mark} {c.name}{' (hidden)' if c.hidden else ''}{why}")
            for p in c.parts:  # each criterion of a case judged on several
                said = "" if p["passed"] else f": {p['message']}"
                lines.append(f"         {p['criterion']} {p['score']:.0%} (weight {p['weight']:g}){said}")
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
            "kind": self.kind, "cases": [{**c.__dict__, "parts": [dict(p) for p in c.parts]} for c in self.cases],
        }


def exercise(key: str) -> Exercise:
    """The exercise named ``key``, or a clear error listing the names."""
    try:
        return EXERCISES[key]
    except (KeyError, TypeError):
        raise InvalidInputError(f"unknown exercise {key!r}: the exercises are {', '.join(EXERCISES)}.") from None


def _outcome(case, call, rng, params):
    """What ``case.run`` gave, and the student's failure as a message ("" where there was none)."""
    try:
        return case.run(call, rng, params), ""
    except ReferenceFailed:
        raise
    except (AssertionError, CallFailed) as err:
        return None, str(err) or "wrong result"
    except Exception as err:  # the answer broke its own reading or comparison: it fails
        return None, f"your answer could not be read or compared ({type(err).__name__})"


def _criterion(judged: dict, name: str, failure: str) -> tuple[float, str]:
    """One criterion's score and why it is not full: "" in the case's answer is full marks, a
    reason alone nothing, a (score, reason) pair that share; all missed when the case failed."""
    said = judged.get(name)
    if failure:
        return 0.0, failure
    if said == "":
        return 1.0, ""
    if isinstance(said, str):
        return 0.0, said
    if isinstance(said, tuple) and len(said) == 2 and 0.0 <= said[0] <= 1.0:
        return float(said[0]), str(said[1])
    return 0.0, f"{name}: not judged"


def _judged(case, outcome, failure: str, weight: float, criteria) -> CaseResult:
    """A case judged on ``criteria`` ((name, weight) pairs), each scored by :func:`_criterion`."""
    judged = outcome if isinstance(outcome, dict) else {}
    parts = []
    for name, w in criteria:
        score, why = _criterion(judged, name, failure)
        parts.append({"criterion": name, "score": round(score, 3), "passed": score >= 1.0, "message": why[:300],
                      "weight": float(w)})
    total = sum(p["weight"] for p in parts)
    score = sum(p["weight"] * p["score"] for p in parts) / total if total > 0 else 0.0
    message = "; ".join(dict.fromkeys(p["message"] for p in parts if not p["passed"]))
    return CaseResult(case.name, score >= 1.0, message[:600], case.hidden, weight, score=round(score, 6),
                      parts=tuple(parts))


def run_case(case, call, rng, weight: float, params=None, criteria=()) -> CaseResult:
    """Run one case with ``call(*args, backend=None)`` (the student's function behind whatever
    channel) and return its outcome, failing closed: only :class:`ReferenceFailed` (the grader's
    inputs or reference could not be computed) leaves it uncounted. ``params`` are the student's
    parameters; ``criteria`` ((name, weight) pairs) score a case of an exercise judged on several."""
    try:
        outcome, failure = _outcome(case, call, rng, params)
    except ReferenceFailed as err:
        return CaseResult(case.name, False, f"not counted: the grader could not compute this case ({err})"[:300],
                          case.hidden, 0.0, uncounted=True)
    if criteria:
        return _judged(case, outcome, failure, weight, criteria)
    return CaseResult(case.name, not failure, failure[:300], case.hidden, weight)


def case_generators(ex: Exercise, rng) -> list:
    """A generator of its own for each of ``ex``'s cases, drawn from ``rng`` all at once: what a
    hidden category draws depends on the run's seed alone, never on how an answer did in the
    categories before it."""
    return [np.random.default_rng(int(s)) for s in rng.integers(2**63, size=len(ex.cases))]


def run_cases(ex: Exercise, call, rng, *, points: float | None = None, hidden: bool = True, weights=None,
              params=None, criteria=None) -> Report:
    """Run ``ex``'s cases with ``call`` (see :func:`run_case`) and return the Report. ``weights``
    maps case names to weights that replace the exercise's own, ``criteria`` criterion names to
    weights; ``hidden`` False leaves the hidden cases out; ``params`` are the student's
    parameters (the exercise's default ones when None)."""
    weights = weights or {}
    params = default_params(ex) if params is None else params
    chosen = dict(ex.criteria)
    chosen.update(criteria or {})
    report = Report(ex.key, ex.title, ex.points if points is None else float(points), kind=ex.kind)
    for case, case_rng in zip(ex.cases, case_generators(ex, rng)):
        if case.hidden and not hidden:
            continue
        report.cases.append(run_case(case, call, case_rng, float(weights.get(case.name, case.weight)), params,
                                     tuple(chosen.items())))
    return report


def default_params(ex: Exercise):
    """Everyone's parameters of ``ex`` (a copy), or None for an exercise without."""
    return None if ex.parameters is None else json.loads(json.dumps(ex.parameters.default))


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


def hidden_categories(ex: Exercise) -> list[str]:
    """The categories of ``ex``'s hidden cases (their names): all a student is told about them."""
    return [c.name for c in ex.cases if c.hidden]


def _given_params(ex: Exercise, parameters):
    """The parameters a student's check runs with: the ones their notebook holds (checked to be
    of the exercise's form), or everyone's when the exercise has none or none were given."""
    if ex.parameters is None or parameters is None:
        return default_params(ex)
    keys = sorted(ex.parameters.default)
    if not isinstance(parameters, dict) or sorted(parameters) != keys:
        raise InvalidInputError(f"check({ex.key!r}, ..., parameters) takes the notebook's {ex.parameters.name} "
                                f"(a table with {', '.join(keys)}), got {type(parameters).__name__}: pass "
                                f"{ex.parameters.name} as it is.")
    try:
        return json.loads(json.dumps({k: plain(v) for k, v in parameters.items()}))
    except TypeError as err:
        raise InvalidInputError(f"{ex.parameters.name} holds something that is not numbers ({err}): run its cell "
                                "again as it was written.") from None


def check(key: str, function, parameters=None, *, hidden: bool = False) -> Report:
    """Run exercise ``key``'s visible cases against ``function`` and return the Report (it prints
    itself in a notebook). Hidden cases run only in the instructor's grader; the note names
    their categories. ``parameters``: the notebook's own numbers for an exercise that gives each
    student theirs (its parameters cell, e.g. ``SERVO``).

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
    report = run_cases(ex, _local_call(function, ex), np.random.default_rng(), hidden=False,
                       params=_given_params(ex, parameters))
    categories = hidden_categories(ex)
    if categories:
        report.note = (f"visible cases only: the grader also runs hidden cases, drawn afresh each time, in "
                       f"{len(categories)} categor{'ies' if len(categories) != 1 else 'y'}: {'; '.join(categories)}")
    return report
