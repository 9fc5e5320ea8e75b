"""Property tests for morolab: profiles, planned moves, schedules and servo conversions.

Every test is derandomised (the same examples on every run, no example database), so CI is
repeatable; hypothesis prints the failing input when a property breaks.
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.polynomial.polynomial as P
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import morolab as ml

REPEATABLE = settings(derandomize=True, database=None, deadline=None, max_examples=100)

# Rounding-error budget: a relative tolerance for the value itself, plus an absolute one scaled
# by the size of the polynomial's terms (see `_scales`), since those terms cancel.
RTOL = 1e-9
ATOL = 1e-10

SERVOS = {"paper": ml.PAPER, "morobot": ml.MOROBOT}
#: The RRR SCARA's joint limits (°).
SCARA_LIMITS = np.array([[-100.0, 100.0], [-100.0, 100.0], [-180.0, 180.0]])


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


ANGLE = finite(-360, 360)
VELOCITY = finite(-300, 300)
ACCELERATION = finite(-3000, 3000)
TRAVEL_TIME = finite(0.01, 20)


# ---- helpers ------------------------------------------------------------------------------
def _scales(t1: float, q, v=0.0, a=0.0) -> tuple[float, float, float]:
    """Typical size of the terms that sum to q, v and a, for boundary values q, v, a over t1."""
    q, v, a = (float(np.max(np.abs(x))) for x in (q, v, a))
    q_scale = 1.0 + q + v * t1 + a * t1**2
    return q_scale, q_scale / t1, q_scale / t1**2


def assert_close(actual, expected, scale: float, what: str) -> None:
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=ATOL * scale, err_msg=what)


def poly_at(coefficients, t, derivative: int = 0) -> np.ndarray:
    """Independent check: numpy's own polynomial evaluation of one coefficient row."""
    return P.polyval(t, P.polyder(coefficients, derivative))


def quiet_plan(make):
    """Run a planning call with SmallMoveWarning silenced (sub-degree moves are dropped on purpose)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        return make()


def plan_or_reject(make):
    """The plan, or reject the example if the planner legitimately refuses it."""
    try:
        return quiet_plan(make)
    except (ml.MotorLimitError, ml.NoMotionError) as err:
        note(f"refused: {type(err).__name__}: {err}")
        assume(False)


def joint_vectors(joints: int, values: st.SearchStrategy[float]) -> st.SearchStrategy[list[float]]:
    return st.lists(values, min_size=joints, max_size=joints)


# ---- 1. boundary conditions of the profiles ------------------------------------------------
@st.composite
def cubic_boundaries(draw):
    n = draw(st.integers(1, 6))
    return dict(
        q0=draw(joint_vectors(n, ANGLE)),
        q1=draw(joint_vectors(n, ANGLE)),
        v0=draw(joint_vectors(n, VELOCITY)),
        v1=draw(joint_vectors(n, VELOCITY)),
        t1=draw(TRAVEL_TIME),
    )


@st.composite
def quintic_boundaries(draw):
    b = draw(cubic_boundaries())
    n = len(b["q0"])
    b["a0"] = draw(joint_vectors(n, ACCELERATION))
    b["a1"] = draw(joint_vectors(n, ACCELERATION))
    return b


@REPEATABLE
@given(cubic_boundaries())
def test_cubic_segment_meets_its_boundary_values(b):
    """A cubic segment starts at (q0, v0) and ends at (q1, v1) for any finite inputs."""
    seg = ml.cubic(**b)
    qs, vs, _ = _scales(b["t1"], b["q0"] + b["q1"], b["v0"] + b["v1"])
    start, end = seg.at(0.0), seg.at(b["t1"])
    assert_close(start.q, b["q0"], qs, "q(0) != q0")
    assert_close(end.q, b["q1"], qs, "q(t1) != q1")
    assert_close(start.v, b["v0"], vs, "v(0) != v0")
    assert_close(end.v, b["v1"], vs, "v(t1) != v1")


@REPEATABLE
@given(quintic_boundaries())
def test_quintic_segment_meets_its_boundary_values(b):
    """A quintic segment meets position, velocity and acceleration at both ends."""
    seg = ml.quintic(**b)
    qs, vs, as_ = _scales(b["t1"], b["q0"] + b["q1"], b["v0"] + b["v1"], b["a0"] + b["a1"])
    start, end = seg.at(0.0), seg.at(b["t1"])
    assert_close(start.q, b["q0"], qs, "q(0) != q0")
    assert_close(end.q, b["q1"], qs, "q(t1) != q1")
    assert_close(start.v, b["v0"], vs, "v(0) != v0")
    assert_close(end.v, b["v1"], vs, "v(t1) != v1")
    assert_close(start.a, b["a0"], as_, "a(0) != a0")
    assert_close(end.a, b["a1"], as_, "a(t1) != a1")


def broadcast_arrays(count: int, value_strategies):
    """`count` float arrays of mutually broadcastable shapes, drawn element-wise."""

    @st.composite
    def build(draw):
        shapes = draw(hnp.mutually_broadcastable_shapes(num_shapes=count, max_dims=3, max_side=3))
        arrays = [
            draw(hnp.arrays(np.float64, shape, elements=elements))
            for shape, elements in zip(shapes.input_shapes, value_strategies)
        ]
        return arrays, shapes.result_shape

    return build()


def check_coefficients(coefficients, names, arrays, result_shape, width):
    """Each broadcast element's polynomial meets its own boundary values at 0 and its own t1."""
    assert coefficients.shape == tuple(result_shape) + (width,)
    values = dict(zip(names, np.broadcast_arrays(*arrays)))
    for index in np.ndindex(*result_shape):
        c, t1 = coefficients[index], float(values["t1"][index])
        ends = {k: float(v[index]) for k, v in values.items()}
        qs, vs, as_ = _scales(t1, [ends["q0"], ends["q1"]], [ends["v0"], ends["v1"]],
                              [ends.get("a0", 0.0), ends.get("a1", 0.0)])
        where = f" at element {index}"
        assert_close(poly_at(c, 0.0), ends["q0"], qs, "q(0) != q0" + where)
        assert_close(poly_at(c, t1), ends["q1"], qs, "q(t1) != q1" + where)
        assert_close(poly_at(c, 0.0, 1), ends["v0"], vs, "v(0) != v0" + where)
        assert_close(poly_at(c, t1, 1), ends["v1"], vs, "v(t1) != v1" + where)
        if "a0" in ends:
            assert_close(poly_at(c, 0.0, 2), ends["a0"], as_, "a(0) != a0" + where)
            assert_close(poly_at(c, t1, 2), ends["a1"], as_, "a(t1) != a1" + where)


@REPEATABLE
@given(broadcast_arrays(5, [ANGLE, ANGLE, VELOCITY, VELOCITY, TRAVEL_TIME]))
def test_cubic_coefficients_broadcast_and_meet_boundaries(drawn):
    """cubic_coefficients broadcasts its arguments and every element's cubic meets its ends."""
    arrays, shape = drawn
    c = ml.cubic_coefficients(*arrays)
    check_coefficients(c, ("q0", "q1", "v0", "v1", "t1"), arrays, shape, 4)


@REPEATABLE
@given(broadcast_arrays(7, [ANGLE, ANGLE, VELOCITY, VELOCITY, ACCELERATION, ACCELERATION, TRAVEL_TIME]))
def test_quintic_coefficients_broadcast_and_meet_boundaries(drawn):
    """quintic_coefficients broadcasts its arguments and every element's quintic meets its ends."""
    arrays, shape = drawn
    c = ml.quintic_coefficients(*arrays)
    check_coefficients(c, ("q0", "q1", "v0", "v1", "a0", "a1", "t1"), arrays, shape, 6)


# ---- 2. planned moves on the RRR SCARA ---------------------------------------------------
def _scara_angle(joint: int) -> st.SearchStrategy[float]:
    lo, hi = SCARA_LIMITS[joint]
    return finite(lo, hi)


@st.composite
def scara_point(draw):
    return np.array([draw(_scara_angle(j)) for j in range(3)])


@st.composite
def scara_step(draw, at: np.ndarray, max_ratio: float):
    """The next point from `at`: joints move, rest or twitch (< 1°), with moving joints'
    distances within `max_ratio` of each other so that most moves are within the servo's reach;
    every joint stays inside its limits."""
    kinds = draw(st.lists(st.sampled_from(["move", "move", "rest", "tiny"]), min_size=3, max_size=3))
    if "move" not in kinds:
        kinds[draw(st.integers(0, 2))] = "move"
    base = draw(finite(1.0, 60.0))
    nxt = at.copy()
    for j, kind in enumerate(kinds):
        lo, hi = SCARA_LIMITS[j]
        if kind == "rest":
            continue
        if kind == "tiny":
            size = draw(finite(0.01, 0.99))
        else:
            size = min(base * draw(finite(1.0, max_ratio)), (hi - lo) / 2)
        sign = 1.0 if draw(st.booleans()) else -1.0
        if not lo <= at[j] + sign * size <= hi:
            sign = -sign  # the other way is always inside: size <= half the range
        nxt[j] = at[j] + sign * size
    return nxt


@st.composite
def scara_waypoints(draw, points: st.SearchStrategy[int], servo: str):
    """Waypoints (points, 3) inside the SCARA's limits; one example in four is unconstrained."""
    n = draw(points)
    if draw(st.integers(0, 3)) == 0:
        return np.array([draw(scara_point()) for _ in range(n)])
    max_ratio = 1.8 if "morobot" in servo else 12.0
    rows = [draw(scara_point())]
    for _ in range(n - 1):
        rows.append(draw(scara_step(rows[-1], max_ratio)))
    return np.array(rows)


@st.composite
def plan_requests(draw, points: st.SearchStrategy[int], per_joint_servos: bool = False):
    """Arguments for a plan: waypoints, profile, servo preset, t1 as a fraction of t1_max (or
    None) and boundary margin; with `per_joint_servos`, sometimes one preset per joint."""
    preset = st.sampled_from(["paper", "morobot"])
    mixed = per_joint_servos and draw(st.booleans())
    servo = draw(st.lists(preset, min_size=3, max_size=3)) if mixed else draw(preset)
    return dict(
        waypoints=draw(scara_waypoints(points, servo)),
        profile=draw(st.sampled_from(sorted(ml.profiles.PROFILES))),
        servo=servo,
        t1_fraction=draw(st.none() | st.floats(0.3, 1.0, exclude_min=True)),
        boundary_margin=draw(finite(0.0, 5.0)),
    )


def plan_ptp(req):
    """Plan a single move; t1 is the drawn fraction of t1_max (None: the default t1_max)."""
    start, goal = req["waypoints"][0], req["waypoints"][-1]
    kw = dict(profile=req["profile"], servo=req["servo"], boundary_margin=req["boundary_margin"])
    if req["t1_fraction"] is not None:
        kw["t1"] = req["t1_fraction"] * plan_or_reject(lambda: ml.t1_max(start, goal, servo=req["servo"]))
    return plan_or_reject(lambda: ml.ptp(start, goal, **kw))


def plan_continuous(req):
    """Plan through all waypoints; t1 is the drawn fraction of the summed segment t1,max."""
    kw = dict(profile=req["profile"], servo=req["servo"], boundary_margin=req["boundary_margin"])
    if req["t1_fraction"] is not None:
        longest = plan_or_reject(lambda: ml.continuous_ptp(req["waypoints"], **kw))
        kw["t1"] = req["t1_fraction"] * float(longest.t1_max.sum())
    return plan_or_reject(lambda: ml.continuous_ptp(req["waypoints"], **kw))


def rest_speed(req) -> float:
    return SERVOS[req["servo"]].v_min - req["boundary_margin"]


def assert_segments_join(traj, what: str) -> None:
    """Each segment starts where the previous one ended; velocity too where a joint keeps going."""
    for i in range(len(traj.segments) - 1):
        before, after = traj.segments[i], traj.segments[i + 1]
        end, begin = before.at(before.t1), after.at(0.0)
        qs, vs, _ = _scales(min(before.t1, after.t1), np.r_[end.q, begin.q], np.r_[end.v, begin.v])
        assert_close(begin.q, end.q, qs, f"{what}: position jumps at via point {i + 1}")
        d_before, d_after = np.sign(before.q1 - before.q0), np.sign(after.q1 - after.q0)
        through = (d_before == d_after) & (d_before != 0)
        assert_close(begin.v[through], end.v[through], vs,
                     f"{what}: velocity jumps at via point {i + 1} for joints {np.flatnonzero(through) + 1}")


@settings(REPEATABLE, max_examples=250)
@given(plan_requests(st.just(2)))
def test_ptp_reaches_goal_within_t1_max(req):
    """A planned PTP move ends at the goal (joints moving >= 1°), holds the others, leaves and
    arrives at the rest speed, and never takes longer than t1_max."""
    start, goal = req["waypoints"]
    traj = plan_ptp(req)
    moved = np.abs(goal - start) >= ml.MIN_STEP
    t1_max = ml.t1_max(start, goal, servo=req["servo"])
    assert traj.duration <= t1_max * (1 + 1e-9), f"duration {traj.duration} > t1_max {t1_max}"
    if req["t1_fraction"] is not None:
        assert np.isclose(traj.duration, req["t1_fraction"] * t1_max, rtol=1e-12)

    qs, vs, _ = _scales(traj.duration, np.r_[start, goal], [SERVOS[req["servo"]].v_max])
    begin, end = traj.at(0.0), traj.at(traj.duration)
    assert_close(end.q[moved], goal[moved], qs, "moving joints do not end at the goal")
    assert_close(end.q[~moved], start[~moved], qs, "joints moving < 1° do not hold their start")
    rest = np.sign(goal - start) * moved * rest_speed(req)
    assert_close(begin.v, rest, vs, "the move does not start at v_min - boundary_margin")
    assert_close(end.v, rest, vs, "the move does not stop at v_min - boundary_margin")


@settings(REPEATABLE, max_examples=250)
@given(plan_requests(st.integers(3, 5)))
def test_continuous_ptp_passes_via_points_and_joins(req):
    """A continuous move reaches every via point with its moving joints, ends within 1° of the
    goal (exactly for joints moving in the last segment), joins its segments continuously
    (velocity too where a joint keeps its direction), and keeps every segment within t1_max."""
    points = req["waypoints"]
    traj = plan_continuous(req)
    for i, seg in enumerate(traj.segments):
        limit = ml.t1_max(seg.q0, seg.q1, servo=req["servo"])
        assert seg.t1 <= limit * (1 + 1e-9), f"segment {i + 1}: t1 {seg.t1} > t1_max {limit}"
        reached = traj.at(traj.breaks[i + 1]).q
        moving = traj.moving[i]
        assert moving.any()
        qs, _, _ = _scales(seg.t1, np.r_[seg.q0, seg.q1])
        assert_close(reached[moving], points[i + 1][moving], qs, f"via point {i + 1} missed")
    assert traj.duration <= float(traj.t1_max.sum()) * (1 + 1e-9)
    final = traj.at(traj.duration).q
    assert np.all(np.abs(final - points[-1]) < ml.MIN_STEP), (final, points[-1])
    assert_segments_join(traj, "continuous_ptp")


# ---- 3. the velocity floor in the schedule --------------------------------------------------
@settings(REPEATABLE, max_examples=400)
@given(
    req=plan_requests(st.integers(2, 4), per_joint_servos=True),
    slots=st.integers(1, 30),
    sampling=st.sampled_from(["midpoint", "start", "end"]),
)
def test_schedule_never_commands_below_v_min_or_in_the_dead_band(req, slots, sampling):
    """Every slot of a moving joint commands at least v_min in the joint's direction, as a PWM
    between 8 and pwm_max; joints that do not move get exactly PWM 0 and velocity 0. (Servos may
    differ per joint: each joint is held to its own servo's v_min and PWM range.)"""
    traj = plan_ptp(req) if len(req["waypoints"]) == 2 else plan_continuous(req)
    sched = ml.schedule(traj, slots=slots, sampling=sampling)
    assert sched.pwm.shape == (slots * len(traj.segments), 3)
    moving = traj.moving[sched.segment]
    direction = np.stack([np.sign(s.q1 - s.q0) for s in traj.segments])[sched.segment]
    for j, servo in enumerate(traj.servos):
        m, v, pwm = moving[:, j], sched.velocity[:, j], sched.pwm[:, j]
        label = f"joint {j + 1} ({servo.name})"
        assert np.all(np.abs(v[m]) >= servo.v_min), f"{label}: |v| < v_min in rows {np.flatnonzero(m & (np.abs(v) < servo.v_min))}"
        assert np.all(np.sign(v[m]) == direction[m, j]), f"{label}: velocity against the direction of travel"
        assert np.all(np.sign(pwm[m]) == direction[m, j]), f"{label}: PWM against the direction of travel"
        assert np.all(np.abs(pwm[m]) >= servo.pwm_min), f"{label}: |PWM| < {servo.pwm_min}: {pwm[m]}"
        assert np.all(np.abs(pwm[m]) <= servo.pwm_max), f"{label}: |PWM| > {servo.pwm_max}: {pwm[m]}"
        assert not servo.in_dead_band(pwm).any(), f"{label}: PWM in the dead band: {pwm}"
        assert np.all(pwm[~m] == 0) and np.all(v[~m] == 0.0), f"{label}: a resting joint is commanded"


# ---- 4. servo conversions ------------------------------------------------------------------
PRESET = st.sampled_from(sorted(SERVOS))


@st.composite
def floor_velocities(draw):
    """A preset and a velocity with v_min <= |v| <= v_max, either sign."""
    servo = SERVOS[draw(PRESET)]
    speed = draw(finite(servo.v_min, servo.v_max))
    return servo, speed if draw(st.booleans()) else -speed


@settings(REPEATABLE, max_examples=300)
@given(floor_velocities())
def test_to_pwm_lifts_every_runnable_velocity_out_of_the_dead_band(drawn):
    """Every velocity between v_min and v_max becomes a PWM of at least 8 with the velocity's sign."""
    servo, v = drawn
    pwm = int(servo.to_pwm(v))
    assert abs(pwm) >= servo.pwm_min and abs(pwm) <= servo.pwm_max, pwm
    assert np.sign(pwm) == np.sign(v), pwm


@st.composite
def velocity_pairs(draw):
    """A preset and two velocities a <= b anywhere in [-v_max, v_max]."""
    servo = SERVOS[draw(PRESET)]
    a, b = sorted(draw(st.lists(finite(-servo.v_max, servo.v_max), min_size=2, max_size=2)))
    return servo, a, b


@settings(REPEATABLE, max_examples=300)
@given(velocity_pairs())
def test_to_pwm_is_monotone_in_velocity(drawn):
    """A faster velocity (in the signed sense) never gets a smaller PWM."""
    servo, a, b = drawn
    pa, pb = (int(p) for p in servo.to_pwm([a, b]))
    assert pa <= pb, f"servo {servo.name!r}: to_pwm({a!r}) = {pa} > to_pwm({b!r}) = {pb}"


def test_to_pwm_of_zero_is_zero():
    """Standing still is PWM 0 for both presets (and for -0.0)."""
    for servo in SERVOS.values():
        assert servo.to_pwm(0.0) == 0 and servo.to_pwm(-0.0) == 0
        assert servo.to_pwm([0.0, 0.0]).tolist() == [0, 0]


@st.composite
def calibration_data(draw):
    """Measurements on a known forward and reverse line, with at most `noise` °/s error."""
    noise = 1e-3
    lines = {}
    pwm, velocity = [], []
    for sign in (1, -1):
        slope, intercept = draw(finite(2.0, 6.0)), draw(finite(-10.0, 10.0))
        p = np.array(draw(st.lists(st.integers(8, 255), min_size=3, max_size=15, unique=True)), float) * sign
        e = np.array(draw(st.lists(finite(-noise, noise), min_size=p.size, max_size=p.size)))
        lines[sign] = (slope, intercept, p, e)
        pwm.extend(p)
        velocity.extend(slope * p + intercept + e)
    return lines, pwm, velocity


def least_squares_bounds(p: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """Exact worst-case error of a fitted slope and intercept under errors as large as |e|."""
    dev = p - p.mean()
    eps = float(np.max(np.abs(e)))
    slope_err = eps * np.abs(dev).sum() / (dev**2).sum()
    return slope_err, eps + slope_err * abs(p.mean())


@REPEATABLE
@given(calibration_data())
def test_servo_fit_recovers_known_lines(drawn):
    """Servo.fit on points of a known line plus small noise recovers its slope and intercept."""
    lines, pwm, velocity = drawn
    servo = ml.Servo.fit(pwm, velocity)
    for sign, fitted in ((1, servo.forward), (-1, servo.reverse)):
        slope, intercept, p, e = lines[sign]
        slope_err, intercept_err = least_squares_bounds(p, e)
        direction = "forward" if sign > 0 else "reverse"
        assert abs(fitted.slope - slope) <= slope_err + 1e-9, f"{direction} slope {fitted.slope} vs {slope}"
        assert abs(fitted.intercept - intercept) <= intercept_err + 1e-7, (
            f"{direction} intercept {fitted.intercept} vs {intercept}"
        )
