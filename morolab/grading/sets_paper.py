"""The exercises on the paper's own math (sets E1-E4 and E6): the profiles' coefficients and
their peaks, the travel time, PWM, via points, line points, the SCARA's IK, and the question on
the simulator's overshoot that an instructor grades by hand.

Every case compares with the package's one implementation of the same math (or, where the
package has none, a numeric check through its evaluation of the same polynomials).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..motor import PAPER, PwmLine, Servo
from ..planner import line_points, t1_max, via_velocities
from ..profiles import cubic_coefficients, evaluate, quintic_coefficients
from ..profiles.cubic import cubic
from ..robots import RRRScara
from .kit import Case, Exercise, Parameters, answer, drawn, fixed, needs_params, own, whole

#: The package's public functions the exercises are graded against: the one implementation of each.
ml = SimpleNamespace(PAPER=PAPER, PwmLine=PwmLine, Servo=Servo, line_points=line_points, t1_max=t1_max,
                     via_velocities=via_velocities, cubic=cubic, cubic_coefficients=cubic_coefficients,
                     evaluate=evaluate, quintic_coefficients=quintic_coefficients, RRRScara=RRRScara)

__all__ = ["CUBIC", "CUBIC_PEAK", "T1", "PWM", "VIA", "LINE", "QUINTIC", "QUINTIC_PEAK", "IK", "OVERSHOOT"]


# ---- E1: cubic coefficients (eq 3-6), the cubic's peak, and the travel time (eq 16) -------------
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
             fixed("cubic_coefficients", [(0.0, 10.0, 25.0, 25.0, 0.3)], _cubic_ref), rule="eq 3-6"),
        Case("rest to rest: 0 -> 90° in 2 s", fixed("cubic_coefficients", [(0.0, 90.0, 0.0, 0.0, 2.0)], _cubic_ref),
             rule="eq 3-6"),
        Case("a move that does not start at 0°",
             fixed("cubic_coefficients", [(30.0, -20.0, -25.0, -25.0, 1.5)], _cubic_ref), rule="c0 is q0"),
        Case("random moves", drawn(_cubic_draw, _cubic_ref, count=25), hidden=True, weight=3.0),
    ),
    forbidden=("cubic_coefficients", "cubic", "quintic_coefficients", "quintic", "ptp", "evaluate"),
    withheld=("profiles", "symbolic"),
)


def peak_judge(derivative: int, what_peaks: str, unit: str, tol: float = 1e-6):
    """A judge for ``[peak, time]``: the largest |derivative| of the polynomial over [0, t1] and a
    time at which it is reached (any such time: at a tie, either end). The reference gives
    ``[peak, t1, c0, c1, ...]``; the speed at the student's time is taken from the package's
    evaluation of the same polynomial."""

    def judge(got, expected: np.ndarray, what: str) -> None:
        peak, t = answer(got, (2,), what)
        want, t1, coefficients = expected[0], expected[1], expected[2:]
        scale = tol * max(1.0, abs(want))
        if abs(peak - want) > scale:
            raise AssertionError(f"{what}: expected a largest {what_peaks} of {want:.4f} {unit}, got {peak:.4f}")
        if not -tol <= t <= t1 + tol:
            raise AssertionError(f"{what}: the time {t:.4g} s is outside the move (0 to {t1:g} s)")
        there = abs(float(ml.evaluate(coefficients, min(max(t, 0.0), t1), derivative)))
        if there < want - scale:
            raise AssertionError(f"{what}: at t = {t:.4f} s the {what_peaks} is {there:.4f} {unit}, not the largest "
                                 f"({want:.4f} {unit})")

    return judge


def _cubic_peak_ref(q0, q1, v0, v1, t1):
    seg = ml.cubic(q0, q1, v0, v1, t1)
    return [float(seg.peak_velocity()[0]), t1, *seg.coefficients[0]]


def _symmetric_draw(rng):
    q0, dq = rng.uniform(-90, 90), rng.choice([-1, 1]) * rng.uniform(5, 90)
    t1 = rng.uniform(0.3, 3)
    vb = np.sign(dq) * rng.uniform(0, 1.2 * abs(dq) / t1)  # slower or faster than the mean: inside or at an end
    return [float(q0), float(q0 + dq), float(vb), float(vb), float(t1)]


def _backward_draw(rng):
    q0 = rng.uniform(-90, 90)
    return [float(q0), float(q0 - rng.uniform(5, 90)), float(-rng.uniform(0, 40)), float(-rng.uniform(0, 40)),
            float(rng.uniform(0.3, 3))]


def _end_peak_draw(rng):
    """A cubic that leaves much faster than its mean speed: its speed falls from the start (where
    a(t) = 0 inside the move, the speed there is a low minimum), so its peak is at the start."""
    t1 = rng.uniform(0.3, 3)
    dq = rng.uniform(5, 60)
    v0 = rng.uniform(2.2, 4) * dq / t1
    return [0.0, float(dq), float(v0), 0.0, float(t1)]


_SPEED = peak_judge(1, "speed", "°/s")
PEAK_RULES = ("at t1/2 for equal end speeds", "backwards: the largest size", "at an end when a(t) = 0 is outside")
CUBIC_PEAK = Exercise(
    "cubic-peak", "The cubic's largest speed and when (where a(t) = 0)", "cubic_peak", 2.0,
    (
        Case("Fig. 5's move peaks half way: 37.5 °/s at 0.15 s",
             fixed("cubic_peak", [(0.0, 10.0, 25.0, 25.0, 0.3)], _cubic_peak_ref, judge=_SPEED),
             rule=PEAK_RULES[0]),
        Case("a move backwards peaks at its most negative speed, counted by its size",
             fixed("cubic_peak", [(10.0, -30.0, 0.0, 0.0, 1.0)], _cubic_peak_ref, judge=_SPEED),
             rule=PEAK_RULES[1]),
        Case("a start much faster than the mean: a(t) = 0 after t1, so the peak is at the start",
             fixed("cubic_peak", [(0.0, 10.0, 60.0, 0.0, 0.3)], _cubic_peak_ref, judge=_SPEED),
             rule=PEAK_RULES[2]),
        Case("c3 = 0: the speed is a straight line, its peak at an end",
             fixed("cubic_peak", [(0.0, 10.0, 40.0, 0.0, 0.5)], _cubic_peak_ref, judge=_SPEED),
             rule=PEAK_RULES[2]),
        Case("moves with equal end speeds", drawn(_symmetric_draw, _cubic_peak_ref, count=8, judge=_SPEED),
             hidden=True, rule=PEAK_RULES[0]),
        Case("moves backwards", drawn(_backward_draw, _cubic_peak_ref, count=8, judge=_SPEED),
             hidden=True, rule=PEAK_RULES[1]),
        Case("peaks at an end of the move", drawn(_end_peak_draw, _cubic_peak_ref, count=8, judge=_SPEED),
             hidden=True, rule=PEAK_RULES[2]),
        Case("random moves", drawn(_cubic_draw, _cubic_peak_ref, count=15, judge=_SPEED),
             hidden=True, weight=2.0),
    ),
    forbidden=("cubic_coefficients", "cubic", "peak_velocity", "peak_speeds", "speed_bound", "ptp", "evaluate"),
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
             fixed("t1_max", [([-100.0], [100.0], 27.59)], _t1_ref), rule="eq 16"),
        Case("the smallest move, 1°", fixed("t1_max", [([0.0], [1.0], 27.59)], _t1_ref), rule="1° counts"),
        Case("three joints: the shortest move sets the time",
             fixed("t1_max", [([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 27.59)], _t1_ref), rule="the shortest move"),
        Case("a joint moving backwards, 10° -> -40°, counts by its 50°",
             fixed("t1_max", [([10.0, 0.0], [-40.0, 30.0], 27.59)], _t1_ref), rule="backwards"),
        Case("a joint that moves 0.4° does not move, so it does not set the time",
             fixed("t1_max", [([0.0, 0.0, 0.0], [40.0, 0.4, 25.0], 27.59)], _t1_ref), rule="less than 1°"),
        Case("joints moving backwards count by their distance",
             drawn(_t1_draw(3, backwards=True), _t1_ref, count=5), hidden=True, rule="backwards"),
        Case("a joint that moves less than 1° is left out",
             drawn(_t1_draw(3, resting=True), _t1_ref, count=5), hidden=True, rule="less than 1°"),
        Case("random moves", drawn(_t1_draw(), _t1_ref, count=25), hidden=True, weight=2.0),
    ),
    forbidden=("t1_max", "ptp", "continuous_ptp", "linear", "schedule"),
    withheld=("planner.timing",),
)


# ---- E2: velocity to PWM (the student's own servo), via points, line points --------------------
def _servo(params) -> Servo:
    line = ml.PwmLine(params["slope"], params["intercept"])
    return ml.Servo("yours", params["v_min"], line, ml.PwmLine(line.slope, -line.intercept))


@needs_params
def _pwm_ref(params, v):
    return int(_servo(params).to_pwm(v))


def _floor_speeds(params):
    """From v_min up to the line's speed at PWM 8: every one of them is PWM 8."""
    top = params["slope"] * 8 + params["intercept"]
    return [(float(v),) for v in np.linspace(params["v_min"], top, 6).round(3)]


def _servo_draw(rng) -> dict:
    """A servo of its own: a line near the paper's, and v_min near Table 1's."""
    return {"slope": round(float(rng.uniform(3.2, 3.9)), 4), "intercept": round(float(rng.uniform(6.0, 11.0)), 3),
            "v_min": round(float(rng.uniform(25.0, 28.5)), 2)}


@needs_params
def _pwm_draw(params, rng):
    return [float(rng.choice([-1, 1]) * rng.uniform(params["v_min"], 300))]


PWM = Exercise(
    "pwm", "Velocity to PWM, out of the dead band (eq 17)", "velocity_to_pwm", 2.0,
    (
        Case("speeds on the fitted line",
             fixed("velocity_to_pwm", [(100.0,), (200.0,), (50.0,)], _pwm_ref, judge=whole), rule="the rounded line"),
        Case("negative speeds use the mirror line",
             fixed("velocity_to_pwm", [(-100.0,), (-50.0,)], _pwm_ref, judge=whole), rule="the mirror line"),
        Case("standing still is PWM 0", fixed("velocity_to_pwm", [(0.0,)], _pwm_ref, judge=whole), rule="0 for 0"),
        Case("v_min and just above get PWM 8, not the dead band",
             own("velocity_to_pwm", _floor_speeds, _pwm_ref, judge=whole), rule="never below 8"),
        Case("random speeds from v_min to 300 °/s, both ways", drawn(_pwm_draw, _pwm_ref, count=30, judge=whole),
             hidden=True, weight=2.0),
    ),
    forbidden=("to_pwm", "PAPER", "MOROBOT", "schedule", "Servo", "servo_preset", "PwmLine"),
    withheld=("motor", "control"),
    parameters=Parameters("SERVO", {"slope": 3.5096, "intercept": 8.974, "v_min": 27.59}, _servo_draw,
                          "your servo: its eq 17 line (slope, intercept) and its v_min"),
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
             fixed("via_velocity", [(20.0, 40.0)], _via_ref), rule="same sign"),
        Case("a change of direction: stop", fixed("via_velocity", [(20.0, -30.0)], _via_ref), rule="change of sign"),
        Case("both slopes negative: the mean too", fixed("via_velocity", [(-10.0, -30.0)], _via_ref), rule="same sign"),
        Case("a joint resting before the via point has no direction: stop",
             fixed("via_velocity", [(0.0, 25.0)], _via_ref), rule="resting"),
        Case("both slopes negative", drawn(_via_draw((-1.0, -1.0)), _via_ref, count=5), hidden=True, rule="same sign"),
        Case("a joint resting on one side",
             drawn(lambda rng: [0.0, float(rng.uniform(-40, 40))], _via_ref, count=3), hidden=True, rule="resting"),
        Case("random slopes", drawn(_via_draw(None), _via_ref, count=10), hidden=True),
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


def _exact_line_draw(rng):
    """A line whose length is a whole number of resolutions (a 3-4-5 triangle, scaled)."""
    scale, n = float(rng.integers(1, 6)), int(rng.integers(1, 9))
    start = rng.integers(-50, 50, 3).astype(float)
    goal = start + np.array([0.0, 3.0, 4.0])[rng.permutation(3)] * scale * n
    return [start.tolist(), goal.tolist(), 5.0 * scale]


LINE = Exercise(
    "line", "Points on a straight line (eq 20-22)", "line_points", 2.0,
    (
        Case("the paper's Fig. 10 line: 123.76 mm at 5 mm gives 24 points after the start",
             fixed("line_points", [([0.0, 0.0, 0.0], [123.76, 0.0, 0.0], 5.0)], _line_ref), rule="rounded down"),
        Case("a 3-D line like Fig. 9's", fixed("line_points", [([4.0, 5.0, 2.0], [10.0, 20.0, 5.0], 2.0)], _line_ref),
             rule="eq 20-21"),
        Case("a resolution that divides the length exactly: 50 mm at 10 mm is 5 points after the start",
             fixed("line_points", [([0.0, 0.0, 0.0], [0.0, 30.0, 40.0], 10.0)], _line_ref), rule="exact lengths"),
        Case("lengths that are whole numbers of resolutions", drawn(_exact_line_draw, _line_ref, count=5), hidden=True,
             rule="exact lengths"),
        Case("random lines", drawn(_line_draw, _line_ref, count=10), hidden=True),
    ),
    forbidden=("line_points", "linear", "LinePath"),
    withheld=("planner.line",),
)


# ---- E3: the quintic derived with sympy (eq 10-15), and where its acceleration peaks -----------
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
             fixed("quintic_coefficients", [(0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 1.0)], _quintic_ref), rule="eq 10-15"),
        Case("with end velocities, like a via point",
             fixed("quintic_coefficients", [(0.0, 10.0, 25.0, 25.0, 0.0, 0.0, 0.3)], _quintic_ref), rule="eq 10-15"),
        Case("with end accelerations", fixed("quintic_coefficients", [(5.0, -15.0, 0.0, 10.0, 100.0, -50.0, 2.0)],
                                             _quintic_ref), rule="eq 10-15"),
        Case("random boundary values, accelerations too",
             drawn(_quintic_draw, _quintic_ref, count=8), hidden=True, weight=3.0),
    ),
    timeout=20.0,
    forbidden=("quintic_coefficients", "quintic", "cubic_coefficients", "cubic", "symbolic", "evaluate", "ptp"),
    withheld=("profiles", "symbolic"),
)


def largest_acceleration(coefficients: np.ndarray, t1: float) -> float:
    """The largest |a| of one polynomial over [0, t1], found numerically through the package's
    evaluation: the ends, and every sign change of the jerk on a fine grid narrowed down by
    bisection (a check independent of any closed form)."""
    times = np.linspace(0.0, t1, 4001)
    jerk = ml.evaluate(coefficients, times, 3)
    best = float(np.abs(ml.evaluate(coefficients, [0.0, t1], 2)).max())
    for i in np.flatnonzero(np.sign(jerk[:-1]) * np.sign(jerk[1:]) < 0):
        lo, hi = times[i], times[i + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.sign(ml.evaluate(coefficients, mid, 3)) == np.sign(jerk[i]) else (lo, mid)
        best = max(best, abs(float(ml.evaluate(coefficients, 0.5 * (lo + hi), 2))))
    return best


def _quintic_peak_ref(q0, q1, v0, v1, a0, a1, t1):
    c = ml.quintic_coefficients(q0, q1, v0, v1, a0, a1, t1)
    return [largest_acceleration(c, t1), t1, *c]


def _rest_draw(rng):
    q0 = rng.uniform(-90, 90)
    return [float(q0), float(q0 + rng.choice([-1, 1]) * rng.uniform(5, 90)), 0.0, 0.0, 0.0, 0.0,
            float(rng.uniform(0.3, 3))]


def _end_acceleration_draw(rng):
    """A quintic that starts with a large acceleration: its largest |a| is the one at the start."""
    t1 = rng.uniform(0.5, 2)
    dq = rng.uniform(5, 30)
    return [0.0, float(dq), 0.0, 0.0, float(rng.uniform(40, 60) * dq / t1**2), 0.0, float(t1)]


def _backward_quintic_draw(rng):
    q0 = rng.uniform(-90, 90)
    return [float(q0), float(q0 - rng.uniform(5, 90)), float(-rng.uniform(0, 30)), float(-rng.uniform(0, 30)),
            0.0, 0.0, float(rng.uniform(0.3, 3))]


_ACCELERATION = peak_judge(2, "acceleration", "°/s²")
ACCELERATION_RULES = ("where the jerk is zero", "backwards: the largest size", "at an end")
QUINTIC_PEAK = Exercise(
    "quintic-acceleration", "The quintic's largest acceleration and when (where the jerk is zero)",
    "quintic_peak_acceleration", 2.0,
    (
        Case("rest to rest, 0 -> 10° in 1 s: two equal peaks inside the move, either time",
             fixed("quintic_peak_acceleration", [(0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 1.0)], _quintic_peak_ref,
                   judge=_ACCELERATION), rule=ACCELERATION_RULES[0]),
        Case("a move backwards: the largest size of a negative acceleration",
             fixed("quintic_peak_acceleration", [(10.0, -20.0, 0.0, 0.0, 0.0, 0.0, 1.5)], _quintic_peak_ref,
                   judge=_ACCELERATION), rule=ACCELERATION_RULES[1]),
        Case("a start acceleration of 500 °/s² is the largest: at t = 0",
             fixed("quintic_peak_acceleration", [(0.0, 10.0, 0.0, 0.0, 500.0, 0.0, 1.0)], _quintic_peak_ref,
                   judge=_ACCELERATION), rule=ACCELERATION_RULES[2]),
        Case("rest-to-rest moves", drawn(_rest_draw, _quintic_peak_ref, count=6,
                                         judge=_ACCELERATION), hidden=True,
             rule=ACCELERATION_RULES[0]),
        Case("moves backwards", drawn(_backward_quintic_draw, _quintic_peak_ref, count=6,
                                      judge=_ACCELERATION), hidden=True,
             rule=ACCELERATION_RULES[1]),
        Case("largest at an end of the move", drawn(_end_acceleration_draw, _quintic_peak_ref, count=6,
                                                    judge=_ACCELERATION), hidden=True,
             rule=ACCELERATION_RULES[2]),
        Case("random boundary values", drawn(_quintic_draw, _quintic_peak_ref, count=10,
                                             judge=_ACCELERATION), hidden=True, weight=2.0),
    ),
    timeout=20.0,
    forbidden=("quintic_coefficients", "quintic", "symbolic", "evaluate", "ptp", "peak_velocity"),
    withheld=("profiles", "symbolic"),
)


# ---- E4: RRR SCARA inverse kinematics -----------------------------------------------------------
def _angles(got, expected: np.ndarray, what: str) -> None:
    """A judge for servo angles: m1 and m3 in [-180, 180) as the prompt asks, each equal to the
    expected one within 1e-4° (at the wrap, -180° and 180° are the same angle)."""
    arr = answer(got, expected.shape, what)
    outside = [f"m{j + 1} = {arr[j]:.4g}°" for j in (0, 2) if not -180.0 - 1e-4 <= arr[j] < 180.0 + 1e-4]
    if outside:
        raise AssertionError(f"{what}: {', '.join(outside)} is outside [-180, 180): wrap it into that range")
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
        Case("the pose (161.37, -113.63, 0°), the morobot library's first test pose",
             fixed("scara_ik", [(161.37, -113.63, 0.0)], _ik_ref, judge=_angles), rule="the library's branch"),
        Case("straight ahead, tool turned 30°", fixed("scara_ik", [(190.0, 0.0, 30.0)], _ik_ref, judge=_angles),
             rule="the library's branch"),
        Case("the tool turned far the other way: m3 wraps into [-180, 180)",
             fixed("scara_ik", [(150.0, 60.0, -160.0)], _ik_ref, judge=_angles), rule="wrapped angles"),
        Case("random reachable poses", drawn(_ik_draw, _ik_ref, count=20, judge=_angles), hidden=True, weight=2.0),
    ),
    forbidden=("ik", "ik_path", "fk", "plan_line", "linear", "linear_stepping"),
    withheld=("robots",),
)


# ---- E6: an open question, graded by hand ---------------------------------------------------------
OVERSHOOT = Exercise(
    "overshoot", "Why the simulated servo overshoots (answer in words)", "", 3.0, kind="manual",
)
