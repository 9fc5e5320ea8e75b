"""Answers to every exercise written for the tests (not the solutions' code): for each exercise
a right answer, and answers that are right but for one rule of the prompt, each named with the
rule it breaks. tests/test_exercises.py checks that each such answer fails the visible case of
its rule; tests/test_exercise_rules.py that it fails every hidden category of its rule at every
seed, and that the right answers pass everything."""

import numpy as np

import morolab as ml
from morolab.grading import EXERCISES

V_MIN, VB = ml.PAPER.v_min, ml.PAPER.v_min - ml.BOUNDARY_MARGIN
A, B, C = 47.0, 92.9, 70.52  # the RRR SCARA's links (mm), as E4 gives them
ROBOT = ml.robot("rrr-scara")
SERVO = EXERCISES["pwm"].parameters.default
MOVE = EXERCISES["t1-for-peak"].parameters.default
MEASURED = EXERCISES["fit-line"].parameters.default
SYNC_LINE = EXERCISES["sync-v-min"].parameters.default


# ---- E1 ----------------------------------------------------------------------------------------
def _cubic(q0, q1, v0, v1, t1, c0=None):
    dq = q1 - q0
    return [q0 if c0 is None else c0, v0, (3 * dq - (2 * v0 + v1) * t1) / t1**2, (-2 * dq + (v0 + v1) * t1) / t1**3]


def cubic_coefficients(c0_is_q0=True):
    return lambda q0, q1, v0, v1, t1: _cubic(q0, q1, v0, v1, t1, None if c0_is_q0 else 0.0)


def cubic_peak(vertex_anywhere=False, signed=False, compare=True, guard=True):
    """``compare`` False: a vertex inside the move is taken as the peak without comparing it with
    the ends; ``guard`` False: the vertex found by dividing by 3 c3 even where c3 = 0."""

    def peak(q0, q1, v0, v1, t1):
        _, c1, c2, c3 = (float(c) for c in _cubic(q0, q1, v0, v1, t1))
        speed = lambda t: c1 + 2 * c2 * t + 3 * c3 * t**2
        times = [0.0, t1]
        if c3 != 0 or not guard:
            vertex = -c2 / (3 * c3)
            if 0 < vertex < t1 and not compare:
                return [abs(speed(vertex)), vertex]
            if vertex_anywhere or 0 < vertex < t1:
                times.append(vertex)
        speeds = [speed(t) for t in times]
        i = int(np.argmax(speeds if signed else np.abs(speeds)))
        return [float(speeds[i] if signed else abs(speeds[i])), float(times[i])]

    return peak


def t1_max(use_abs=True, one_degree=True, shortest=True):
    def t1(start, goal, v_min):
        d = np.subtract(goal, start, dtype=float)
        d = np.abs(d) if use_abs else d
        moving = d[np.abs(d) >= 1.0] if one_degree else d
        return float((moving.min() if shortest else moving.max()) / v_min)

    return t1


# ---- E2 ----------------------------------------------------------------------------------------
def velocity_to_pwm(servo=SERVO, floor=True, mirror=True, zero=True, rounding=True):
    def pwm_of(v):
        if v == 0 and zero:
            return 0
        intercept = servo["intercept"] if mirror or v > 0 else -servo["intercept"]
        line = max((abs(v) - intercept) / servo["slope"], 0.0)
        pwm = int(np.floor(line + 0.5) if rounding else np.floor(line))
        if floor and abs(v) >= servo["v_min"] or not zero:
            pwm = max(pwm, 8)
        return pwm if v > 0 else -pwm

    return pwm_of


def via_velocity(zero_has_sign=False, always_mean=False, mean=True):
    def via(d_k, d_k1):
        same = d_k * d_k1 >= 0 if zero_has_sign else d_k * d_k1 > 0
        if always_mean or same:
            return 0.5 * (d_k + d_k1) if mean else max(d_k, d_k1, key=abs)
        return 0.0

    return via


def line_points(count=lambda x: int(np.floor(x + 1e-9)), to_the_goal=True):
    def line(start, goal, resolution):
        a, b = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        n = max(1, count(np.linalg.norm(b - a) / resolution))
        return a + (np.arange(n + 1) / (n if to_the_goal else n + 1))[:, None] * (b - a)

    return line


# ---- E3 ----------------------------------------------------------------------------------------
def quintic_coefficients(accelerations=True, v1_factor=14):
    """eq 10-15 solved (the closed form sympy gives); ``accelerations`` False: as if a0 = a1 = 0;
    ``v1_factor`` other than 14: a slip in c4."""

    def quintic(q0, q1, v0, v1, a0, a1, t1):
        a0, a1 = (a0, a1) if accelerations else (0.0, 0.0)
        t = t1
        return [q0, v0, a0 / 2,
                -(3 * a0 * t**2 - a1 * t**2 + 20 * q0 - 20 * q1 + 12 * t * v0 + 8 * t * v1) / (2 * t**3),
                (3 * a0 * t**2 - 2 * a1 * t**2 + 30 * q0 - 30 * q1 + 16 * t * v0 + v1_factor * t * v1) / (2 * t**4),
                -(a0 * t**2 - a1 * t**2 + 12 * q0 - 12 * q1 + 6 * t * v0 + 6 * t * v1) / (2 * t**5)]

    return quintic


def quintic_peak_acceleration(zeros=True, inside=True, at_t1=True, guard=True, size=True):
    """The ends and the jerk's real zeros; ``zeros`` False takes the ends alone, ``inside`` False
    keeps zeros outside the move, ``at_t1`` False forgets the end t1, ``guard`` False takes the
    quadratic formula even where c5 = 0."""

    def peak(q0, q1, v0, v1, a0, a1, t1):
        c = [float(x) for x in quintic_coefficients()(q0, q1, v0, v1, a0, a1, t1)]
        acceleration = lambda t: 2 * c[2] + 6 * c[3] * t + 12 * c[4] * t**2 + 20 * c[5] * t**3
        qa, qb, qc = 60 * c[5], 24 * c[4], 6 * c[3]  # the jerk qa t² + qb t + qc
        if qa == 0 and guard:
            roots = [-qc / qb] if qb != 0 else []
        else:
            disc = qb**2 - 4 * qa * qc
            roots = [(-qb + s * disc**0.5) / (2 * qa) for s in (1, -1)] if disc >= 0 else []
        times = [0.0] + [t1] * at_t1 + [z for z in roots if (not inside or 0 < z < t1) and zeros]
        values = [acceleration(t) for t in times]
        i = int(np.argmax(np.abs(values) if size else values))
        return [float(abs(values[i]) if size else values[i]), float(times[i])]

    return peak


# ---- E4 ----------------------------------------------------------------------------------------
def scara_ik(wrap=True, elbow=1.0, m2_turn=0.0):
    def ik(x, y, rot_z):
        xw, yw = x - A, y
        r2 = xw**2 + yw**2
        theta2 = elbow * np.arccos(np.clip((r2 - B**2 - C**2) / (2 * B * C), -1.0, 1.0))
        theta1 = np.arctan2(yw, xw) - np.arctan2(C * np.sin(theta2), B + C * np.cos(theta2))
        theta3 = theta1 + theta2 - np.radians(rot_z)
        turn = (lambda deg: (deg + 180.0) % 360.0 - 180.0) if wrap else (lambda deg: deg)
        return [turn(-np.degrees(theta1)), np.degrees(theta2) + m2_turn, turn(np.degrees(theta3))]

    return ik


# ---- E7 ----------------------------------------------------------------------------------------
FACTORS = {"cubic": (1.5, 0.5), "quintic": (15 / 8, 7 / 8)}


def peak_speed(boundary=VB, use_abs=True, factors=None, longest=True):
    def peak(start, goal, t1, profile):
        d = np.subtract(goal, start, dtype=float)
        d = np.abs(d) if use_abs else d
        f, g = (factors or FACTORS)[profile]
        moving = d[np.abs(d) >= 1]
        return float(f * (moving.max() if longest else moving.min()) / t1 - g * boundary)

    return peak


def t1_for_peak(cap=True, one_degree=True, factors=None, use_abs=True, limit=True):
    """``limit`` False: t1,max alone, whatever the limit and the profile."""

    def t1(start, goal, v_peak, profile):
        d = np.subtract(goal, start, dtype=float)
        d = np.abs(d) if use_abs else d
        moving = d[np.abs(d) >= 1.0] if one_degree else d
        f, g = (factors or FACTORS)[profile]
        best = f * moving.max() / (v_peak + g * VB) if limit else np.inf
        return float(min(best, moving.min() / V_MIN) if cap else best)

    return t1


# ---- E8 ----------------------------------------------------------------------------------------
def read_schedule(degree=None, from_samples=False, direction=None, by_steps=False):
    """The solution's reading; ``degree`` fixed, the boundary speed read off the first sample
    (``from_samples``), the floor's direction fixed (``direction`` +1), or k counted by the steps
    the staircase shows (``by_steps``)."""

    def read(t1, times, planned, commanded):
        times, planned, commanded = (np.asarray(x, dtype=float) for x in (times, planned, commanded))
        s = times / t1
        fits = {d: np.polynomial.Polynomial.fit(s, planned, d - 1) for d in (3, 5)}
        found = 3 if np.abs(fits[3](s) - planned).max() <= 1e-6 * np.abs(planned).max() else 5
        curve = fits[found]
        boundary = abs(float(planned[0] if from_samples else curve(0.0)))
        way = direction or np.sign(planned.sum())
        if by_steps:
            return [degree or found, boundary, int(1 + np.count_nonzero(np.diff(commanded)))]
        for k in range(1, 61):
            wanted = curve((np.floor(s * k) + 0.5) / k)
            wanted = np.where(way * wanted < V_MIN, way * V_MIN, wanted)
            if np.allclose(wanted, commanded, rtol=0, atol=1e-6):
                return [degree or found, boundary, k]
        return [degree or found, boundary, 0]

    return read


# ---- E9 ----------------------------------------------------------------------------------------
def sync_v_min(hold=True, pass_over=True, use_abs=True, resolution=None):
    def v_min(start, goal, v_limit, res):
        path, poses = ml.line_poses(ROBOT, start, goal, resolution=resolution or res)
        q = ROBOT.ik_path(poses)
        at, ratios = q[0].copy(), []
        for point in q[1:]:
            step = np.abs(point - at) if use_abs else point - at
            moving = step >= 1.0 if hold else np.abs(step) > 0
            if not moving.any() and pass_over:
                continue
            ratios.append(np.abs(step[moving]).min() / np.abs(step[moving]).max())
            at = np.where(moving, point, at)
        return float(v_limit * min(ratios))

    return v_min


# ---- E10 ---------------------------------------------------------------------------------------
def slot_velocities(floor=True, offset=None, floor_sign=None, vb=VB):
    def slots(q0, q1, t1, k, sampled):
        direction = np.sign(q1 - q0)
        _, c1, c2, c3 = _cubic(q0, q1, direction * vb, direction * vb, t1)
        t = (np.arange(k) + (sampled if offset is None else offset)) * t1 / k
        v = c1 + 2 * c2 * t + 3 * c3 * t**2
        way = direction if floor_sign is None else floor_sign
        return np.where(way * v < V_MIN, way * V_MIN, v) if floor else v

    return slots


def choose_slots(none=100, offset=None, signed=True, fewest=True, commands=slot_velocities()):
    def choose(q0, q1, t1, sampled, tolerance):
        fit = [k for k in range(1, 101) if abs(commands(q0, q1, t1, k, sampled if offset is None else offset).sum()
                                               * t1 / k - ((q1 - q0) if signed else abs(q1 - q0))) <= tolerance]
        return (fit[0] if fewest else fit[-1]) if fit else none

    return choose


# ---- E11 ---------------------------------------------------------------------------------------
def fit_line(keep=lambda p: p >= 8, least_squares=True):
    def fit(pwm, velocity):
        p, v = np.asarray(pwm, dtype=float), np.asarray(velocity, dtype=float)
        p, v = p[keep(p)], v[keep(p)]
        if not least_squares:  # through the lowest and the highest measurement
            lo, hi = np.argmin(p), np.argmax(p)
            slope = (v[hi] - v[lo]) / (p[hi] - p[lo])
            return [float(slope), float(v[lo] - slope * p[lo])]
        return [float(x) for x in np.polyfit(p, v, 1)]

    return fit


def trusted_from(every=True, none=256, forward=True):
    def trusted(pwm, velocity, tolerance):
        slope, intercept = fit_line(keep=(lambda p: p >= 8) if forward else (lambda p: np.abs(p) >= 8))(pwm, velocity)
        p, v = np.asarray(pwm, dtype=float), np.asarray(velocity, dtype=float)
        keep = p >= 8 if forward else np.abs(p) >= 8
        p, v = p[keep], v[keep]
        off = np.abs(slope * p + intercept - v) > tolerance
        for candidate in np.sort(p):
            if not (off[p >= candidate].any() if every else off[p == candidate].any()):
                return int(candidate)
        return none

    return trusted


# ---- E12 ---------------------------------------------------------------------------------------
def trapezoid_velocity(boundary=True, signed=True, ramp_share=None, triangle=True):
    """``ramp_share`` the ramps' share of t1 (the rule's 1 - 1/r where None); ``triangle`` False: a
    triangle (r = 2) taken as standing at ``vb``."""

    def trapezoid(q0, q1, vb, t1, r, times):
        t, way = np.asarray(times, dtype=float), (1.0 if q1 >= q0 or not signed else -1.0)
        if r == 2 and not triangle:
            return way * np.full(t.shape, float(vb))
        ramp = (1 - 1 / r if ramp_share is None else ramp_share(r)) * t1
        cruise = vb + r * (abs(q1 - q0) / t1 - vb) if boundary else r * abs(q1 - q0) / t1
        up, down = vb + (cruise - vb) * t / ramp, vb + (cruise - vb) * (t1 - t) / ramp
        return way * np.minimum(np.minimum(up, down), cruise)

    return trapezoid


def floor_distance(along=True, shapes=True, vb=VB, sampled=0.5):
    def floor(q0, q1, t1, k, profile):
        way = 1.0 if q1 >= q0 else -1.0
        mid = (np.arange(k) + sampled) * t1 / k
        if profile == "trapezoid" and shapes:
            planned = trapezoid_velocity()(q0, q1, VB, t1, 1.5, mid)
        else:
            _, c1, c2, c3 = _cubic(q0, q1, way * vb, way * vb, t1)
            planned = c1 + 2 * c2 * mid + 3 * c3 * mid**2
        commanded = np.where(way * planned < V_MIN, way * V_MIN, planned)
        return float((way if along else 1.0) * (commanded - planned).sum() * t1 / k)

    return floor


#: A right answer to each exercise graded by its cases (E5's is the solution's, on the simulator),
#: with the parameters its check is given.
RIGHT = {
    "cubic": (cubic_coefficients(), None), "cubic-peak": (cubic_peak(), None), "t1-max": (t1_max(), None),
    "pwm": (velocity_to_pwm(), SERVO), "via": (via_velocity(), None), "line": (line_points(), None),
    "quintic": (quintic_coefficients(), None), "quintic-acceleration": (quintic_peak_acceleration(), None),
    "scara-ik": (scara_ik(), None), "peak-speed": (peak_speed(), None), "t1-for-peak": (t1_for_peak(), MOVE),
    "read-schedule": (read_schedule(), None), "sync-v-min": (sync_v_min(), SYNC_LINE),
    "slot-velocities": (slot_velocities(), None), "choose-slots": (choose_slots(), None),
    "fit-line": (fit_line(), MEASURED), "trusted-from": (trusted_from(), MEASURED),
    "trapezoid-velocity": (trapezoid_velocity(), None), "floor-distance": (floor_distance(), None),
}

#: Answers right but for one rule, and the rule each breaks: each fails the visible case of that
#: rule and every hidden category of it, at every seed.
BREAKS_ONE_RULE = [
    ("cubic", cubic_coefficients(c0_is_q0=False), None, "c0 is q0"),
    ("cubic-peak", cubic_peak(vertex_anywhere=True), None, "inside the move"),
    ("cubic-peak", cubic_peak(compare=False), None, "the vertex or an end"),
    ("cubic-peak", cubic_peak(guard=False), None, "c3 = 0"),
    ("cubic-peak", cubic_peak(signed=True), None, "backwards"),
    ("t1-max", t1_max(use_abs=False), None, "backwards"),
    ("t1-max", t1_max(one_degree=False), None, "less than 1°"),
    ("t1-max", t1_max(shortest=False), None, "the shortest move"),
    ("pwm", velocity_to_pwm(floor=False), SERVO, "never below 8"),
    ("pwm", velocity_to_pwm(mirror=False), SERVO, "the mirror line"),
    ("pwm", velocity_to_pwm(zero=False), SERVO, "0 for 0"),
    ("pwm", velocity_to_pwm(rounding=False), SERVO, "the rounded line"),
    ("via", via_velocity(always_mean=True), None, "change of sign"),
    ("via", via_velocity(zero_has_sign=True), None, "resting"),
    ("via", via_velocity(mean=False), None, "same sign"),
    ("line", line_points(count=lambda x: int(round(x))), None, "rounded down"),
    ("line", line_points(count=lambda x: int(np.floor(x - 1e-9))), None, "exact lengths"),
    ("line", line_points(to_the_goal=False), None, "eq 20-21"),
    ("quintic", quintic_coefficients(accelerations=False), None, "accelerations"),
    ("quintic", quintic_coefficients(v1_factor=16), None, "eq 10-15"),
    ("quintic-acceleration", quintic_peak_acceleration(zeros=False), None, "the jerk's zeros"),
    ("quintic-acceleration", quintic_peak_acceleration(inside=False), None, "inside the move"),
    ("quintic-acceleration", quintic_peak_acceleration(at_t1=False), None, "at an end"),
    ("quintic-acceleration", quintic_peak_acceleration(guard=False), None, "c5 = 0"),
    ("quintic-acceleration", quintic_peak_acceleration(size=False), None, "backwards"),
    ("scara-ik", scara_ik(wrap=False), None, "wrapped angles"),
    ("scara-ik", scara_ik(m2_turn=-360.0), None, "the library's branch"),
    ("scara-ik", scara_ik(elbow=-1.0), None, "the library's branch"),
    ("peak-speed", peak_speed(boundary=0.0), None, "the boundary speed"),
    ("peak-speed", peak_speed(use_abs=False), None, "backwards"),
    ("peak-speed", peak_speed(factors={"cubic": (1.5, 0.5), "quintic": (1.5, 0.5)}), None, "the quintic"),
    ("peak-speed", peak_speed(longest=False), None, "the longest move"),
    ("t1-for-peak", t1_for_peak(cap=False), MOVE, "at most t1,max"),
    ("t1-for-peak", t1_for_peak(one_degree=False), MOVE, "less than 1°"),
    ("t1-for-peak", t1_for_peak(factors={"cubic": (1.5, 0.5), "quintic": (1.5, 0.5)}), MOVE, "the quintic"),
    ("t1-for-peak", t1_for_peak(use_abs=False), MOVE, "backwards"),
    ("t1-for-peak", t1_for_peak(limit=False), MOVE, "within the limit"),
    ("read-schedule", read_schedule(degree=3), None, "the degree"),
    ("read-schedule", read_schedule(from_samples=True), None, "the boundary speed"),
    ("read-schedule", read_schedule(direction=1.0), None, "backwards"),
    ("read-schedule", read_schedule(by_steps=True), None, "the slots"),
    ("sync-v-min", sync_v_min(hold=False), SYNC_LINE, "less than 1°"),
    ("sync-v-min", sync_v_min(pass_over=False), SYNC_LINE, "passed over"),
    ("sync-v-min", sync_v_min(use_abs=False), SYNC_LINE, "backwards"),
    ("sync-v-min", sync_v_min(resolution=5.0), SYNC_LINE, "the resolution"),
    ("slot-velocities", slot_velocities(floor=False), None, "the floor"),
    ("slot-velocities", slot_velocities(offset=0.5), None, "the sampling instant"),
    ("slot-velocities", slot_velocities(floor_sign=1.0), None, "backwards"),
    ("slot-velocities", slot_velocities(vb=0.0), None, "the cubic"),
    ("choose-slots", choose_slots(none=0), None, "none: 100"),
    ("choose-slots", choose_slots(offset=0.5), None, "the sampling instant"),
    ("choose-slots", choose_slots(signed=False), None, "backwards"),
    ("choose-slots", choose_slots(fewest=False), None, "the fewest"),
    ("fit-line", fit_line(keep=lambda p: p >= 0), MEASURED, "the dead band"),
    ("fit-line", fit_line(keep=lambda p: np.abs(p) >= 8), MEASURED, "forward only"),
    ("fit-line", fit_line(least_squares=False), MEASURED, "least squares"),
    ("trusted-from", trusted_from(every=False), MEASURED, "every measurement from there up"),
    ("trusted-from", trusted_from(none=0), MEASURED, "none: 256"),
    ("trusted-from", trusted_from(forward=False), MEASURED, "forward only"),
    ("trapezoid-velocity", trapezoid_velocity(boundary=False), None, "the cruise"),
    ("trapezoid-velocity", trapezoid_velocity(signed=False), None, "backwards"),
    ("trapezoid-velocity", trapezoid_velocity(ramp_share=lambda r: 1 / r), None, "the ramps"),
    ("trapezoid-velocity", trapezoid_velocity(triangle=False), None, "triangle"),
    ("floor-distance", floor_distance(along=False), None, "backwards"),
    ("floor-distance", floor_distance(shapes=False), None, "trapezoid"),
    ("floor-distance", floor_distance(vb=0.0), None, "cubic"),
    ("floor-distance", floor_distance(sampled=0.0), None, "the floor"),
]


# ---- E5 ----------------------------------------------------------------------------------------
#: A first attempt at E5's stepping line, as a student's cell holds it: every joint at the floor
#: towards the next point, all stopped when the longest arrives. It earns part of each criterion
#: (the README gives its score); tests run it in the kernel and in a hand-in alike.
FIRST_STEPPING_ATTEMPT = '''def stepping_line(backend, targets, floor_pwm, lead):
    targets, floor = np.asarray(targets, dtype=float), np.asarray(floor_pwm)
    for target in targets[1:]:
        way = target - backend.angles()
        longest = int(np.argmax(np.abs(way)))
        if abs(way[longest]) < 1:
            continue
        backend.send((np.sign(way) * floor).astype(int))
        while backend.now() < 50 and np.sign(way[longest]) * (target[longest] - backend.angles()[longest]) > 0:
            backend.wait(0.01)
        backend.send([0] * len(floor))
    backend.wait(0.3)'''


def first_stepping_attempt():
    """:data:`FIRST_STEPPING_ATTEMPT` as a function."""
    space = {"np": np}
    exec(FIRST_STEPPING_ATTEMPT, space)
    return space["stepping_line"]
