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
from .kit import Case, Exercise, Parameters, Rule, answer, drawn, fixed, needs_params, own, whole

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


def _away_from_zero_draw(rng):
    """A move starting well away from 0°, either side."""
    args = _cubic_draw(rng)
    args[0] = float(rng.choice([-1, 1]) * rng.uniform(10, 180))
    return args


CUBIC_RULES = (
    Rule("c0 is q0", r"$c_0 = q_0$ and $c_1 = v_0$, the position and the velocity at $t = 0$ (mind that eq 3 "
                     r"prints $\theta_0$ where $q_0$ is meant)"),
    Rule("eq 5-6", r"$c_2$ and $c_3$ bring the joint to $q_1$ with velocity $v_1$ at $t = t_1$ (eq 5-6)"),
)
CUBIC = Exercise(
    "cubic", "Cubic coefficients (eq 3-6)", "cubic_coefficients", 3.0,
    (
        Case("the paper's Fig. 5 move: 10°, t1 = 0.3 s, v0 = v1 = 25 °/s",
             fixed("cubic_coefficients", [(0.0, 10.0, 25.0, 25.0, 0.3)], _cubic_ref), rule="eq 5-6"),
        Case("rest to rest: 0 -> 90° in 2 s", fixed("cubic_coefficients", [(0.0, 90.0, 0.0, 0.0, 2.0)], _cubic_ref),
             rule="eq 5-6"),
        Case("a move that does not start at 0°",
             fixed("cubic_coefficients", [(30.0, -20.0, -25.0, -25.0, 1.5)], _cubic_ref), rule="c0 is q0"),
        Case("moves that start away from 0°", drawn(_away_from_zero_draw, _cubic_ref, count=8), hidden=True,
             rule="c0 is q0"),
        Case("random moves", drawn(_cubic_draw, _cubic_ref, count=20), hidden=True, weight=2.0, rule="eq 5-6"),
    ),
    forbidden=("cubic_coefficients", "cubic", "quintic_coefficients", "quintic", "ptp", "evaluate"),
    withheld=("profiles", "symbolic"),
    rules=CUBIC_RULES,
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


def peak_where(expected, derivative: int) -> str:
    """Where a polynomial's largest |derivative| over [0, t1] lies, from a peak reference's
    ``[peak, t1, c0, ...]``: ``"start"``, ``"end"`` (each the only largest), ``"ends"`` (both ends
    alike) or ``"inside"`` (larger than at both ends)."""
    peak, t1, coefficients = expected[0], expected[1], expected[2:]
    start, end = (abs(float(ml.evaluate(coefficients, t, derivative))) for t in (0.0, t1))
    near = 1e-7 * max(1.0, peak)
    at_start, at_end = start >= peak - near, end >= peak - near
    if at_start and at_end:
        return "ends"
    return "start" if at_start else "end" if at_end else "inside"


def _speed_vertex(expected) -> float | None:
    """The cubic's speed at its vertex (where a(t) = 0) where that lies inside the move, else None."""
    t1, c = expected[1], expected[2:]
    if c[3] == 0:
        return None
    vertex = -c[2] / (3 * c[3])
    return abs(float(ml.evaluate(c, vertex, 1))) if 0 < vertex < t1 else None


def peaks(derivative: int, *where: str):
    """A need: the polynomial's largest |derivative| lies at one of ``where`` (see :func:`peak_where`)."""
    need = lambda args, expected: peak_where(expected, derivative) in where
    need.__name__ = f"a peak at the {' or '.join(where)}"
    return need


_peaks_inside, _peaks_at_start, _peaks_at_end, _peaks_at_both_ends = (peaks(1, w) for w in ("inside", "start", "end",
                                                                                            "ends"))


def _vertex_slowest(args, expected) -> bool:
    """The vertex lies inside the move, and an end is faster."""
    there = _speed_vertex(expected)
    return there is not None and there < expected[0] * (1 - 1e-6)


def _vertex_outside_faster(args, expected) -> bool:
    """The vertex lies outside the move, where the speed would be larger than anywhere in it."""
    t1, c = expected[1], expected[2:]
    if c[3] == 0:
        return False
    vertex = -c[2] / (3 * c[3])
    return not 0 <= vertex <= t1 and abs(float(ml.evaluate(c, vertex, 1))) > expected[0] * (1 + 1e-6)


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
    """A cubic whose peak is at an end, either way round: much faster than its mean speed at that
    end (its vertex outside the move, a slowest point), or somewhat faster there and slow at the
    other end (its vertex outside the move, a fastest point the move never reaches)."""
    t1, dq = rng.uniform(0.3, 3), rng.choice([-1, 1]) * rng.uniform(5, 60)
    mean = dq / t1
    if rng.uniform() < 0.5:
        fast, slow = mean * rng.uniform(2.2, 4), mean * rng.uniform(0, 1)
    else:
        fast, slow = mean * rng.uniform(1.6, 1.9), mean * rng.uniform(0, 0.1)
    v0, v1 = (fast, slow) if rng.uniform() < 0.5 else (slow, fast)
    q0 = rng.uniform(-60, 60)
    return [float(q0), float(q0 + dq), float(v0), float(v1), float(t1)]


def _flat_draw(rng):
    """A cubic with c3 = 0 exactly (whole degrees, a t1 of a power of two): its speed is a
    straight line, largest at one end."""
    t1 = float(rng.choice([0.25, 0.5, 1.0, 2.0]))
    q0, dq, v0 = (int(rng.integers(-60, 61)), int(rng.choice([-1, 1]) * rng.integers(5, 61)),
                  int(rng.integers(-60, 61)))
    return [float(q0), float(q0 + dq), float(v0), float(2 * dq / t1 - v0), t1]


_SPEED = peak_judge(1, "speed", "°/s")
PEAK_RULES = (
    Rule("the vertex or an end", "the candidates are both ends and the vertex: the peak is the largest speed among "
                                 "them (a vertex inside the move can be the slowest point, with an end faster)"),
    Rule("inside the move", r"the vertex counts only where it lies inside the move ($0 < t < t_1$)"),
    Rule("c3 = 0", r"where $c_3 = 0$ the speed is a straight line, with no vertex: the largest speed is at an end"),
    Rule("backwards", r"a move backwards has negative speeds: the largest *size* counts, so the peak is a positive "
                      r"number"),
)
_LARGEST, _INSIDE_MOVE, _FLAT, _BACKWARDS = (r.name for r in PEAK_RULES)


def _peak_case(name, args, rule):
    return Case(name, fixed("cubic_peak", [args], _cubic_peak_ref, judge=_SPEED), rule=rule)


CUBIC_PEAK = Exercise(
    "cubic-peak", "The cubic's largest speed and when (where a(t) = 0)", "cubic_peak", 2.0,
    (
        _peak_case("Fig. 5's move peaks half way: 37.5 °/s at 0.15 s", (0.0, 10.0, 25.0, 25.0, 0.3), _LARGEST),
        _peak_case("a move backwards peaks at its most negative speed, counted by its size",
                   (10.0, -30.0, 0.0, 0.0, 1.0), _BACKWARDS),
        _peak_case("a start faster than the mean: a(t) = 0 before the move, so the peak is at the start",
                   (0.0, 10.0, 60.0, 0.0, 0.3), _INSIDE_MOVE),
        _peak_case("an arrival faster than the mean: a(t) = 0 after the move, so the peak is at the end",
                   (0.0, 10.0, 0.0, 60.0, 0.3), _INSIDE_MOVE),
        _peak_case("both ends faster than the mean: the vertex inside the move is the slowest point, the start the "
                   "fastest", (0.0, 10.0, 50.0, 30.0, 0.5), _LARGEST),
        _peak_case("c3 = 0: the speed is a straight line, its peak at an end", (0.0, 10.0, 40.0, 0.0, 0.5), _FLAT),
        Case("moves with equal end speeds", drawn(_symmetric_draw, _cubic_peak_ref, count=8, judge=_SPEED,
                                                  needs=(_peaks_inside, _peaks_at_both_ends)),
             hidden=True, rule=_LARGEST),
        Case("moves backwards", drawn(_backward_draw, _cubic_peak_ref, count=8, judge=_SPEED, needs=(_peaks_inside,)),
             hidden=True, rule=_BACKWARDS),
        Case("peaks at an end of the move", drawn(_end_peak_draw, _cubic_peak_ref, count=8, judge=_SPEED,
                                                  needs=(_peaks_at_start, _peaks_at_end, _vertex_outside_faster)),
             hidden=True, rule=_INSIDE_MOVE),
        Case("speeds on a straight line (c3 = 0)", drawn(_flat_draw, _cubic_peak_ref, count=6, judge=_SPEED,
                                                         needs=(_peaks_at_start, _peaks_at_end)),
             hidden=True, rule=_FLAT),
        Case("random moves", drawn(_cubic_draw, _cubic_peak_ref, count=15, judge=_SPEED,
                                   needs=(_peaks_inside, _vertex_slowest)), hidden=True, weight=2.0, rule=_LARGEST),
    ),
    forbidden=("cubic_coefficients", "cubic", "peak_velocity", "peak_speeds", "speed_bound", "ptp", "evaluate"),
    withheld=("profiles", "symbolic"),
    rules=PEAK_RULES,
)


def _t1_ref(start, goal, v_min):
    return ml.t1_max(start, goal, servo=ml.Servo("v", v_min, ml.PAPER.forward, ml.PAPER.reverse))


def _t1_draw(joints_fixed=None, resting=False):
    def draw(rng):
        n = int(rng.integers(1, 5)) if joints_fixed is None else joints_fixed
        start = rng.uniform(-90, 90, n)
        goal = start + rng.choice([-1, 1], n) * rng.uniform(1.5, 80, n)
        if resting:  # one joint (not the first) moves less than the servo's 1° step
            k = int(rng.integers(1, n))
            goal[k] = start[k] + rng.uniform(-0.4, 0.4)
        return [start.round(3).tolist(), goal.round(3).tolist(), float(rng.uniform(20, 30))]

    return draw


def _shortest_way(args) -> float:
    """The signed way of the joint whose move sets t1,max (the shortest of those moving 1° or more)."""
    way = np.subtract(args[1], args[0])
    moving = way[np.abs(way) >= 1.0]
    return float(moving[np.argmin(np.abs(moving))])


def _shortest_backwards(args, expected) -> bool:
    return _shortest_way(args) < 0


def _shortest_forwards(args, expected) -> bool:
    return _shortest_way(args) > 0


def _shortest_not_first(args, expected) -> bool:
    way = np.abs(np.subtract(args[1], args[0]))
    return len(way) > 1 and int(np.argmin(np.where(way >= 1.0, way, np.inf))) != 0


T1_RULES = (
    Rule("the shortest move", r"every joint takes the same time and none may run slower than $v_{min}$, so the joint "
                              r"with the shortest move sets it (eq 16)"),
    Rule("less than 1°", "a joint that moves less than the servo's smallest step of 1° does not move at all, so it "
                         "does not count (a move of 1° does)"),
    Rule("backwards", "a joint moving backwards counts by its distance"),
)
T1 = Exercise(
    "t1-max", "The longest synchronised travel time (eq 16)", "t1_max", 2.0,
    (
        Case("joint 1 across its whole range: 200° at 27.59 °/s",
             fixed("t1_max", [([-100.0], [100.0], 27.59)], _t1_ref), rule="the shortest move"),
        Case("three joints: the shortest move sets the time",
             fixed("t1_max", [([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 27.59)], _t1_ref), rule="the shortest move"),
        Case("a joint moving backwards, 10° -> -40°, counts by its 50°",
             fixed("t1_max", [([10.0, 0.0], [-40.0, 30.0], 27.59)], _t1_ref), rule="backwards"),
        Case("a joint that moves 0.4° does not move, so it does not set the time",
             fixed("t1_max", [([0.0, 0.0, 0.0], [40.0, 0.4, 25.0], 27.59)], _t1_ref), rule="less than 1°"),
        Case("the smallest move, 1°", fixed("t1_max", [([0.0], [1.0], 27.59)], _t1_ref), rule="less than 1°"),
        Case("joints moving backwards count by their distance",
             drawn(_t1_draw(3), _t1_ref, count=5, needs=(_shortest_backwards, _shortest_forwards)), hidden=True,
             rule="backwards"),
        Case("a joint that moves less than 1° is left out",
             drawn(_t1_draw(3, resting=True), _t1_ref, count=5), hidden=True, rule="less than 1°"),
        Case("random moves", drawn(_t1_draw(), _t1_ref, count=20, needs=(_shortest_not_first,)), hidden=True,
             weight=2.0, rule="the shortest move"),
    ),
    forbidden=("t1_max", "ptp", "continuous_ptp", "linear", "schedule"),
    withheld=("planner.timing",),
    rules=T1_RULES,
)


# ---- E2: velocity to PWM (the student's own servo), via points, line points --------------------
def _servo(params) -> Servo:
    line = ml.PwmLine(params["slope"], params["intercept"])
    return ml.Servo("yours", params["v_min"], line, ml.PwmLine(line.slope, -line.intercept))


@needs_params
def _pwm_ref(params, v):
    return int(_servo(params).to_pwm(v))


def _line_pwm(params, v: float) -> float:
    """The PWM the line itself gives ``v``'s size, before any rounding or floor."""
    return (abs(v) - params["intercept"]) / params["slope"]


def _floor_speeds(params):
    """From v_min up to the line's speed at PWM 8: every one of them is PWM 8."""
    top = params["slope"] * 8 + params["intercept"]
    return [(float(v),) for v in np.linspace(params["v_min"], top, 6).round(3)]


def _servo_draw(rng) -> dict:
    """A servo of its own: a line near the paper's, and v_min near Table 1's."""
    return {"slope": round(float(rng.uniform(3.2, 3.9)), 4), "intercept": round(float(rng.uniform(6.0, 11.0)), 3),
            "v_min": round(float(rng.uniform(25.0, 28.5)), 2)}


def _speeds(near: float = 0.0, still: float = 0.0):
    """Speeds from v_min to 300 °/s either way: with probability ``near`` only up to the line's
    speed at PWM 12 (where the floor of 8 and the line's rounding meet), and standing still with
    probability ``still``."""

    @needs_params
    def draw(params, rng):
        if rng.uniform() < still:
            return [0.0]
        high = params["slope"] * 12 + params["intercept"] if rng.uniform() < near else 300.0
        return [round(float(rng.choice([-1, 1]) * rng.uniform(params["v_min"], high)), 3)]

    return draw


def _negative(args, expected) -> bool:
    return args[0] < 0


def _positive(args, expected) -> bool:
    return args[0] > 0


def _standing(args, expected) -> bool:
    return args[0] == 0


@needs_params
def _under_the_line(params, args, expected) -> bool:
    """A speed whose line PWM rounds to less than 8: the floor raises it."""
    return args[0] != 0 and _line_pwm(params, args[0]) < 7.5


@needs_params
def _over_the_floor(params, args, expected) -> bool:
    """A speed whose line PWM rounds to 9 or more."""
    return _line_pwm(params, args[0]) >= 8.5


@needs_params
def _fast(params, args, expected) -> bool:
    """A speed far up the line (PWM 40 or more), where another servo's line gives another PWM."""
    return _line_pwm(params, args[0]) >= 40


@needs_params
def _rounds_up(params, args, expected) -> bool:
    line = _line_pwm(params, args[0])
    return line >= 8.5 and 0.55 <= line % 1 < 0.95


@needs_params
def _rounds_down(params, args, expected) -> bool:
    line = _line_pwm(params, args[0])
    return line >= 8.5 and 0.05 <= line % 1 < 0.45


PWM_RULES = (
    Rule("the rounded line", r"the rounded line for fast speeds: $(|v| - intercept) / slope$ to the nearest whole "
                             "number"),
    Rule("the mirror line", "a negative speed runs on the mirror line and gets a negative PWM"),
    Rule("0 for 0", "0 for a speed of 0"),
    Rule("never below 8", r"never less than 8 in size for a speed of at least $v_{min}$ (the paper's line would say "
                          r"5.3 for its $v_{min}$: why is that wrong?)"),
)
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
        Case("speeds both ways", drawn(_speeds(), _pwm_ref, count=10, judge=whole, needs=(_negative, _positive, _fast)),
             hidden=True, rule="the mirror line"),
        Case("standing still among moving speeds", drawn(_speeds(still=0.3), _pwm_ref, count=6, judge=whole,
                                                         needs=(_standing, _positive, _negative, _fast)),
             hidden=True, rule="0 for 0"),
        Case("speeds near v_min and faster, either way", drawn(_speeds(near=0.6), _pwm_ref, count=8, judge=whole,
                                                               needs=(_under_the_line, _over_the_floor, _negative,
                                                                      _positive, _fast)),
             hidden=True, rule="never below 8"),
        Case("random speeds from v_min to 300 °/s, both ways", drawn(_speeds(), _pwm_ref, count=20, judge=whole,
                                                                     needs=(_rounds_up, _rounds_down, _fast)),
             hidden=True, weight=2.0, rule="the rounded line"),
    ),
    forbidden=("to_pwm", "PAPER", "MOROBOT", "schedule", "Servo", "servo_preset", "PwmLine"),
    withheld=("motor", "control"),
    parameters=Parameters("SERVO", {"slope": 3.5096, "intercept": 8.974, "v_min": 27.59}, _servo_draw,
                          "your servo: its eq 17 line (slope, intercept) and its v_min"),
    rules=PWM_RULES,
)


def _via_ref(d_k, d_k1):
    q = np.array([0.0, d_k, d_k + d_k1])
    return ml.via_velocities(q, np.array([0.0, 1.0, 2.0]))[1]


def _slope(rng, sign) -> float:
    return round(float(sign * rng.uniform(0.5, 60)), 3)


def _via_draw(signs=None, resting=False):
    """Two slopes: of ``signs`` (None: either), or with ``resting`` a joint resting on one side
    (a slope of 0) or moving on both in one direction."""

    def draw(rng):
        if resting and rng.uniform() < 2 / 3:
            moving = _slope(rng, rng.choice([-1, 1]))
            return [0.0, moving] if rng.uniform() < 0.5 else [moving, 0.0]
        s = signs if signs is not None else rng.choice([-1.0, 1.0], 2)
        if resting:
            s = [rng.choice([-1.0, 1.0])] * 2
        return [_slope(rng, s[0]), _slope(rng, s[1])]

    return draw


def _same_sign(args, expected) -> bool:
    return args[0] * args[1] > 0


def _opposite_signs(args, expected) -> bool:
    return args[0] * args[1] < 0


def _resting_before(args, expected) -> bool:
    return args[0] == 0 and args[1] != 0


def _resting_after(args, expected) -> bool:
    return args[1] == 0 and args[0] != 0


VIA_RULES = (
    Rule("same sign", "the mean of the two where they have the same sign (both positive or both negative)"),
    Rule("change of sign", "0 where their signs differ: the joint turns back there"),
    Rule("resting", "a slope of 0 (a joint resting on that side) has no sign, so it gives 0 too"),
)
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
        Case("changes of direction among moves on", drawn(_via_draw(), _via_ref, count=6,
                                                          needs=(_opposite_signs, _same_sign)),
             hidden=True, rule="change of sign"),
        Case("a joint resting on one side", drawn(_via_draw(resting=True), _via_ref, count=6,
                                                  needs=(_resting_before, _resting_after, _same_sign)),
             hidden=True, rule="resting"),
        Case("random slopes", drawn(_via_draw(), _via_ref, count=10, needs=(_same_sign, _opposite_signs)),
             hidden=True, rule="same sign"),
    ),
    forbidden=("via_velocities", "continuous_ptp"),
    withheld=("planner.via_points",),
    rules=VIA_RULES,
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


def _resolutions(args) -> float:
    """How many resolutions long the line is: its fraction decides how eq 22 rounds."""
    return float(np.linalg.norm(np.subtract(args[1], args[0])) / args[2])


def _over_half(args, expected) -> bool:
    """Rounding to the nearest would give one point more than eq 22's rounding down."""
    return 0.55 <= _resolutions(args) % 1 < 0.95 and _resolutions(args) > 1


def _under_half(args, expected) -> bool:
    return 0.05 <= _resolutions(args) % 1 < 0.45 and _resolutions(args) > 1


LINE_RULES = (
    Rule("eq 20-21", r"the start, then $n$ points at $s_i = i / n$ along the line (eq 20-21), the last of them the "
                     "goal"),
    Rule("rounded down", r"$n = \lfloor length / resolution \rfloor$ (eq 22), rounded down so that neighbouring "
                         r"points are at least `resolution` apart (the paper's Fig. 10 line of 123.76 mm at 5 mm has "
                         "24)"),
    Rule("exact lengths", "a length that is a whole number of resolutions has that many points after the start"),
)
LINE = Exercise(
    "line", "Points on a straight line (eq 20-22)", "line_points", 2.0,
    (
        Case("the paper's Fig. 10 line: 123.76 mm at 5 mm gives 24 points after the start",
             fixed("line_points", [([0.0, 0.0, 0.0], [123.76, 0.0, 0.0], 5.0)], _line_ref), rule="rounded down"),
        Case("a 3-D line like Fig. 9's", fixed("line_points", [([4.0, 5.0, 2.0], [10.0, 20.0, 5.0], 2.0)], _line_ref),
             rule="eq 20-21"),
        Case("a resolution that divides the length exactly: 50 mm at 10 mm is 5 points after the start",
             fixed("line_points", [([0.0, 0.0, 0.0], [0.0, 30.0, 40.0], 10.0)], _line_ref), rule="exact lengths"),
        Case("lengths between whole numbers of resolutions", drawn(_line_draw, _line_ref, count=6,
                                                                   needs=(_over_half, _under_half)),
             hidden=True, rule="rounded down"),
        Case("lengths that are whole numbers of resolutions", drawn(_exact_line_draw, _line_ref, count=5), hidden=True,
             rule="exact lengths"),
        Case("random lines", drawn(_line_draw, _line_ref, count=10), hidden=True, rule="eq 20-21"),
    ),
    forbidden=("line_points", "linear", "LinePath"),
    withheld=("planner.line",),
    rules=LINE_RULES,
)


# ---- E3: the quintic derived with sympy (eq 10-15), and where its acceleration peaks -----------
def _quintic_ref(q0, q1, v0, v1, a0, a1, t1):
    return ml.quintic_coefficients(q0, q1, v0, v1, a0, a1, t1)


def _quintic_draw(rng, accelerations: bool = True):
    q0, q1 = rng.uniform(-180, 180, 2)
    v0, v1 = rng.uniform(-60, 60, 2)
    a0, a1 = rng.uniform(-200, 200, 2) if accelerations else (0.0, 0.0)
    return [float(x) for x in (q0, q1, v0, v1, a0, a1, rng.uniform(0.2, 4))]


QUINTIC_RULES = (
    Rule("eq 10-15", r"the position, the velocity and the acceleration take the given values at $t = 0$ and at "
                     r"$t = t_1$: six conditions for the six coefficients (eq 10-15)"),
    Rule("accelerations", r"the end accelerations $a_0$, $a_1$ count as the end velocities do: a move may start or "
                          "end accelerating"),
)
QUINTIC = Exercise(
    "quintic", "Quintic coefficients derived with sympy (eq 10-15)", "quintic_coefficients", 4.0,
    (
        Case("rest to rest: 0 -> 10° in 1 s",
             fixed("quintic_coefficients", [(0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 1.0)], _quintic_ref), rule="eq 10-15"),
        Case("with end velocities, like a via point",
             fixed("quintic_coefficients", [(0.0, 10.0, 25.0, 25.0, 0.0, 0.0, 0.3)], _quintic_ref), rule="eq 10-15"),
        Case("with end accelerations", fixed("quintic_coefficients", [(5.0, -15.0, 0.0, 10.0, 100.0, -50.0, 2.0)],
                                             _quintic_ref), rule="accelerations"),
        Case("moves with end velocities", drawn(lambda rng: _quintic_draw(rng, False), _quintic_ref, count=5),
             hidden=True, rule="eq 10-15"),
        Case("random boundary values, accelerations too",
             drawn(_quintic_draw, _quintic_ref, count=8), hidden=True, weight=2.0, rule="accelerations"),
    ),
    timeout=20.0,
    forbidden=("quintic_coefficients", "quintic", "cubic_coefficients", "cubic", "symbolic", "evaluate", "ptp"),
    withheld=("profiles", "symbolic"),
    rules=QUINTIC_RULES,
)


def largest_acceleration(coefficients: np.ndarray, t1: float) -> float:
    """The largest |a| of one polynomial over [0, t1], found numerically through the package's
    evaluation: the ends, every zero of the jerk on a fine grid, and every sign change of it
    between two grid points narrowed down by bisection (a check independent of any closed form)."""
    times = np.linspace(0.0, t1, 4001)
    jerk = ml.evaluate(coefficients, times, 3)
    best = float(np.abs(ml.evaluate(coefficients, np.r_[0.0, t1, times[jerk == 0]], 2)).max())  # a zero on the grid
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


_acc_inside, _acc_at_start, _acc_at_end = (peaks(2, w) for w in ("inside", "start", "end"))
_acc_at_an_end = peaks(2, "start", "end")


def _outside_zero_larger(args, expected) -> bool:
    """A real zero of the jerk before 0 or after t1 where |a| is larger than anywhere in the move."""
    peak, t1, c = expected[0], expected[1], np.polynomial.Polynomial(expected[2:])
    zeros = [r.real for r in np.atleast_1d(c.deriv(3).roots()) if abs(r.imag) < 1e-9]
    return any((z < 0 or z > t1) and abs(c.deriv(2)(z)) > peak * (1 + 1e-6) for z in zeros)


def _negative_peak(args, expected) -> bool:
    """The largest size of the acceleration is that of a negative one: the largest acceleration
    counted with its sign is smaller."""
    peak, t1, c = expected[0], expected[1], expected[2:]
    return float(ml.evaluate(c, np.linspace(0.0, t1, 4001), 2).max()) < peak * (1 - 1e-6)


def _rest_draw(rng):
    q0 = rng.uniform(-90, 90)
    return [float(q0), float(q0 + rng.choice([-1, 1]) * rng.uniform(5, 90)), 0.0, 0.0, 0.0, 0.0,
            float(rng.uniform(0.3, 3))]


def _end_acceleration_draw(rng):
    """A quintic that starts or ends with a large acceleration (its largest |a| there), or one with
    boundary values of any size."""
    kind = int(rng.integers(3))
    if kind == 2:
        return _quintic_draw(rng)
    t1 = rng.uniform(0.5, 2)
    dq = rng.uniform(5, 30)
    large = float(rng.choice([-1, 1]) * rng.uniform(40, 60) * dq / t1**2)
    a0, a1 = (large, 0.0) if kind == 0 else (0.0, large)
    return [0.0, float(dq), 0.0, 0.0, a0, a1, float(t1)]


def _backward_quintic_draw(rng):
    q0 = rng.uniform(-90, 90)
    return [float(q0), float(q0 - rng.uniform(5, 90)), float(-rng.uniform(0, 30)), float(-rng.uniform(0, 30)),
            0.0, 0.0, float(rng.uniform(0.3, 3))]


def _no_c5_draw(rng):
    """A quintic with c5 = 0 exactly (whole numbers, a t1 of a power of two, a1 chosen for it): its
    jerk is a straight line. Its end speeds add up to about twice its mean speed, so the largest
    acceleration is as often inside the move as at an end."""
    t1 = float(rng.choice([0.5, 1.0, 2.0]))
    q0, dq = int(rng.integers(-30, 31)), int(rng.choice([-1, 1]) * rng.integers(5, 41))
    v0 = int(rng.integers(-20, 21))
    v1 = int(round(2 * dq / t1)) - v0 + int(rng.integers(-4, 5))
    a0 = int(rng.integers(-20, 21))
    a1 = a0 + (-12 * dq + 6 * t1 * (v0 + v1)) / t1**2
    return [float(q0), float(q0 + dq), float(v0), float(v1), float(a0), float(a1), t1]


_ACCELERATION = peak_judge(2, "acceleration", "°/s²")
ACCELERATION_RULES = (
    Rule("the jerk's zeros", "The candidates are both ends and the real zeros of the jerk: the peak is the largest "
                             "size of the acceleration among them."),
    Rule("inside the move", r"Only zeros inside the move count: a zero before $t = 0$ or after $t_1$ is no time of "
                            "the move."),
    Rule("at an end", r"A given end acceleration, at $t = 0$ or at $t = t_1$, can be the largest: then the peak is at "
                      "that end."),
    Rule("c5 = 0", r"Where $c_5 = 0$ the jerk is a straight line with one zero (or none)."),
    Rule("backwards", "A move backwards: the largest *size* counts."),
)
_ZEROS, _INSIDE, _AT_AN_END, _NO_C5, _BACKWARDS_A = (r.name for r in ACCELERATION_RULES)


def _acceleration_case(name, args, rule):
    return Case(name, fixed("quintic_peak_acceleration", [args], _quintic_peak_ref, judge=_ACCELERATION), rule=rule)


def _acceleration_category(name, draw, count, needs, rule, weight=1.0):
    return Case(name, drawn(draw, _quintic_peak_ref, count=count, judge=_ACCELERATION, needs=needs), hidden=True,
                rule=rule, weight=weight)


QUINTIC_PEAK = Exercise(
    "quintic-acceleration", "The quintic's largest acceleration and when (where the jerk is zero)",
    "quintic_peak_acceleration", 2.0,
    (
        _acceleration_case("rest to rest, 0 -> 10° in 1 s: two equal peaks inside the move, either time",
                           (0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 1.0), _ZEROS),
        _acceleration_case("the jerk is zero before the move starts too, where |a| would be larger than in the "
                           "move: not a time of the move", (0.0, 10.0, 0.0, 30.0, -40.0, 0.0, 1.0), _INSIDE),
        _acceleration_case("a move backwards, arriving at -10 °/s: the largest size of a negative acceleration",
                           (10.0, -20.0, 0.0, -10.0, 0.0, 0.0, 1.5), _BACKWARDS_A),
        _acceleration_case("a start acceleration of 500 °/s² is the largest: at t = 0",
                           (0.0, 10.0, 0.0, 0.0, 500.0, 0.0, 1.0), _AT_AN_END),
        _acceleration_case("an end acceleration of -500 °/s² is the largest: at t = t1",
                           (0.0, 10.0, 0.0, 0.0, 0.0, -500.0, 1.0), _AT_AN_END),
        _acceleration_case("c5 = 0: the jerk is a straight line, zero once inside the move",
                           (0.0, 10.0, 0.0, 15.0, 0.0, -30.0, 1.0), _NO_C5),
        _acceleration_category("rest-to-rest moves", _rest_draw, 6, (), _ZEROS),
        _acceleration_category("moves whose jerk is zero outside the move", _quintic_draw, 6,
                               (_outside_zero_larger, _acc_inside), _INSIDE),
        _acceleration_category("moves backwards", _backward_quintic_draw, 6, (_negative_peak,), _BACKWARDS_A),
        _acceleration_category("largest at an end of the move", _end_acceleration_draw, 6,
                               (_acc_at_start, _acc_at_end, _acc_inside), _AT_AN_END),
        _acceleration_category("moves with c5 = 0", _no_c5_draw, 6, (_acc_inside, _acc_at_an_end), _NO_C5),
        _acceleration_category("random boundary values", _quintic_draw, 10, (_acc_inside,), _ZEROS, weight=2.0),
    ),
    timeout=20.0,
    forbidden=("quintic_coefficients", "quintic", "symbolic", "evaluate", "ptp", "peak_velocity"),
    withheld=("profiles", "symbolic"),
    rules=ACCELERATION_RULES,
)


# ---- E4: RRR SCARA inverse kinematics -----------------------------------------------------------
def _angles(got, expected: np.ndarray, what: str) -> None:
    """A judge for servo angles: m1 and m3 in [-180, 180) and m2 on the library's branch (0 to
    180°), as the prompt asks, each equal to the expected one within 1e-4° (at the wrap, -180°
    and 180° are the same angle)."""
    arr = answer(got, expected.shape, what)
    outside = [f"m{j + 1} = {arr[j]:.4g}°" for j in (0, 2) if not -180.0 - 1e-4 <= arr[j] < 180.0 + 1e-4]
    if outside:
        raise AssertionError(f"{what}: {', '.join(outside)} is outside [-180, 180): wrap it into that range")
    if not -1e-4 <= arr[1] <= 180.0 + 1e-4:
        raise AssertionError(f"{what}: m2 = {arr[1]:.4g}° is off the library's branch: m2 is from 0° to 180°")
    turned = expected + (arr - expected + 180.0) % 360.0 - 180.0
    turned[1] = arr[1]
    if not np.allclose(turned, expected, rtol=1e-4, atol=1e-4):
        raise AssertionError(f"{what}: expected {np.round(expected, 4).tolist()}, got {np.round(arr, 4).tolist()}")


def _ik_ref(x, y, rot_z):
    return ml.RRRScara().ik([x, y, rot_z], branch="positive")


def _ik_draw(elbow=(10, 95)):
    def draw(rng):
        q = [float(rng.uniform(-90, 90)), float(rng.uniform(*elbow)), float(rng.uniform(-150, 150))]
        return [round(float(v), 3) for v in ml.RRRScara().fk(q)]

    return draw


def _m3_wraps(args, expected) -> bool:
    """m3 = θ1 + θ2 - rot_z lies outside [-180, 180) before it is wrapped."""
    return not -180.0 <= -expected[0] + expected[1] - args[2] < 180.0


def _m3_stays(args, expected) -> bool:
    return not _m3_wraps(args, expected)


def _elbow_far(args, expected) -> bool:
    return expected[1] > 70.0


def _elbow_near(args, expected) -> bool:
    return expected[1] < 20.0


IK_RULES = (
    Rule("the tool at the pose", r"the angles put the tool at $(x, y)$, turned by $rot_Z$"),
    Rule("the library's branch", r"on the elbow branch the morobot library picks: $m_2 \ge 0$ (0° to 180°)"),
    Rule("wrapped angles", r"$m_1$ and $m_3$ in $[-180, 180)$: wrap them into that range"),
)
IK = Exercise(
    "scara-ik", "RRR SCARA inverse kinematics", "scara_ik", 3.0,
    (
        Case("the pose (161.37, -113.63, 0°), the morobot library's first test pose",
             fixed("scara_ik", [(161.37, -113.63, 0.0)], _ik_ref, judge=_angles), rule="the library's branch"),
        Case("straight ahead, tool turned 30°", fixed("scara_ik", [(190.0, 0.0, 30.0)], _ik_ref, judge=_angles),
             rule="the tool at the pose"),
        Case("the tool turned far the other way: m3 wraps into [-180, 180)",
             fixed("scara_ik", [(150.0, 60.0, -160.0)], _ik_ref, judge=_angles), rule="wrapped angles"),
        Case("poses where m3 wraps", drawn(_ik_draw(), _ik_ref, count=6, judge=_angles, needs=(_m3_wraps, _m3_stays)),
             hidden=True, rule="wrapped angles"),
        Case("poses near full reach and near the base", drawn(_ik_draw((2, 98)), _ik_ref, count=6, judge=_angles,
                                                              needs=(_elbow_far, _elbow_near)),
             hidden=True, rule="the library's branch"),
        Case("random reachable poses", drawn(_ik_draw(), _ik_ref, count=15, judge=_angles), hidden=True, weight=2.0,
             rule="the tool at the pose"),
    ),
    forbidden=("ik", "ik_path", "fk", "plan_line", "linear", "linear_stepping"),
    withheld=("robots",),
    rules=IK_RULES,
)


# ---- E6: an open question, graded by hand ---------------------------------------------------------
OVERSHOOT = Exercise(
    "overshoot", "Why the simulated servo overshoots (answer in words)", "", 3.0, kind="manual",
)
