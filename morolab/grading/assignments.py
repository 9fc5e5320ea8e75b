"""Assignments: what is graded, decided by the instructor, never by the notebook.

An assignment names its exercises with their points and, optionally, weights per case, weights
per criterion (for an exercise judged on several, such as E5's stepping line), a rubric for an
exercise graded by hand, and whether each student gets numbers of their own. The package ships
one per exercise set (``E1`` ... ``E12``); an instructor can write their own as a small TOML or
JSON file::

    name = "ps1"
    title = "Problem set 1"
    variants = true                  # each student's own servo, move or line, from their id
    [[exercise]]
    key = "cubic"
    points = 4
    weights = { "random moves" = 5 }
    [[exercise]]
    key = "stepping"
    criteria = { "final error" = 2, "line deviation" = 1, "stops" = 1 }
    [[exercise]]
    key = "overshoot"
    rubric = [{ points = 2, for = "the lags" }, { points = 1, for = "a remedy" }]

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
from .sets_profiles import FLOOR_RUBRIC

__all__ = ["Assignment", "ASSIGNMENTS", "load_assignment"]


@dataclass(frozen=True)
class Item:
    """One exercise of an assignment: its points, weights per case, weights per criterion (an
    exercise judged on several), and for an exercise graded by hand its rubric: (points, what
    earns them) lines."""

    key: str
    points: float
    weights: tuple[tuple[str, float], ...] = ()
    criteria: tuple[tuple[str, float], ...] = ()
    rubric: tuple[tuple[float, str], ...] = ()

    @property
    def exercise(self):
        return EXERCISES[self.key]

    @property
    def criteria_weights(self) -> dict[str, float]:
        """Each criterion's weight: the assignment's where it gives one, else the exercise's."""
        chosen = dict(self.exercise.criteria)
        chosen.update(self.criteria)
        return chosen


@dataclass(frozen=True)
class Assignment:
    """What one assignment grades: ``items`` (exercise key, points, case weights)."""

    name: str
    title: str
    items: tuple[Item, ...]
    #: what an answer that uses a forbidden morolab function gets: "flag" (its score, and a flag
    #: for the instructor) or "zero" (0 for that exercise, and the flag)
    on_forbidden: str = "flag"
    #: whether each student gets parameters of their own (drawn from their id), where an
    #: exercise has parameters; otherwise everyone gets the exercise's default ones
    variants: bool = False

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
    def of(name: str, title: str, *keys: str, **stated) -> "Assignment":
        """An assignment of exercises ``keys`` at their own points; ``stated`` maps a key to the
        criteria weights or the rubric the assignment states for it."""
        items = []
        for k in keys:
            extra = stated.get(k.replace("-", "_"), {})
            items.append(Item(k, EXERCISES[k].points, criteria=tuple(extra.get("criteria", ())),
                              rubric=tuple(extra.get("rubric", ()))))
        return Assignment(name, title, tuple(items))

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
            item = _item(entry, i, source)
            if item.key in seen:
                raise InvalidInputError(f"{source} lists exercise {item.key!r} twice: list each once and set its "
                                        "points.")
            seen.add(item.key)
            items.append(item)
        on_forbidden = data.get("on_forbidden", "flag")
        if on_forbidden not in ("flag", "zero"):
            raise InvalidInputError(f"{source}: on_forbidden must be \"flag\" or \"zero\", got {on_forbidden!r}.")
        variants = data.get("variants", False)
        if not isinstance(variants, bool):
            raise InvalidInputError(f"{source}: variants must be true or false, got {variants!r}.")
        return Assignment(name.strip(), str(data.get("title", name)).strip(), tuple(items), on_forbidden, variants)


def _number(value, low: float, high: float) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and low <= value <= high


def _weights(table, names, what: str, where: str) -> tuple[tuple[str, float], ...]:
    """A table of weights by name (cases or criteria), each name known and each weight >= 0."""
    if not isinstance(table, dict):
        raise InvalidInputError(f"{where}: {what} weights must be a table of name = weight, got {table!r}.")
    for name, w in table.items():
        if name not in names:
            raise InvalidInputError(f"{where} has no {what} {name!r}; its {what}s are: {'; '.join(sorted(names))}.")
        if not _number(w, 0, float("inf")):
            raise InvalidInputError(f"{where}: the weight of {what} {name!r} must be a number >= 0, got {w!r}.")
    return tuple((k, float(v)) for k, v in table.items())


def _case_weights(table, ex, where: str) -> tuple[tuple[str, float], ...]:
    """An exercise's weights per case, checked: hidden cases only (the visible ones are practice
    and carry no weight in the grade), and not all of them 0."""
    hidden = sorted(c.name for c in ex.cases if c.hidden)
    weights = _weights(table, {c.name for c in ex.cases}, "case", where)
    for name, _ in weights:
        if name not in hidden:
            raise InvalidInputError(f"{where}'s case {name!r} is a visible case: visible cases are practice and count "
                                    f"nothing in the grade; weigh its hidden cases ({'; '.join(hidden)}).")
    given = {c.name: c.weight for c in ex.cases} | dict(weights)
    if hidden and all(given[name] == 0 for name in hidden):
        raise InvalidInputError(f"{where}: every hidden case weighs 0, so nothing of it would be graded: the grade "
                                "comes from hidden cases only; give one a weight above 0.")
    return weights


def _rubric(lines, points: float, where: str) -> tuple[tuple[float, str], ...]:
    """A manual exercise's rubric: a list of {points, for} lines whose points add up to the
    exercise's."""
    if not isinstance(lines, list) or not lines:
        raise InvalidInputError(f"{where}: a rubric is a list of {{ points = 1, for = \"what earns it\" }} lines.")
    out = []
    for n, line in enumerate(lines, start=1):
        said = str(line.get("for", "")).strip() if isinstance(line, dict) else ""
        if not said or not _number(line.get("points"), 0, 1000):
            raise InvalidInputError(f"{where}: rubric line {n} needs points (a number) and for (what earns them), "
                                    f"got {line!r}.")
        out.append((float(line["points"]), str(line["for"]).strip()))
    if abs(sum(p for p, _ in out) - points) > 1e-9:
        raise InvalidInputError(f"{where}: the rubric's points add up to {sum(p for p, _ in out):g}, but the exercise "
                                f"is worth {points:g}: make them agree.")
    return tuple(out)


def _item(entry, i: int, source: str) -> Item:
    """One [[exercise]] entry, checked."""
    entry = {"key": entry} if isinstance(entry, str) else entry
    key = entry.get("key") if isinstance(entry, dict) else None
    if key not in EXERCISES:
        raise InvalidInputError(f"{source}: exercise {i + 1} has key {key!r}; the exercises are "
                                f"{', '.join(EXERCISES)}.")
    ex, where = EXERCISES[key], f"{source}: {key}"
    points = entry.get("points", ex.points)
    if not _number(points, 0, 1000):
        raise InvalidInputError(f"{where}'s points must be a number from 0 to 1000, got {points!r}.")
    weights = _case_weights(entry.get("weights", {}) or {}, ex, where)
    criteria = ()
    if "criteria" in entry:
        if not ex.criteria:
            raise InvalidInputError(f"{where} is not judged on criteria: leave criteria out.")
        criteria = _weights(entry["criteria"], dict(ex.criteria), "criterion", where)
        if not sum(w for _, w in {**dict(ex.criteria), **dict(criteria)}.items()) > 0:
            raise InvalidInputError(f"{where}: at least one criterion needs a weight above 0.")
    rubric = ()
    if "rubric" in entry:
        if ex.kind != "manual":
            raise InvalidInputError(f"{where} is graded by its cases, not by hand: a rubric is for a manual exercise.")
        rubric = _rubric(entry["rubric"], float(points), where)
    return Item(key, float(points), weights, criteria, rubric)


#: E6's rubric: what earns each of its 3 points.
OVERSHOOT_RUBRIC = (
    (1.0, "when the plan ends every joint is behind it: the model's speed follows each PWM through lags (driver, "
          "rotor) and an acceleration limit, and at PWM 8 a motor turns at its own speed"),
    (1.0, "after PWM 0 each joint coasts on, further the faster it moved (v^2 / 2 / 1500 deg/s^2): joint 1's coast "
          "outruns its lag, joints 2 and 3 stay short"),
    (1.0, "a remedy that follows from both: close the loop on the readout, or end slower or stop early (or late) by "
          "the expected coast (or lag)"),
)

ASSIGNMENTS: dict[str, Assignment] = {
    a.name: a
    for a in (
        Assignment.of("E1", "Exercise set 1: cubic profiles and the travel time", "cubic", "cubic-peak", "t1-max"),
        Assignment.of("E2", "Exercise set 2: PWM, via points and lines", "pwm", "via", "line"),
        Assignment.of("E3", "Exercise set 3: the quintic with sympy", "quintic", "quintic-acceleration"),
        Assignment.of("E4", "Exercise set 4: RRR SCARA inverse kinematics", "scara-ik"),
        Assignment.of("E5", "Exercise set 5: the stepping line on a Backend", "stepping",
                      stepping={"criteria": (("final error", 2.0), ("line deviation", 1.0), ("stops", 1.0))}),
        Assignment.of("E6", "Exercise set 6: the simulator's overshoot", "overshoot",
                      overshoot={"rubric": OVERSHOOT_RUBRIC}),
        Assignment.of("E7", "Exercise set 7: a travel time for a speed limit", "peak-speed", "t1-for-peak"),
        Assignment.of("E8", "Exercise set 8: reading a schedule", "read-schedule",
                      read_schedule={"criteria": (("profile", 1.0), ("boundary speed", 1.0), ("k", 1.0))}),
        Assignment.of("E9", "Exercise set 9: a servo for synchronised lines", "sync-v-min"),
        Assignment.of("E10", "Exercise set 10: the slots and the sampling instant", "slot-velocities",
                      "choose-slots"),
        Assignment.of("E11", "Exercise set 11: fitting eq 17, and where it fails", "fit-line", "trusted-from"),
        Assignment.of("E12", "Exercise set 12: the trapezoid under the floor, against the cubic", "trapezoid-velocity",
                      "floor-distance", "trapezoid-vs-cubic", trapezoid_vs_cubic={"rubric": FLOOR_RUBRIC}),
    )
}


def load_assignment(spec: str | Path) -> Assignment:
    """An assignment by name (``"E1"``) or from a ``.toml`` / ``.json`` file.

    >>> load_assignment("E1").keys
    ['cubic', 'cubic-peak', 't1-max']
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
