"""The exercises' graded checks: small test cases run against the functions students write,
each with its points, a time limit and a message a student understands.

A case compares the student's function with the package's one implementation of the same
math (the reference answer is never a second copy). Cases marked hidden run only when the
instructor grades (``MOROLAB_GRADING`` set), so a function hard-coded to the visible cases
does not pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import motor, planner, profiles

__all__ = ["Case", "Exercise", "EXERCISES"]


@dataclass(frozen=True)
class Case:
    """One test case: ``run(student_function)`` raises AssertionError with a message if it fails."""

    name: str
    run: Callable[[Callable], None]
    hidden: bool = False


@dataclass(frozen=True)
class Exercise:
    """An exercise: the function students define (by name), its points and its cases."""

    key: str
    title: str
    function: str
    points: float
    cases: tuple[Case, ...]
    timeout: float = 2.0


def _close(got, expected, what: str, *, tol: float = 1e-6) -> None:
    try:
        got_arr = np.asarray(got, dtype=float)
    except (TypeError, ValueError):
        raise AssertionError(f"{what}: expected numbers, got {got!r}") from None
    expected = np.asarray(expected, dtype=float)
    if got_arr.shape != expected.shape:
        raise AssertionError(f"{what}: expected shape {expected.shape}, got {got_arr.shape} ({got!r})")
    if not np.allclose(got_arr, expected, rtol=tol, atol=tol):
        raise AssertionError(f"{what}: expected {np.round(expected, 4).tolist()}, got {np.round(got_arr, 4).tolist()}")


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---- 1. cubic coefficients (eq 3-6) -----------------------------------------------------------
def _cubic_case(q0, q1, v0, v1, t1, label):
    def run(f):
        _close(f(q0, q1, v0, v1, t1), profiles.cubic_coefficients(q0, q1, v0, v1, t1), label)

    return run


def _cubic_random(f):
    rng = _rng(11)
    for _ in range(25):
        q0, q1 = rng.uniform(-180, 180, 2)
        v0, v1 = rng.uniform(-60, 60, 2)
        t1 = rng.uniform(0.05, 5)
        _close(f(q0, q1, v0, v1, t1), profiles.cubic_coefficients(q0, q1, v0, v1, t1),
               f"cubic_coefficients({q0:.3f}, {q1:.3f}, {v0:.3f}, {v1:.3f}, {t1:.3f})")


CUBIC = Exercise(
    "cubic", "Cubic coefficients (eq 3-6)", "cubic_coefficients", 3.0,
    (
        Case("the paper's Fig. 5 move: 10°, t1 = 0.3 s, v0 = v1 = 25 °/s",
             _cubic_case(0.0, 10.0, 25.0, 25.0, 0.3, "cubic_coefficients(0, 10, 25, 25, 0.3)")),
        Case("rest to rest: 0 -> 90° in 2 s", _cubic_case(0.0, 90.0, 0.0, 0.0, 2.0, "cubic_coefficients(0, 90, 0, 0, 2)")),
        Case("a move that does not start at 0°", _cubic_case(30.0, -20.0, -25.0, -25.0, 1.5, "cubic_coefficients(30, -20, -25, -25, 1.5)")),
        Case("25 random moves", _cubic_random, hidden=True),
    ),
)


# ---- 2. the longest synchronised travel time (eq 16) ----------------------------------------
def _t1_case(start, goal, v_min, label):
    def run(f):
        _close(f(start, goal, v_min), planner.t1_max(start, goal, servo=motor.Servo("v", v_min, motor.PAPER.forward, motor.PAPER.reverse)), label)

    return run


def _t1_random(f):
    rng = _rng(16)
    for _ in range(25):
        start = rng.uniform(-90, 90, 3)
        goal = start + rng.choice([-1, 1], 3) * rng.uniform(1.5, 80, 3)
        v_min = rng.uniform(20, 30)
        _t1_case(start.tolist(), goal.tolist(), v_min, f"t1_max({np.round(start, 2).tolist()}, {np.round(goal, 2).tolist()}, {v_min:.3f})")(f)


T1 = Exercise(
    "t1-max", "The longest synchronised travel time (eq 16)", "t1_max", 2.0,
    (
        Case("joint 1 across its whole range: 200° at 27.59 °/s", _t1_case([-100.0], [100.0], 27.59, "t1_max([-100], [100], 27.59)")),
        Case("the smallest move, 1°", _t1_case([0.0], [1.0], 27.59, "t1_max([0], [1], 27.59)")),
        Case("three joints: the shortest move sets the time", _t1_case([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 27.59, "t1_max([0, 0, 0], [53, 18, 30], 27.59)")),
        Case("a joint moving backwards counts by its distance", _t1_case([0.0, 0.0], [40.0, -10.0], 27.59, "t1_max([0, 0], [40, -10], 27.59)"), hidden=True),
        Case("a joint that does not move is left out", _t1_case([0.0, 5.0, 0.0], [53.0, 5.0, 30.0], 27.59, "t1_max([0, 5, 0], [53, 5, 30], 27.59)"), hidden=True),
        Case("25 random moves", _t1_random, hidden=True),
    ),
)


# ---- 3. velocity to PWM with the dead band (eq 17 and the floor) ---------------------------
def _pwm_case(values, label):
    def run(f):
        got = [f(v) for v in values]
        expected = [int(motor.PAPER.to_pwm(v)) for v in values]
        for v, g, e in zip(values, got, expected):
            if not isinstance(g, (int, np.integer)) or isinstance(g, bool):
                raise AssertionError(f"velocity_to_pwm({v}) must return a whole number (the servo takes one), got {g!r}")
            if g != e:
                raise AssertionError(f"velocity_to_pwm({v}): expected {e}, got {g} ({label})")

    return run


def _pwm_floor(f):
    for v in np.linspace(27.59, 37.05, 12):
        got = f(float(v))
        if got != 8:
            raise AssertionError(
                f"velocity_to_pwm({v:.2f}) = {got!r}: speeds from v_min up to the line's 37.05 °/s at PWM 8 "
                "need PWM 8, the slowest command that turns the motor"
            )


PWM = Exercise(
    "pwm", "Velocity to PWM, out of the dead band (eq 17)", "velocity_to_pwm", 2.0,
    (
        Case("speeds on the fitted line", _pwm_case([100.0, 200.0, 50.0], "eq 17, rounded")),
        Case("negative speeds use the mirror line", _pwm_case([-100.0, -50.0], "the mirror of eq 17")),
        Case("standing still is PWM 0", _pwm_case([0.0], "no motion")),
        Case("v_min and just above get PWM 8, not the dead band", _pwm_floor),
        Case("random speeds from v_min to 300 °/s, both ways", _pwm_case(
            [float(x) for x in np.concatenate([np.linspace(27.59, 300, 20), -np.linspace(27.59, 300, 20)])], "random"), hidden=True),
    ),
)


# ---- 4. via-point velocity (eq 18) ------------------------------------------------------------
def _via_case(d_k, d_k1, label):
    def run(f):
        q = np.array([0.0, d_k, d_k + d_k1])
        expected = planner.via_velocities(q, np.array([0.0, 1.0, 2.0]))[1]
        _close(f(d_k, d_k1), expected, label)

    return run


VIA = Exercise(
    "via", "The velocity at a via point (eq 18)", "via_velocity", 1.0,
    (
        Case("the same direction on both sides: the mean of the slopes", _via_case(20.0, 40.0, "via_velocity(20, 40)")),
        Case("a change of direction: stop", _via_case(20.0, -30.0, "via_velocity(20, -30)")),
        Case("both slopes negative", _via_case(-15.0, -45.0, "via_velocity(-15, -45)"), hidden=True),
        Case("a joint resting on one side", _via_case(0.0, 25.0, "via_velocity(0, 25)"), hidden=True),
    ),
)


# ---- 5. points on a line (eq 20-22) ------------------------------------------------------------
def _line_case(start, goal, resolution, label):
    def run(f):
        _close(f(start, goal, resolution), planner.line_points(start, goal, resolution=resolution).points, label)

    return run


LINE = Exercise(
    "line", "Points on a straight line (eq 20-22)", "line_points", 2.0,
    (
        Case("the paper's Fig. 10 line: 123.76 mm at 5 mm gives 24 points after the start",
             _line_case([0.0, 0.0, 0.0], [123.76, 0.0, 0.0], 5.0, "line_points([0, 0, 0], [123.76, 0, 0], 5)")),
        Case("a 3-D line like Fig. 9's", _line_case([4.0, 5.0, 2.0], [10.0, 20.0, 5.0], 2.0, "line_points([4, 5, 2], [10, 20, 5], 2)")),
        Case("a resolution that divides the length exactly", _line_case([0.0, 0.0, 0.0], [0.0, 30.0, 40.0], 10.0, "line_points([0, 0, 0], [0, 30, 40], 10)"), hidden=True),
    ),
)

EXERCISES: dict[str, Exercise] = {e.key: e for e in (CUBIC, T1, PWM, VIA, LINE)}
