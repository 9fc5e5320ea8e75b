"""Assignments: what is graded, decided by the instructor, never by the notebook.

An assignment names its exercises with their points and, optionally, weights per case. The
package ships one per exercise set (``E1`` ... ``E6``); an instructor can write their own as a
small TOML or JSON file::

    name = "ps1"
    title = "Problem set 1"
    [[exercise]]
    key = "cubic"
    points = 4
    weights = { "random moves" = 5 }
    [[exercise]]
    key = "t1-max"

Weights are for hidden cases only: the visible cases (the ones ``check()`` runs in the student's
notebook) are practice, and the grade comes from the hidden ones.

``on_forbidden = "zero"`` scores 0 an answer that uses a morolab function its exercise asks
students to write (the default, ``"flag"``, keeps its score and flags it for the instructor).

A notebook's metadata may name its assignment (``{"morolab": {"assignment": "E1"}}``); that is
all it can say. Without it the grader goes by the folder (nbgrader's layout), the file name, or
the functions the notebook defines, and says so.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import InvalidInputError
from .exercises import EXERCISES

__all__ = ["Assignment", "ASSIGNMENTS", "load_assignment"]


@dataclass(frozen=True)
class Item:
    key: str
    points: float
    weights: tuple[tuple[str, float], ...] = ()

    @property
    def exercise(self):
        return EXERCISES[self.key]


@dataclass(frozen=True)
class Assignment:
    """What one assignment grades: ``items`` (exercise key, points, case weights)."""

    name: str
    title: str
    items: tuple[Item, ...]
    #: what an answer that uses a forbidden morolab function gets: "flag" (its score, and a flag
    #: for the instructor) or "zero" (0 for that exercise, and the flag)
    on_forbidden: str = "flag"

    @property
    def keys(self) -> list[str]:
        return [i.key for i in self.items]

    @property
    def possible(self) -> float:
        """Points graded automatically (manual exercises are added by the instructor)."""
        return sum(i.points for i in self.items if i.exercise.kind != "manual")

    @property
    def manual(self) -> float:
        return sum(i.points for i in self.items if i.exercise.kind == "manual")

    @staticmethod
    def of(name: str, title: str, *keys: str) -> "Assignment":
        return Assignment(name, title, tuple(Item(k, EXERCISES[k].points) for k in keys))

    @staticmethod
    def from_dict(data: dict, source: str = "the assignment") -> "Assignment":
        if not isinstance(data, dict):
            raise InvalidInputError(f"{source} must be a table with name and [[exercise]] entries.")
        name = data.get("name")
        if not isinstance(name, str) or not name.strip():
            raise InvalidInputError(f"{source} needs a name (name = \"ps1\").")
        entries = data.get("exercise", data.get("exercises"))
        if not isinstance(entries, list) or not entries:
            raise InvalidInputError(f"{source} lists no exercises: add [[exercise]] tables with a key.")
        items, seen = [], set()
        for i, entry in enumerate(entries):
            entry = {"key": entry} if isinstance(entry, str) else entry
            key = entry.get("key") if isinstance(entry, dict) else None
            if key not in EXERCISES:
                raise InvalidInputError(f"{source}: exercise {i + 1} has key {key!r}; "
                                        f"the exercises are {', '.join(EXERCISES)}.")
            if key in seen:
                raise InvalidInputError(f"{source} lists exercise {key!r} twice: list each once and set its points.")
            seen.add(key)
            points = entry.get("points", EXERCISES[key].points)
            if isinstance(points, bool) or not isinstance(points, (int, float)) or not 0 <= points <= 1000:
                raise InvalidInputError(f"{source}: {key}'s points must be a number from 0 to 1000, got {points!r}.")
            weights = _weights(entry.get("weights", {}) or {}, key, source)
            items.append(Item(key, float(points), tuple((k, float(v)) for k, v in weights.items())))
        on_forbidden = data.get("on_forbidden", "flag")
        if on_forbidden not in ("flag", "zero"):
            raise InvalidInputError(f"{source}: on_forbidden must be \"flag\" or \"zero\", got {on_forbidden!r}.")
        return Assignment(name.strip(), str(data.get("title", name)).strip(), tuple(items), on_forbidden)


def _weights(weights: dict, key: str, source: str) -> dict:
    """An assignment's weights for exercise ``key``'s cases, checked: hidden cases only (visible
    ones are practice and carry no weight in the grade), numbers >= 0, not all of them 0."""
    cases = {c.name: c for c in EXERCISES[key].cases}
    hidden = sorted(name for name, c in cases.items() if c.hidden)
    for case, w in weights.items():
        if case not in cases:
            raise InvalidInputError(f"{source}: {key} has no case {case!r}; its cases are: {'; '.join(sorted(cases))}.")
        if not cases[case].hidden:
            raise InvalidInputError(f"{source}: {key}'s case {case!r} is a visible case: visible cases are practice "
                                    f"and count nothing in the grade; weigh its hidden cases ({'; '.join(hidden)}).")
        if isinstance(w, bool) or not isinstance(w, (int, float)) or w < 0:
            raise InvalidInputError(f"{source}: the weight of {key}'s case {case!r} must be a number >= 0, got {w!r}.")
    if hidden and all(weights.get(name, cases[name].weight) == 0 for name in hidden):
        raise InvalidInputError(f"{source}: every hidden case of {key} weighs 0, so nothing of it would be graded: the "
                                "grade comes from hidden cases only; give one a weight above 0.")
    return weights


ASSIGNMENTS: dict[str, Assignment] = {
    a.name: a
    for a in (
        Assignment.of("E1", "Exercise set 1: cubic profiles and the travel time", "cubic", "t1-max"),
        Assignment.of("E2", "Exercise set 2: PWM, via points and lines", "pwm", "via", "line"),
        Assignment.of("E3", "Exercise set 3: the quintic with sympy", "quintic"),
        Assignment.of("E4", "Exercise set 4: RRR SCARA inverse kinematics", "scara-ik"),
        Assignment.of("E5", "Exercise set 5: the stepping line on a Backend", "stepping"),
        Assignment.of("E6", "Exercise set 6: the simulator's overshoot", "overshoot"),
    )
}


def load_assignment(spec: str | Path) -> Assignment:
    """An assignment by name (``"E1"``) or from a ``.toml`` / ``.json`` file.

    >>> load_assignment("E1").keys
    ['cubic', 't1-max']
    """
    if str(spec) in ASSIGNMENTS:
        return ASSIGNMENTS[str(spec)]
    path = Path(spec)
    if not path.is_file():
        raise InvalidInputError(
            f"no assignment {str(spec)!r}: give one of {', '.join(ASSIGNMENTS)} or a .toml/.json file that exists."
        )
    text = path.read_text(encoding="utf-8")
    try:
        if path.suffix == ".toml":
            try:
                import tomllib
            except ImportError:  # Python 3.10
                raise InvalidInputError(f"{path}: TOML needs Python 3.11; write the assignment as JSON "
                                        "instead.") from None
            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (ValueError, TypeError) as err:
        raise InvalidInputError(f"cannot read the assignment {path}: {err}") from None
    return Assignment.from_dict(data, str(path))
