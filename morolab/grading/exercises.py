"""The exercises' graded cases: small tests run against the functions students write, each with
a weight, a time limit and a message a student understands.

A case asks for the student's function through ``call`` (in the student's own notebook, the
function itself; under the instructor's grader, a request to the sandbox that returns plain
numbers) and compares the answer, in the caller's process, with the package's one implementation
of the same math, taken from ``morolab``'s public names. Visible cases have fixed inputs and say
what they expected; hidden cases draw their inputs from the grading run's random generator (a new
seed every run unless the instructor sets one) and are never shown, only counted.

Failing closed: the answer is read strictly (:func:`answer`: numbers only, in the asked shape),
and any failure to obtain, read or compare it fails the case. Only the grader's own failure (its
inputs or its reference cannot be computed, :class:`ReferenceFailed`) leaves a case uncounted.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable

import numpy as np

from ..errors import MorolabError
from ..motor import PAPER, Servo
from ..planner import line_points, t1_max, via_velocities
from ..profiles import cubic_coefficients, quintic_coefficients
from ..robots import RRRScara
from ..sim import SimBackend
from ..stepping import linear_stepping
from .runner import BACKEND
from .sandbox import Violation

#: The package's public functions the exercises are graded against: the one implementation of each.
ml = SimpleNamespace(
    MorolabError=MorolabError, PAPER=PAPER, Servo=Servo, line_points=line_points, t1_max=t1_max,
    via_velocities=via_velocities, cubic_coefficients=cubic_coefficients,
    quintic_coefficients=quintic_coefficients, RRRScara=RRRScara, SimBackend=SimBackend,
    linear_stepping=linear_stepping,
)

__all__ = ["Case", "Exercise", "EXERCISES", "CallFailed", "ReferenceFailed", "BACKEND", "answer", "SimHost"]


class CallFailed(Exception):
    """The student's function raised, ran too long, or returned something that is not numbers;
    the message says which, for the student."""


class ReferenceFailed(Exception):
    """The grader could not draw a case's inputs or compute its own expected answer: its failure,
    not the student's. The case is not counted and the instructor is told."""


def _grader(fn, *args):
    """``fn(*args)`` on the grader's account: any error is a :class:`ReferenceFailed`."""
    try:
        return fn(*args)
    except Exception as err:
        raise ReferenceFailed(f"{type(err).__name__}: {err}"[:300]) from None


@dataclass(frozen=True)
class Case:
    """One test case. ``run(call, rng)`` raises AssertionError with a message when it fails;
    ``rng`` is the grading run's generator (hidden cases draw their inputs from it)."""

    name: str
    run: Callable
    hidden: bool = False
    weight: float = 1.0


@dataclass(frozen=True)
class Exercise:
    """An exercise: the function students define (by name), its default points, its cases, the
    morolab names its answer may not use, the rooms the sandbox's package build withholds whole
    (modules or packages by dotted path, ``"profiles"``, ``"planner.timing"``: every room that
    computes what the exercise asks for), and ``kind``: ``"function"`` (graded by its cases) or
    ``"manual"`` (an answer in words, graded by hand)."""

    key: str
    title: str
    function: str
    points: float
    cases: tuple[Case, ...] = ()
    timeout: float = 2.0
    forbidden: tuple[str, ...] = ()
    kind: str = "function"
    withheld: tuple[str, ...] = ()


def _shape_words(shape: tuple) -> str:
    if not shape:
        return "a number"
    if len(shape) == 1:
        return f"a list of {shape[0]} numbers"
    return f"{shape[0]} lists of " + " ".join(f"{n}" for n in shape[1:]) + " numbers"


def _kind(x) -> str:
    """What a piece of the answer is, in words, without quoting it."""
    if type(x) is list:
        return f"a list of {len(x)} items"
    names = {bool: "a bool", str: "text", type(None): "nothing (None)", dict: "a table", int: "a whole number",
             float: "a number"}
    return names.get(type(x), type(x).__name__)


def _is_number(x) -> bool:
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
                raise AssertionError(f"{what}: expected {_shape_words(tuple(shape))}, got {_kind(item)}")
            deeper.extend(item)
        level = deeper
    for x in level:
        if type(x) is list:
            where = " where a number belongs" if shape else ""
            raise AssertionError(f"{what}: expected {_shape_words(tuple(shape))}, got {_kind(x)}{where}")
        if not _is_number(x):
            raise AssertionError(f"{what}: expected finite numbers, got {_kind(x)}")
    return np.array(level, dtype=float).reshape(shape)


def _close(tol: float = 1e-6):
    """A judge: the answer equals the expected array within ``tol`` (relative and absolute)."""

    def judge(got, expected: np.ndarray, what: str) -> None:
        arr = answer(got, expected.shape, what)
        if not np.allclose(arr, expected, rtol=tol, atol=tol):
            raise AssertionError(f"{what}: expected {np.round(expected, 4).tolist()}, got {np.round(arr, 4).tolist()}")

    return judge


def _expected(reference, args) -> np.ndarray:
    return _grader(lambda: np.asarray(reference(*args), dtype=float))


def _fixed(function: str, args_list, reference, *, tol=1e-6, judge=None):
    """A visible case: the function at each argument tuple against the reference."""
    judge = judge or _close(tol)

    def run(call, rng):
        for args in args_list:
            expected = _expected(reference, args)
            judge(call(*args), expected, f"{function}({', '.join(repr(a) for a in args)})")

    return run


def _drawn(draw, reference, *, count: int = 20, tol=1e-6, judge=None):
    """A hidden case: ``count`` inputs drawn from the run's generator."""
    judge = judge or _close(tol)

    def run(call, rng):
        for _ in range(count):
            args = _grader(draw, rng)
            expected = _expected(reference, args)
            judge(call(*args), expected, "a hidden input")

    return run


# ---- E1: cubic coefficients (eq 3-6) and the travel time (eq 16) ---------------------------------
def _cubic_ref(q0, q1, v0, v1, t1):
    return ml.cubic_coefficients(q0, q1, v0, v1, t1)


def _cubic_draw(rng):
    q0, q1 = rng.uniform(-180, 180, 2)
    v0, v1 = rng.uniform(-60, 60, 2)
    return [float(q0), float(q1), float(v0), float(v1), float(rng.uniform(0.05, 5))]


CUBIC = Exercise(
    "cubic", "Cubic coefficients (eq 3-6)", "cubic_coefficients", 3.0,
    (
        Case("the paper's Fig. 5 move: 10°, t1 = 0.3 s, v0 = v1 = 25 °/s",
             _fixed("cubic_coefficients", [(0.0, 10.0, 25.0, 25.0, 0.3)], _cubic_ref)),
        Case("rest to rest: 0 -> 90° in 2 s", _fixed("cubic_coefficients", [(0.0, 90.0, 0.0, 0.0, 2.0)], _cubic_ref)),
        Case("a move that does not start at 0°",
             _fixed("cubic_coefficients", [(30.0, -20.0, -25.0, -25.0, 1.5)], _cubic_ref)),
        Case("random moves", _drawn(_cubic_draw, _cubic_ref, count=25), hidden=True, weight=3.0),
    ),
    forbidden=("cubic_coefficients", "cubic", "quintic_coefficients", "quintic", "ptp", "evaluate"),
    withheld=("profiles", "symbolic"),
)


def _t1_ref(start, goal, v_min):
    return ml.t1_max(start, goal, servo=ml.Servo("v", v_min, ml.PAPER.forward, ml.PAPER.reverse))


def _t1_draw(joints_fixed=None, backwards=False, resting=False):
    def draw(rng):
        n = int(rng.integers(1, 5)) if joints_fixed is None else joints_fixed
        start = rng.uniform(-90, 90, n)
        sign = -np.ones(n) if backwards else rng.choice([-1, 1], n)
        goal = start + sign * rng.uniform(1.5, 80, n)
        if resting:  # one joint (not the first) moves less than the servo's 1° step
            k = int(rng.integers(1, n))
            goal[k] = start[k] + rng.uniform(-0.4, 0.4)
        return [start.round(3).tolist(), goal.round(3).tolist(), float(rng.uniform(20, 30))]

    return draw


T1 = Exercise(
    "t1-max", "The longest synchronised travel time (eq 16)", "t1_max", 2.0,
    (
        Case("joint 1 across its whole range: 200° at 27.59 °/s",
             _fixed("t1_max", [([-100.0], [100.0], 27.59)], _t1_ref)),
        Case("the smallest move, 1°", _fixed("t1_max", [([0.0], [1.0], 27.59)], _t1_ref)),
        Case("three joints: the shortest move sets the time",
             _fixed("t1_max", [([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 27.59)], _t1_ref)),
        Case("joints moving backwards count by their distance",
             _drawn(_t1_draw(3, backwards=True), _t1_ref, count=5), hidden=True),
        Case("a joint that moves less than 1° is left out",
             _drawn(_t1_draw(3, resting=True), _t1_ref, count=5), hidden=True),
        Case("random moves", _drawn(_t1_draw(), _t1_ref, count=25), hidden=True, weight=2.0),
    ),
    forbidden=("t1_max", "ptp", "continuous_ptp", "linear", "schedule"),
    withheld=("planner.timing",),
)


# ---- E2: velocity to PWM, via points, line points ------------------------------------------------
def _pwm_ref(v):
    return int(ml.PAPER.to_pwm(v))


def _whole(got, expected: np.ndarray, what: str) -> None:
    """A judge for a PWM: a whole number (an int, as the servo takes), equal to the expected one."""
    if type(got) is not int:
        raise AssertionError(f"{what} must return a whole number (the servo takes one), got {_kind(got)}")
    if not _is_number(got) or got != int(expected):
        shown = got if abs(got) < 10**6 else "a huge number"
        raise AssertionError(f"{what}: expected {int(expected)}, got {shown}")


PWM = Exercise(
    "pwm", "Velocity to PWM, out of the dead band (eq 17)", "velocity_to_pwm", 2.0,
    (
        Case("speeds on the fitted line",
             _fixed("velocity_to_pwm", [(100.0,), (200.0,), (50.0,)], _pwm_ref, judge=_whole)),
        Case("negative speeds use the mirror line",
             _fixed("velocity_to_pwm", [(-100.0,), (-50.0,)], _pwm_ref, judge=_whole)),
        Case("standing still is PWM 0", _fixed("velocity_to_pwm", [(0.0,)], _pwm_ref, judge=_whole)),
        Case("v_min and just above get PWM 8, not the dead band",
             _fixed("velocity_to_pwm", [(float(v),) for v in np.linspace(27.59, 37.05, 6).round(3)], _pwm_ref,
                    judge=_whole)),
        Case("random speeds from v_min to 300 °/s, both ways",
             _drawn(lambda rng: [float(rng.choice([-1, 1]) * rng.uniform(27.59, 300))], _pwm_ref, count=30,
                    judge=_whole),
             hidden=True, weight=2.0),
    ),
    forbidden=("to_pwm", "PAPER", "MOROBOT", "schedule", "Servo", "servo_preset", "PwmLine"),
    withheld=("motor", "control"),
)


def _via_ref(d_k, d_k1):
    q = np.array([0.0, d_k, d_k + d_k1])
    return ml.via_velocities(q, np.array([0.0, 1.0, 2.0]))[1]


def _via_draw(signs):
    def draw(rng):
        s = signs if signs is not None else rng.choice([-1.0, 1.0], 2)
        return [float(s[0] * rng.uniform(0.5, 60)), float(s[1] * rng.uniform(0.5, 60))]

    return draw


VIA = Exercise(
    "via", "The velocity at a via point (eq 18)", "via_velocity", 1.0,
    (
        Case("the same direction on both sides: the mean of the slopes",
             _fixed("via_velocity", [(20.0, 40.0)], _via_ref)),
        Case("a change of direction: stop", _fixed("via_velocity", [(20.0, -30.0)], _via_ref)),
        Case("both slopes negative", _drawn(_via_draw((-1.0, -1.0)), _via_ref, count=5), hidden=True),
        Case("a joint resting on one side",
             _drawn(lambda rng: [0.0, float(rng.uniform(-40, 40))], _via_ref, count=3), hidden=True),
        Case("random slopes", _drawn(_via_draw(None), _via_ref, count=10), hidden=True),
    ),
    forbidden=("via_velocities", "continuous_ptp"),
    withheld=("planner.via_points",),
)


def _line_ref(start, goal, resolution):
    return ml.line_points(start, goal, resolution=resolution).points


def _line_draw(rng):
    start = rng.uniform(-100, 100, 3)
    goal = start + rng.choice([-1, 1], 3) * rng.uniform(10, 80, 3)
    length = float(np.linalg.norm(goal.round(2) - start.round(2)))
    return [start.round(2).tolist(), goal.round(2).tolist(), round(float(rng.uniform(1, min(15.0, length))), 3)]


LINE = Exercise(
    "line", "Points on a straight line (eq 20-22)", "line_points", 2.0,
    (
        Case("the paper's Fig. 10 line: 123.76 mm at 5 mm gives 24 points after the start",
             _fixed("line_points", [([0.0, 0.0, 0.0], [123.76, 0.0, 0.0], 5.0)], _line_ref)),
        Case("a 3-D line like Fig. 9's", _fixed("line_points", [([4.0, 5.0, 2.0], [10.0, 20.0, 5.0], 2.0)], _line_ref)),
        Case("a resolution that divides the length exactly",
             _fixed("line_points", [([0.0, 0.0, 0.0], [0.0, 30.0, 40.0], 10.0)], _line_ref), hidden=True),
        Case("random lines", _drawn(_line_draw, _line_ref, count=10), hidden=True),
    ),
    forbidden=("line_points", "linear", "LinePath"),
    withheld=("planner.line",),
)


# ---- E3: the quintic derived with sympy (eq 10-15) ------------------------------------------------
def _quintic_ref(q0, q1, v0, v1, a0, a1, t1):
    return ml.quintic_coefficients(q0, q1, v0, v1, a0, a1, t1)


def _quintic_draw(rng):
    q0, q1 = rng.uniform(-180, 180, 2)
    v0, v1 = rng.uniform(-60, 60, 2)
    a0, a1 = rng.uniform(-200, 200, 2)
    return [float(x) for x in (q0, q1, v0, v1, a0, a1, rng.uniform(0.2, 4))]


QUINTIC = Exercise(
    "quintic", "Quintic coefficients derived with sympy (eq 10-15)", "quintic_coefficients", 4.0,
    (
        Case("rest to rest: 0 -> 10° in 1 s",
             _fixed("quintic_coefficients", [(0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 1.0)], _quintic_ref, tol=1e-6)),
        Case("with end velocities, like a via point",
             _fixed("quintic_coefficients", [(0.0, 10.0, 25.0, 25.0, 0.0, 0.0, 0.3)], _quintic_ref, tol=1e-6)),
        Case("random boundary values, accelerations too",
             _drawn(_quintic_draw, _quintic_ref, count=8, tol=1e-6), hidden=True, weight=3.0),
    ),
    timeout=20.0,
    forbidden=("quintic_coefficients", "quintic", "cubic_coefficients", "cubic", "symbolic", "evaluate", "ptp"),
    withheld=("profiles", "symbolic"),
)


# ---- E4: RRR SCARA inverse kinematics -----------------------------------------------------------
def _angles(got, expected: np.ndarray, what: str) -> None:
    """A judge for joint angles: equal within 1e-4° up to whole turns."""
    arr = answer(got, expected.shape, what)
    turned = expected + (arr - expected + 180.0) % 360.0 - 180.0
    if not np.allclose(turned, expected, rtol=1e-4, atol=1e-4):
        raise AssertionError(f"{what}: expected {np.round(expected, 4).tolist()}, got {np.round(arr, 4).tolist()}")


def _ik_ref(x, y, rot_z):
    return ml.RRRScara().ik([x, y, rot_z], branch="positive")


def _ik_draw(rng):
    robot = ml.RRRScara()
    q = [float(rng.uniform(-90, 90)), float(rng.uniform(10, 95)), float(rng.uniform(-150, 150))]
    return [round(float(v), 3) for v in robot.fk(q)]


IK = Exercise(
    "scara-ik", "RRR SCARA inverse kinematics", "scara_ik", 3.0,
    (
        Case("the pose (161.37, -113.63, 0°) of lesson 5",
             _fixed("scara_ik", [(161.37, -113.63, 0.0)], _ik_ref, judge=_angles)),
        Case("straight ahead, tool turned 30°", _fixed("scara_ik", [(190.0, 0.0, 30.0)], _ik_ref, judge=_angles)),
        Case("random reachable poses", _drawn(_ik_draw, _ik_ref, count=20, judge=_angles), hidden=True, weight=2.0),
    ),
    forbidden=("ik", "ik_path", "fk", "plan_line", "linear", "linear_stepping"),
    withheld=("robots",),
)


# ---- E5: the min-velocity stepping line, on the simulated robot ----------------------------------
#: How long the grader lets the robot run on with its last commands before judging a stepping line.
SETTLE_S = 0.5


class SimHost:
    """The simulated robot the grader holds for a stepping exercise. The grader sets the start
    (``start``: the line's first joint targets); the student's code can only send PWM, wait and
    read the time and the angles, and every request counts against budgets nothing it does
    lifts: ``sim_limit_s`` of simulated time and ``max_requests`` requests per case. A request a
    real servo would refuse is refused (the student's call raises); a spent request budget stops
    the sandbox (:class:`~morolab.grading.sandbox.Violation`). The judgement
    (:meth:`judged`) covers everything the robot did."""

    def __init__(self, seed: int, start, *, robot: str = "rrr-scara", sim_limit_s: float = 60.0,
                 max_requests: int = 50_000):
        self.backend = ml.SimBackend(robot, seed=seed)
        self.backend.reset(np.asarray(start, dtype=float))
        self.joints = self.backend.joints
        self.sim_limit_s, self.max_requests, self.requests = sim_limit_s, max_requests, 0

    def _arg(self, args: list, shape: tuple, what: str) -> np.ndarray:
        if len(args) != 1:
            raise ValueError(f"{what} takes one argument, got {len(args)}")
        try:
            return answer(args[0], shape, what)
        except AssertionError as err:
            raise ValueError(str(err)) from None

    def __call__(self, method: str, args: list):
        self.requests += 1
        if self.requests > self.max_requests:
            raise Violation(f"it made more than {self.max_requests} backend requests in one case")
        b = self.backend
        if method in ("now", "angles"):
            if args:
                raise ValueError(f"{method}() takes no arguments")
            return float(b.now()) if method == "now" else [float(x) for x in b.angles()]
        if method == "send":
            pwm = self._arg(args, (self.joints,), "send(pwm)")
            if (np.abs(pwm) > 255).any() or (pwm != np.round(pwm)).any():
                raise ValueError(f"send(pwm) takes whole numbers from -255 to 255, got {np.round(pwm, 3).tolist()}")
            b.send(pwm.astype(int))
            return None
        if method == "wait":
            seconds = float(self._arg(args, (), "wait(seconds)"))
            if not b.dt <= seconds <= 1.0:
                raise ValueError(f"wait(seconds) takes {b.dt:g} to 1 s, got {seconds:g}")
            if b.now() + seconds > self.sim_limit_s + 1e-9:
                raise ValueError(f"the simulated robot has run for {self.sim_limit_s:g} s: stop it sooner")
            b.wait(seconds)
            return None
        if method == "reset":
            raise ValueError("the grader sets the start (targets[0]): the robot cannot be reset")
        raise ValueError(f"the backend has no method {str(method)[:40]!r} (send, wait, now, angles)")

    def judged(self, targets, line) -> dict:
        """The metrics of everything the robot did since the grader set it at the start, taken
        after it ran on for :data:`SETTLE_S` with the last commands it got."""
        self.backend.wait(SETTLE_S)
        return _stepping_metrics(self.backend, targets, line)


def stepping_task(start, goal, resolution: float = 5.0):
    """The joint targets and floor PWM for a stepping line from pose ``start`` to ``goal`` on the
    RRR SCARA, from morolab's public planner (what the exercise gives the student)."""
    robot = ml.RRRScara()
    p0, p1 = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    path = ml.line_points(p0[:2], p1[:2], resolution=resolution)
    poses = p0 + path.s[:, None] * (p1 - p0)
    poses[:, :2] = path.points
    targets = robot.ik_path(poses)
    floor = [int(ml.PAPER.to_pwm(ml.PAPER.v_min))] * robot.joints
    return targets.round(6).tolist(), floor, (p0, p1)


def _stepping_metrics(backend, targets, line) -> dict:
    """The recording's metrics (:func:`~morolab.recording.metrics`), and the stepping line's shape:
    ``rms_line_deviation_mm``, the TCP's distance from the line over the whole run, and
    ``worst_visit_deg``, how near (largest joint error) the joints came to each target between the
    first and the last, visited in order."""
    rec = backend.recording(goal=np.asarray(targets[-1]), line=np.array(line), mode="stepping")
    out = rec.metrics()
    mm = np.array([u == "mm" for u in rec.robot.pose_units])
    a, b = (np.asarray(x, dtype=float)[mm] for x in line)
    p, d = rec.tcp[:, mm], b - a
    s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
    out["rms_line_deviation_mm"] = float(np.sqrt(np.mean(np.sum((p - (a + s[:, None] * d)) ** 2, axis=1))))
    worst, since = 0.0, 0
    for target in np.asarray(targets, dtype=float)[1:-1]:
        error = np.abs(rec.q[since:] - target).max(axis=1)
        nearest = int(np.argmin(error))
        worst, since = max(worst, float(error[nearest])), since + nearest
    out["worst_visit_deg"] = worst
    return out


def _stepping_reference(start, goal, seed: int, targets, line) -> dict:
    """The package's stepping line on a fresh simulator with the same motors, judged the same way."""
    backend = ml.SimBackend("rrr-scara", seed=seed)
    ml.linear_stepping(backend, start, goal, resolution=5.0, lead=LEAD)
    backend.wait(SETTLE_S)
    return _stepping_metrics(backend, targets, line)


#: The lead the grader gives (the paper: 1 to 2°), and what an honest stepping line varies by
#: around the package's on the same motors (its own poll interval, lead, stopping rule), measured
#: over many random lines: it visits every target within the lead and 1°, its TCP strays at most
#: 2.5 mm and a quarter more than the reference's at worst and 1 mm and a half more over the run,
#: and it stops and goes at least half and at most twice as often (a few either way).
LEAD = 1.5
_VISIT_DEG, _WORST_MM, _WORST_SHARE, _RMS_MM, _RMS_SHARE = 1.0, 2.5, 1.25, 1.0, 1.5


def _judge_stepping(got: dict, ref: dict, what: str) -> None:
    """The exercise's asks, each against the reference on the same motors: the joints end at the
    goal, pass every target in order, the TCP stays on the line throughout, and the motion steps
    (stop and go, as the reference does)."""
    final, ref_final = got.get("max_final_joint_error_deg", np.inf), ref["max_final_joint_error_deg"]
    if not final <= ref_final + 1.0:
        raise AssertionError(f"{what}: the joints end {final:.2f}° from the goal "
                             f"(the reference ends {ref_final:.2f}° away)")
    visit = got.get("worst_visit_deg", np.inf)
    if not visit <= LEAD + _VISIT_DEG:
        raise AssertionError(f"{what}: the joints pass {visit:.1f}° from one of the targets (step through each in "
                             f"turn, to within the lead of {LEAD:g}°)")
    dev, ref_dev = got.get("max_line_deviation_mm", np.inf), ref["max_line_deviation_mm"]
    if not dev <= _WORST_SHARE * ref_dev + _WORST_MM:
        raise AssertionError(f"{what}: the TCP strays {dev:.1f} mm from the line (the reference {ref_dev:.1f} mm)")
    rms, ref_rms = got.get("rms_line_deviation_mm", np.inf), ref["rms_line_deviation_mm"]
    if not rms <= _RMS_SHARE * ref_rms + _RMS_MM:
        raise AssertionError(f"{what}: over the run the TCP is {rms:.1f} mm from the line (rms; the reference "
                             f"{ref_rms:.1f} mm)")
    stops, ref_stops = got.get("stops", np.inf), ref["stops"]
    if not ref_stops / 2 - 1 <= stops <= 2 * ref_stops + 3:
        raise AssertionError(f"{what}: {stops} stop-and-go events (the reference has {ref_stops})")


def _stepping_case(draw, hidden: bool, count: int = 1):
    def run(call, rng):
        for _ in range(count):
            start, goal, seed = _grader(draw, rng)
            targets, floor, line = _grader(stepping_task, start, goal)
            host = _grader(SimHost, seed, targets[0])
            call(BACKEND, targets, floor, LEAD, backend=host)
            ref = _grader(_stepping_reference, start, goal, seed, targets, line)
            what = "a hidden line" if hidden else f"the line from {list(start)} to {list(goal)}"
            _judge_stepping(host.judged(targets, line), ref, what)

    return run


def _random_line(rng):
    """A line the RRR SCARA can follow: both ends from FK of joint angles inside the limits, and
    every point on it reachable (drawn again until it is)."""
    robot = ml.RRRScara()
    for _ in range(50):
        a = robot.fk([rng.uniform(-60, 60), rng.uniform(10, 90), 0.0])
        b = robot.fk([rng.uniform(-60, 60), rng.uniform(10, 90), 0.0])
        start = [round(float(a[0]), 2), round(float(a[1]), 2), 0.0]
        goal = [round(float(b[0]), 2), round(float(b[1]), 2), 0.0]
        if np.hypot(goal[0] - start[0], goal[1] - start[1]) < 40:
            continue
        try:
            stepping_task(start, goal)
        except ml.MorolabError:
            continue
        return start, goal, int(rng.integers(1, 10_000))
    return [161.37, -113.63, 0.0], [161.37, 10.0, 0.0], int(rng.integers(1, 10_000))


STEPPING = Exercise(
    "stepping", "The min-velocity stepping line on a Backend (paper Fig. 13)", "stepping_line", 4.0,
    (
        Case("the paper's line on the simulated robot (seed 0)",
             _stepping_case(lambda rng: ([161.37, -113.63, 0.0], [161.37, 10.0, 0.0], 0), False)),
        Case("random lines on robots with other servo spreads",
             _stepping_case(_random_line, True, count=2), hidden=True, weight=2.0),
    ),
    timeout=30.0,
    forbidden=("linear_stepping", "run", "linear", "ptp", "run_group_a"),
    withheld=("stepping", "control", "planner.moves", "planner.sampling", "planner.line"),
)


# ---- E6: an open question, graded by hand ---------------------------------------------------------
OVERSHOOT = Exercise(
    "overshoot", "Why the simulated servo overshoots (answer in words)", "", 3.0, kind="manual",
)

EXERCISES: dict[str, Exercise] = {e.key: e for e in (CUBIC, T1, PWM, VIA, LINE, QUINTIC, IK, STEPPING, OVERSHOOT)}
