"""What an exercise is made of: its cases, the strict reading of an answer, the judges that compare
it, and the parameters a student may draw as their own variant.

A case asks for the student's function through ``call`` (in the student's own notebook, the
function itself; under the instructor's grader, a request to the sandbox that returns plain
numbers) and compares the answer, in the caller's process, with the package's one implementation
of the same math, taken from ``morolab``'s public names. Visible cases have fixed inputs and say
what they expected; hidden cases draw their inputs from the grading run's random generator (a new
seed every run unless the instructor sets one) and are never shown: a student is told only the
name of a hidden case, its category ("joints moving backwards count by their distance"). Every
rule a prompt states (:class:`Rule`: its name and the prompt's words) has a visible case and a
hidden category (each case names its ``rule``), so a student can find out in their own notebook
that an answer breaks it, and the grade counts it.

A hidden category is no lottery and no gift: its cases are drawn together, again until each of its
``needs`` holds for one of them (at least one case that needs the category's rule, at least one
where an answer that always says the rule's special value is wrong) and until they do not all
expect the same answer, so a constant, an input echoed back or an answer without that one rule
fails it at every seed.

Failing closed: the answer is read strictly (:func:`answer`: numbers only, in the asked shape),
and any failure to obtain, read or compare it fails the case. Only the grader's own failure (its
inputs or its reference cannot be computed, :class:`ReferenceFailed`) leaves a case uncounted.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np

from .runner import BACKEND

__all__ = ["Case", "Rule", "Exercise", "Parameters", "CallFailed", "ReferenceFailed", "BACKEND", "answer", "on_grader",
           "fixed", "drawn", "own", "close", "whole", "needs_params"]


class CallFailed(Exception):
    """The student's function raised, ran too long, or returned something that is not numbers;
    the message says which, for the student."""


class ReferenceFailed(Exception):
    """The grader could not draw a case's inputs or compute its own expected answer: its failure,
    not the student's. The case is not counted and the instructor is told."""


def on_grader(fn, *args):
    """``fn(*args)`` on the grader's account: any error is a :class:`ReferenceFailed`."""
    try:
        return fn(*args)
    except Exception as err:
        raise ReferenceFailed(f"{type(err).__name__}: {err}"[:300]) from None


@dataclass(frozen=True)
class Case:
    """One test case. ``run(call, rng, params)`` raises AssertionError with a message when it
    fails; ``rng`` is the grading run's generator (hidden cases draw their inputs from it),
    ``params`` the student's parameters (see :class:`Parameters`; None for an exercise without).
    In an exercise with ``criteria`` it returns ``{criterion: ""}`` for each criterion met and
    the reason for each one missed. A hidden case's ``name`` is its category: all a student is
    told of it. ``rule`` names the rule of the exercise's prompt the case checks (a
    :class:`Rule`'s name)."""

    name: str
    run: Callable
    hidden: bool = False
    weight: float = 1.0
    rule: str = ""


@dataclass(frozen=True)
class Rule:
    """A rule an exercise's prompt states: ``name``, which its cases give as their ``rule``, and
    ``said``, the prompt's own words for it (a line of the prompt's list of rules, or of its text),
    so a test can find each rule in the prompt, its visible case and its hidden category."""

    name: str
    said: str


@dataclass(frozen=True)
class Parameters:
    """The numbers an exercise gives each student as their own (their servo, their move, their
    line): ``name`` is the notebook's variable holding them, ``default`` everyone's numbers where
    the assignment draws no variants, ``draw(rng)`` a student's own (plain numbers and lists of
    them), ``about`` what they are, in a few words."""

    name: str
    default: dict
    draw: Callable
    about: str


@dataclass(frozen=True)
class Exercise:
    """An exercise: the function students define (by name), its default points, its cases, the
    morolab names its answer may not use, the rooms the sandbox's package build withholds whole
    (modules or packages by dotted path, ``"profiles"``, ``"planner.timing"``: every room that
    computes what the exercise asks for), and ``kind``: ``"function"`` (graded by its cases) or
    ``"manual"`` (an answer in words, graded by hand).
    ``criteria`` (name, default weight) are scored one by one in every case (partial credit);
    ``parameters`` the numbers each student may get as their own; ``rules`` the rules its prompt
    states, each with a visible case and a hidden category."""

    key: str
    title: str
    function: str
    points: float
    cases: tuple[Case, ...] = ()
    timeout: float = 2.0
    forbidden: tuple[str, ...] = ()
    kind: str = "function"
    withheld: tuple[str, ...] = ()
    criteria: tuple[tuple[str, float], ...] = ()
    parameters: Parameters | None = None
    rules: tuple[Rule, ...] = ()


def _shape_words(shape: tuple) -> str:
    if not shape:
        return "a number"
    if len(shape) == 1:
        return f"a list of {shape[0]} numbers"
    return f"{shape[0]} lists of " + " ".join(f"{n}" for n in shape[1:]) + " numbers"


def kind_of(x) -> str:
    """What a piece of the answer is, in words, without quoting it."""
    if type(x) is list:
        return f"a list of {len(x)} items"
    names = {bool: "a bool", str: "text", type(None): "nothing (None)", dict: "a table", int: "a whole number",
             float: "a number"}
    return names.get(type(x), type(x).__name__)


def is_number(x) -> bool:
    """An int within float range or a finite float (and nothing else: no bools)."""
    if type(x) is int:
        return -sys.float_info.max <= x <= sys.float_info.max
    return type(x) is float and math.isfinite(x)


def answer(got, shape: tuple, what: str) -> np.ndarray:
    """The student's answer (plain data off the channel) as a float array of ``shape``, or an
    AssertionError saying what was wrong: numbers only (ints within float range, finite floats;
    no bools, no text), nested exactly as ``shape`` asks. Walks level by level, never deeper
    than ``shape``, so no value of any nesting or size can make the reading itself fail.

    >>> answer([1, 2.5], (2,), "f(1)")
    array([1. , 2.5])
    >>> answer(["1.5", 2], (2,), "f(1)")
    Traceback (most recent call last):
      ...
    AssertionError: f(1): expected finite numbers, got text
    """
    level = [got]
    for size in shape:
        deeper = []
        for item in level:
            if type(item) is not list or len(item) != size:
                raise AssertionError(f"{what}: expected {_shape_words(tuple(shape))}, got {kind_of(item)}")
            deeper.extend(item)
        level = deeper
    for x in level:
        if type(x) is list:
            where = " where a number belongs" if shape else ""
            raise AssertionError(f"{what}: expected {_shape_words(tuple(shape))}, got {kind_of(x)}{where}")
        if not is_number(x):
            raise AssertionError(f"{what}: expected finite numbers, got {kind_of(x)}")
    return np.array(level, dtype=float).reshape(shape)


def close(tol: float = 1e-6):
    """A judge: the answer equals the expected array within ``tol`` (relative and absolute)."""

    def judge(got, expected: np.ndarray, what: str) -> None:
        arr = answer(got, expected.shape, what)
        if not np.allclose(arr, expected, rtol=tol, atol=tol):
            raise AssertionError(f"{what}: expected {np.round(expected, 4).tolist()}, got {np.round(arr, 4).tolist()}")

    return judge


def whole(got, expected: np.ndarray, what: str) -> None:
    """A judge for a PWM: a whole number, as the servo takes one (an int, or a float with nothing
    after the point such as 26.0, as E5's ``send`` takes them too), equal to the expected one."""
    if type(got) is float and is_number(got) and got.is_integer():
        got = int(got)
    if type(got) is not int:
        finite = type(got) is float and is_number(got)
        said = (f"{got:.4g}, which is not whole: round it" if finite else
                "a number that is not finite" if type(got) is float else kind_of(got))
        raise AssertionError(f"{what} must return a whole number (the servo takes one: 26 or 26.0), got {said}")
    if not is_number(got) or got != int(expected):
        shown = got if abs(got) < 10**6 else "a huge number"
        raise AssertionError(f"{what}: expected {int(expected)}, got {shown}")


def needs_params(reference: Callable) -> Callable:
    """Mark a reference, a draw or a need that takes the student's parameters as its first argument."""
    reference.needs_params = True
    return reference


def _expected(reference, args, params) -> np.ndarray:
    if getattr(reference, "needs_params", False):
        return on_grader(lambda: np.asarray(reference(params, *args), dtype=float))
    return on_grader(lambda: np.asarray(reference(*args), dtype=float))


def _shown(function: str, args) -> str:
    return f"{function}({', '.join(repr(a) for a in args)})"


def fixed(function: str, args_list, reference, *, tol=1e-6, judge=None):
    """A visible case: the function at each argument tuple against the reference."""
    judge = judge or close(tol)

    def run(call, rng, params):
        for args in args_list:
            judge(call(*args), _expected(reference, args, params), _shown(function, args))

    return run


def own(function: str, args_of, reference, *, tol=1e-6, judge=None):
    """A visible case on the student's own numbers: ``args_of(params)`` gives the argument
    tuples (the notebook shows the student the same numbers)."""
    judge = judge or close(tol)

    def run(call, rng, params):
        for args in on_grader(args_of, params):
            judge(call(*args), _expected(reference, args, params), _shown(function, args))

    return run


#: How many draws a hidden category may take to find a case one of its needs asks for.
TRIES = 500


def drawn_set(one, count: int, needs=(), rng=None, valid=None) -> list:
    """``count`` cases, each ``one(rng)`` (a pair: the arguments and the expected answer, or a
    function of nothing that computes it when it is first wanted), such that each of ``needs`` (a
    test of one case's arguments and expected answer) holds for at least one of them and that they
    do not all expect the same answer: the needed ones drawn first, the rest freely, in the
    generator's order. ``valid``, where given, is a test every case must pass too (tried after a
    case's need, so that a costly test runs only on the cases that meet it). An expected answer is
    computed only where a test asks for it, and where the cases differ is found with as few as it
    takes, so that an answer that fails its first case costs the grader little. Raises ValueError
    where a need is not met in :data:`TRIES` draws (the grader's failure)."""
    ok = valid or (lambda args, expected: True)
    cases = [_first(one, rng, lambda args, expected, need=need: need(args, expected) and ok(args, expected),
                    getattr(getattr(need, "func", need), "__name__", "a need")) for need in needs]
    while len(cases) < count:
        cases.append(_first(one, rng, ok if valid else None, "a valid case"))
    if len(cases) > 1 and all(_same(expected_of(c), expected_of(cases[0])) for c in cases[1:]):
        cases[-1] = _first(one, rng, lambda args, expected: ok(args, expected) and
                           not _same(expected, expected_of(cases[0])), "another answer")
    return [cases[i] for i in rng.permutation(len(cases))]


def expected_of(case):
    """A drawn case's expected answer, computed now where it was left for later (and kept)."""
    expected = case[1]
    if isinstance(expected, _Later):
        return expected()
    return expected


class _Later:
    """An expected answer computed the first time it is wanted."""

    def __init__(self, compute):
        self._compute, self._value, self._done = compute, None, False

    def __call__(self):
        if not self._done:
            self._value, self._done = self._compute(), True
        return self._value


def _first(one, rng, test, name: str):
    """The first case ``one(rng)`` draws that meets ``test`` (None: the first drawn)."""
    for _ in range(TRIES):
        args, expected = case = one(rng)
        if test is None or test(args, expected() if isinstance(expected, _Later) else expected):
            return case
    raise ValueError(f"no case in {TRIES} draws meets {name}")


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-9, atol=1e-9))


def drawn(draw, reference, *, count: int = 20, tol=1e-6, judge=None, needs=()):
    """A hidden case: ``count`` inputs drawn from the run's generator (``draw(rng)``, or
    ``draw(params, rng)`` where it is marked with :func:`needs_params`), as :func:`drawn_set`
    draws them: each of ``needs`` (a test of one case's arguments and expected answer, as arrays
    and lists) met by at least one, and not all expecting the same answer."""
    judge = judge or close(tol)

    def one(rng, params):
        args = draw(params, rng) if getattr(draw, "needs_params", False) else draw(rng)
        return args, _Later(lambda: _expected(reference, args, params))

    def run(call, rng, params):
        mine = [partial(n, params) if getattr(n, "needs_params", False) else n for n in needs]
        for case in on_grader(drawn_set, lambda r: one(r, params), count, mine, rng):
            judge(call(*case[0]), expected_of(case), "a hidden input")

    return run
