"""Checked questions in the lessons: the student writes an answer in a cell and the check says at
once whether it is right, and if not, why not; after two wrong tries it adds a hint.

A lesson's question cell ships with the stub ``...`` (Python's "nothing here yet"), and the check
says so::

    answer = ...          # the largest t1 in s
    ml.question("L4.1", answer)

Answers are numbers: an int or a float, or a list of them where the question asks for one per
joint. Anything else (a string, a bool, NaN, a list of the wrong length) is not marked wrong: the
check says what it got and what it wants, and the try does not count. The expected values are
computed from the package itself (``question_bank``), never typed in, so the check and the lesson
cannot disagree. Tries are counted per question while the kernel runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InvalidInputError

__all__ = ["Question", "Mistake", "Verdict", "question", "answer_numbers", "check_quotes", "register", "QUESTIONS",
           "tries", "reset_tries"]

NOT_ANSWERED = "not yet answered"
RIGHT = "right"
WRONG = "wrong"
UNREADABLE = "not a number"
#: Wrong tries after which the check adds the question's hint.
HINT_AFTER = 2
#: An answer that is the right value rounded to the digits the student typed is right if it is
#: also within this share of it (27.6 for 27.59, 0.65 for 0.6524; not 28 for 27.59).
ROUNDED_REL = 0.005


@dataclass(frozen=True)
class Mistake:
    """A wrong answer students are known to give, and what to tell them: ``value`` is a number
    (or a function of the expected value returning one), ``why`` the explanation."""

    value: Callable[[object], object] | float | int | tuple
    why: str


@dataclass(frozen=True)
class Question:
    """One checked question.

    ``key`` is what the student types (``"L4.1"``: lesson 4, question 1); ``ask`` the question in
    one sentence; ``unit`` the answer's unit ("" for a count or a choice); ``expected`` a function
    computing the right answer from the package; ``tol`` the absolute tolerance (``rel`` a
    relative one, the larger counts); ``size`` how many numbers the answer holds (1: a single
    number); ``choices`` names the options of a multiple-choice question, numbered from 1;
    ``mistakes`` the wrong answers students are known to give; ``hint`` what to look at after two
    wrong tries; ``why`` the reasoning, shown once the answer is right: a text, or a function of
    the expected value returning one (so the numbers it quotes are computed, not typed);
    ``parts`` names the numbers of a several-number answer (``("x", "y")``; joints by default).
    """

    key: str
    ask: str
    expected: Callable[[], object]
    unit: str = ""
    tol: float = 0.0
    rel: float = 0.0
    size: int = 1
    choices: tuple[str, ...] = ()
    mistakes: tuple[Mistake, ...] = ()
    hint: str = ""
    why: str | Callable[[object], str] = ""
    parts: tuple[str, ...] = ()

    def value(self):
        """The right answer (computed once, then kept)."""
        cache = _EXPECTED
        if self.key not in cache:
            cache[self.key] = answer_numbers(self.expected(), self.size, what=f"{self.key}'s expected value")
        return cache[self.key]

    def reasoning(self) -> str:
        """The ``why`` text, its numbers filled in from the expected value."""
        if callable(self.why):
            want = self.value()
            return self.why(want if len(want) > 1 else want[0])
        return self.why

    def close(self, got, want) -> bool:
        return all(abs(g - w) <= max(self.tol, self.rel * abs(w)) + 1e-12 for g, w in zip(got, want))


@dataclass
class Verdict:
    """What a check says: ``status`` one of "not yet answered", "right", "wrong" or "not a
    number", and ``message`` the sentences a student reads. Shows as its text in a notebook."""

    key: str
    status: str
    message: str
    tries: int = 0
    details: list[str] = field(default_factory=list)

    @property
    def right(self) -> bool:
        return self.status == RIGHT

    def __str__(self) -> str:
        status = f"{self.status} (try {self.tries})" if self.status == WRONG else self.status
        return "\n".join([f"{self.key}: {status}. {self.message}".rstrip(), *self.details])

    def __repr__(self) -> str:
        return f"Verdict({self.key!r}, {self.status!r})"

    def _repr_pretty_(self, p, cycle):  # IPython shows the sentences, not the dataclass
        p.text(str(self))


#: Every question a lesson asks, by key (filled by question_bank).
QUESTIONS: dict[str, Question] = {}
_EXPECTED: dict[str, tuple] = {}
_TRIES: dict[str, int] = {}


def register(*questions: Question) -> None:
    """Add questions to :data:`QUESTIONS`; a key used twice is a mistake in the bank."""
    for q in questions:
        if q.key in QUESTIONS:
            raise InvalidInputError(f"question {q.key!r} is defined twice")
        QUESTIONS[q.key] = q


def tries(key: str) -> int:
    """How many wrong tries question ``key`` has had in this kernel."""
    return _TRIES.get(key, 0)


def reset_tries() -> None:
    """Forget every question's wrong tries (a fresh start, as after a kernel restart)."""
    _TRIES.clear()


def _numbers(value, depth: int = 0) -> list[float]:
    """Every number in ``value``, flattened, or TypeError naming what is not a number."""
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"True and False are not numbers here (got {value!r})")
    if isinstance(value, (str, bytes)):
        raise TypeError(f"that is text ({value!r}), not a number: write the number without quotes")
    if isinstance(value, (complex, np.complexfloating)):
        raise TypeError(f"{value!r} is a complex number")
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise TypeError(f"expected numbers, got an array of {value.dtype}")
        return value.astype(float).ravel().tolist()
    if isinstance(value, (list, tuple)):
        if depth >= 2:
            raise TypeError("the answer is nested too deeply: give a number, or a list of numbers")
        return [x for item in value for x in _numbers(item, depth + 1)]
    if hasattr(value, "__float__"):  # int, float, numpy and sympy numbers
        try:
            return [float(value)]
        except (TypeError, ValueError) as err:  # a sympy symbol, for example
            raise TypeError(f"{value!r} cannot be turned into a number ({err})") from None
    raise TypeError(f"expected a number, got {type(value).__name__} {str(value)[:40]!r}")


def answer_numbers(value, size: int = 1, *, what: str = "the answer") -> tuple[float, ...]:
    """``value`` as a tuple of ``size`` finite floats, or InvalidInputError saying what is wrong.

    >>> answer_numbers(0.5), answer_numbers([1, 2, 3], 3)
    ((0.5,), (1.0, 2.0, 3.0))
    >>> answer_numbers("0.5")
    Traceback (most recent call last):
      ...
    morolab.errors.InvalidInputError: the answer: that is text ('0.5'), not a number: write the number without quotes
    """
    try:
        numbers = _numbers(value)
    except TypeError as err:
        raise InvalidInputError(f"{what}: {err}" if what else _sentence(str(err))) from None
    if len(numbers) != size:
        want = "one number" if size == 1 else f"{size} numbers (one per joint, in a list)"
        raise InvalidInputError(_sentence(f"{what}: expected {want}, got {len(numbers)}" if what else
                                          f"expected {want}, got {len(numbers)}"))
    bad = [x for x in numbers if not math.isfinite(x)]
    if bad:
        text = f"the answer must be finite numbers, got {bad[0]}"
        raise InvalidInputError(f"{what}: {text}" if what else _sentence(text))
    return tuple(numbers)


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


def _show(numbers, unit: str) -> str:
    text = ", ".join(f"{x:.4g}" for x in numbers)
    text = f"[{text}]" if len(numbers) > 1 else text
    return f"{text}{unit}" if unit == "°" else f"{text} {unit}".rstrip()


def _known_mistake(q: Question, got, want) -> str:
    for m in q.mistakes:
        value = m.value(want if len(want) > 1 else want[0]) if callable(m.value) else m.value
        if q.close(got, answer_numbers(value, q.size, what=f"{q.key}'s known mistake")):
            return m.why
    return ""


def _typed_decimals(answer) -> list[int]:
    """The decimals of each number as the student wrote it (Python's shortest repr of a float)."""
    values = answer if isinstance(answer, (list, tuple)) else [answer]
    out = []
    for v in values:
        text = repr(float(v)) if isinstance(v, (int, float, np.integer, np.floating)) else ""
        out.append(len(text.split(".")[1].rstrip("0")) if "." in text and "e" not in text else -1)
    return out


def _rounded(got, answer, want) -> bool:
    """Each number is the right value rounded to the decimals typed, and close to it."""
    decimals = _typed_decimals(answer)
    if len(decimals) != len(want) or min(decimals) < 0:
        return False
    return all(round(w, d) == round(g, d) and abs(g - w) <= ROUNDED_REL * abs(w)
               for g, w, d in zip(got, want, decimals))


def _wrong_why(q: Question, got, want) -> str:
    """Why an answer is wrong: a known mistake's explanation, else which way it is off."""
    known = _known_mistake(q, got, want)
    if known:
        return known
    if q.choices:
        n = int(got[0])
        return f"option {n} ({q.choices[n - 1]}) is not it."
    if len(want) > 1:
        names = q.parts or tuple(f"joint {j + 1}" for j in range(len(want)))
        off = [names[j] for j, (g, w) in enumerate(zip(got, want)) if not q.close([g], [w])]
        return f"{', '.join(off)} {'is' if len(off) == 1 else 'are'} off."
    g, w = got[0], want[0]
    if w != 0 and g != 0 and math.copysign(1, g) != math.copysign(1, w):
        return "the sign is wrong."
    if w != 0 and abs(abs(g / w) - 1000) < 1 or w != 0 and abs(abs(w / g) - 1000) < 1:
        return f"off by a factor of 1000: check the unit ({q.unit or 'no unit'})."
    return "too large." if g > w else "too small."


def question(key: str, answer=...) -> Verdict:
    """Check ``answer`` to the lesson question ``key`` and say whether it is right, and why not.

    >>> reset_tries()
    >>> print(question("L0.1"))
    L0.1: not yet answered. Replace the ... with your answer (in s), then run the cell again.
    >>> question("L0.1", 0.6524).status
    'right'
    """
    from . import question_bank  # noqa: F401  (fills QUESTIONS)

    q = QUESTIONS.get(key) if isinstance(key, str) else None
    if q is None:
        known = ", ".join(sorted(QUESTIONS))
        raise InvalidInputError(f"there is no question {key!r}: the lessons' questions are {known}.")
    unit = f" (in {q.unit})" if q.unit else ""
    if answer is ... or answer is None:
        return Verdict(key, NOT_ANSWERED, f"Replace the ... with your answer{unit}, then run the cell again.")
    try:
        got = answer_numbers(answer, q.size, what="")
    except InvalidInputError as err:
        return Verdict(key, UNREADABLE, f"{err}. This try does not count.")
    if q.choices and (got[0] != int(got[0]) or not 1 <= got[0] <= len(q.choices)):
        options = "; ".join(f"{i + 1}: {c}" for i, c in enumerate(q.choices))
        return Verdict(key, UNREADABLE, f"Answer with the number of one option ({options}). This try does not count.")
    want = q.value()
    if q.close(got, want):
        return Verdict(key, RIGHT, q.reasoning(), tries(key))
    if not q.choices and _rounded(got, answer, want):
        exact = f"More precisely {_show(want, q.unit)}. "
        return Verdict(key, RIGHT, f"To the digits you gave. {exact}{q.reasoning()}", tries(key))
    _TRIES[key] = tries(key) + 1
    details = []
    if tries(key) >= HINT_AFTER and q.hint:
        details.append(f"Hint: {q.hint}")
    why = _wrong_why(q, got, want)
    said = "" if q.choices else f"{_show(got, q.unit)}: "
    return Verdict(key, WRONG, _sentence(said + why), tries(key), details)


def check_quotes(quotes: dict) -> None:
    """A lesson's own check that the numbers its text quotes agree with its computation:
    ``quotes`` maps each number as the text prints it (``"0.652"``) to the value computed in the
    notebook; each must round to the printed digits. Raises AssertionError naming every one that
    does not; prints how many agree.

    >>> check_quotes({"0.652": 0.65241, "37.5": 37.5})
    The lesson's own check: the 2 numbers its text quotes agree with the computation.
    >>> check_quotes({"0.650": 0.65241})
    Traceback (most recent call last):
      ...
    AssertionError: the text says 0.650, the computation gives 0.65241
    """
    wrong = []
    for text, value in quotes.items():
        (number,) = answer_numbers(value, 1, what=f"the value quoted as {text}")
        digits = len(text.split(".")[1]) if "." in text else 0
        if abs(number - float(text)) > 0.5 * 10.0**-digits + 1e-9:
            wrong.append(f"the text says {text}, the computation gives {number:.6g}")
    if wrong:
        raise AssertionError("; ".join(wrong))
    print(f"The lesson's own check: the {len(quotes)} numbers its text quotes agree with the computation.")
