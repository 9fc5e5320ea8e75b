"""The lessons' checked questions (:func:`morolab.question`), lesson by lesson.

Each expected value is computed from the package (the planner, the robots, the simulator), so a
question and the lesson that asks it always agree. Where the simulator decides an answer, the
question says so: it is the model's answer, not a fact about a real servo.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import replace

import numpy as np

from ..errors import MorolabError, SmallMoveWarning
from ..motor import PAPER, TABLE_1
from ..planner import continuous_ptp, line_points, linear, ptp, schedule, t1_max, via_velocities
from ..profiles import cubic_coefficients
from ..profiles.cubic import cubic
from ..profiles.quintic import quintic
from ..robots import robot
from ..sim import ServoDynamics, SimBackend
from .questions import Mistake, Question, register

__all__ = ["LINE_RESOLUTIONS", "TABLE_2_MOVES"]


def _t1_fig12() -> float:
    return t1_max([0, 0, 0], [53, 18, 30])


register(
    Question(
        "L0.1", "t1,max of the move (53°, 18°, 30°)", _t1_fig12, unit="s", tol=0.001,
        mistakes=(Mistake(53 / 27.59, "that is joint 1's distance over v_min: the joint with the shortest way sets "
                                      "the clock, not the longest."),
                  Mistake(30 / 27.59, "that is joint 3's distance over v_min: which joint has the shortest way?"),
                  Mistake(27.59 / 18, "eq 16 divides the distance by the speed, not the speed by the distance.")),
        hint="eq 16: the smallest of the three distances, divided by v_min = 27.59 °/s.",
        why=lambda t1: (f"Joint 2 has the shortest way, 18°, and may not run slower than 27.59 °/s: "
                        f"18 / 27.59 = {t1:.3f} s."),
    ),
)


def _true_speed_for(v: float) -> float:
    return float(ServoDynamics().steady_speed(PAPER.to_pwm(v)))


register(
    Question(
        "L1.1", "v_min for all three motors", lambda: TABLE_1[3]["velocity"], unit="°/s", tol=0.005,
        mistakes=(Mistake(26.0, "that is motor 1, the slowest at PWM 8. Plan a joint at 26 °/s and motor 3 "
                                "could not follow: at PWM 8 it already runs 27.59 °/s, and less PWM does not turn."),
                  Mistake((26.0 + 27.37 + 27.59) / 3, "that is the mean of the three; the paper takes one motor's."),
                  Mistake(27.37, "that is motor 2's PWM-8 speed. Plan a joint at 27.37 °/s and motor 3 could not "
                                 "follow: at PWM 8 it already runs 27.59 °/s, and less PWM does not turn."),
                  Mistake(4.6, "that is in rpm; the answer wants °/s (1 rpm = 6 °/s).")),
        hint="PWM 8 is the slowest command that turns a motor, so each motor's PWM-8 speed is the slowest it can "
             "go. Which speed can every motor reach?",
        why="Motor 3, 50° in 1812 ms = 27.59 °/s. PWM 8 is the slowest command that turns, so each motor's "
            "PWM-8 speed is the slowest it can go: at 27.59 °/s every motor can follow (motors 1 and 2 a little "
            "slower at PWM 8), at anything less motor 3 cannot.",
    ),
    Question(
        "L1.2", "the PWM eq 17 gives for v_min", lambda: PAPER.forward.pwm(PAPER.v_min), tol=0.05,
        mistakes=(Mistake(8, "8 is the smallest PWM that turns the motor, not what eq 17 gives: put 27.59 into "
                             "x = (y - 8.974) / 3.5096."),
                  Mistake(3.5096 * 27.59 + 8.974, "that is eq 17 the wrong way round: it treats 27.59 as a PWM.")),
        hint="x = (y - 8.974) / 3.5096 with y = 27.59 °/s.",
        why=lambda x: (f"(27.59 - 8.974) / 3.5096 = {x:.2f}: inside the dead band, so a motor sent PWM 5 would "
                       "not turn."),
    ),
    Question(
        "L1.3", "the speed the simulated motor 3 runs at when asked for 35 °/s", lambda: _true_speed_for(35.0),
        unit="°/s", tol=0.05,
        mistakes=(Mistake(35.0, "to_pwm sends PWM 8 for every speed from 27.59 up to 38.81 °/s: the motor runs at "
                                "its PWM-8 speed, not at the speed asked for."),
                  Mistake(37.05, "that is eq 17's speed at PWM 8; the simulated motor runs at Table 1's PWM-8 speed.")),
        hint="Which PWM does to_pwm send for 35 °/s? And how fast does the model run at that PWM (Table 1)?",
        why=lambda v: (f"35 °/s is below eq 17's {PAPER.forward.velocity(8):.2f} at PWM 8, so to_pwm sends PWM 8, "
                       f"which the model runs at motor 3's Table 1 speed, {v:.2f} °/s. That PWM 8 runs at Table 1's "
                       "speed is measured; how the curve bends above it is the model's assumption."),
    ),
)


def _rrr():
    return robot("rrr-scara")


_POSE_1A = (161.37, -113.63, 0.0)


register(
    Question(
        "L1a.1", "the tool's [x, y] at servo angles (0, 90, 0)", lambda: _rrr().fk([0, 90, 0])[:2], unit="mm",
        tol=0.05, size=2, parts=("x", "y"),
        mistakes=(Mistake(lambda want: (want[0], -want[1]), "the sign of y: θ2 = +m2 turns the second link "
                                                            "counter-clockwise, towards +y."),
                  Mistake(lambda want: (want[0] - _rrr().a, want[1]), "x counts from the base: axis 1 is a = 47 mm "
                                                                       "ahead of it."),
                  Mistake(lambda want: _rrr().fk([0, 0, 0])[:2], "that is the stretched arm at (0, 0, 0): the elbow "
                                                                 "turns link c by 90°.")),
        hint="x = a + b cos θ1 + c cos(θ1 + θ2), y = b sin θ1 + c sin(θ1 + θ2) with θ1 = 0 and θ2 = 90°.",
        why=lambda want: (f"With θ1 = 0 link b points along +x to x = a + b = {want[0]:.2f} mm; link c then points "
                          f"along +y: ({want[0]:.2f}, {want[1]:.2f}) mm."),
    ),
    Question(
        "L1a.2", "r, the tool's distance from axis 1", lambda: math.hypot(_POSE_1A[0] - _rrr().a, _POSE_1A[1]),
        unit="mm", tol=0.05,
        mistakes=(Mistake(math.hypot(*_POSE_1A[:2]), "that is the distance from the base; measure from axis 1, "
                                                     "a = 47 mm further along x."),),
        hint="x_w = x - a, y_w = y; r = sqrt(x_w² + y_w²).",
        why=lambda r: (f"x_w = {_POSE_1A[0] - _rrr().a:.2f} mm, y_w = {_POSE_1A[1]:.2f} mm, so r = {r:.2f} mm: "
                       f"inside the reach {abs(_rrr().b - _rrr().c):.2f} .. {_rrr().b + _rrr().c:.2f} mm, barely."),
    ),
    Question(
        "L1a.3", "the servo angles on the elbow-negative branch", lambda: _rrr().ik(_POSE_1A, branch="negative"),
        unit="°", tol=0.05, size=3,
        mistakes=(Mistake(lambda want: _rrr().ik(_POSE_1A, branch="positive"),
                          "those are the library's (elbow-positive) angles, the ones printed above."),
                  Mistake(lambda want: (53.0, -19.0, -34.0),
                          "with the elbow bent the other way the shoulder must turn too: θ1 changes, and "
                          "θ3 = θ1 + θ2 - rotZ with it.")),
        hint="Use -θ2 in θ1 = atan2(y_w, x_w) - atan2(c sin θ2, b + c cos θ2), then m1 = -θ1, m2 = θ2, "
             "m3 = θ1 + θ2.",
        why=lambda m: (f"θ2 = {m[1]:.2f}°, the shoulder turns to θ1 = {-m[0]:.2f}° (m1 = {m[0]:.2f}°), and "
                       f"m3 = θ1 + θ2 = {m[2]:.2f}°: the same tool point, reached with the elbow on the other "
                       "side."),
    ),
)


_FIG5 = dict(q0=0.0, q1=10.0, v0=25.0, v1=25.0, t1=0.3)

register(
    Question(
        "L2.1", "c2 of the Fig. 5 cubic", lambda: cubic_coefficients(**_FIG5)[2], unit="°/s²", tol=0.01,
        mistakes=(Mistake(3 * 10 / 0.3**2, "that is c2 of a move from rest to rest: eq 5 also subtracts "
                                           "(2 v0 + v1) t1 before dividing by t1²."),
                  Mistake(lambda want: cubic_coefficients(**_FIG5)[3], "that is c3 (eq 6); c2 is eq 5."),
                  Mistake(lambda want: -want, "the sign: 3 (q1 - q0) = 30 is larger than (2 v0 + v1) t1 = 22.5.")),
        hint="c2 = (3 (q1 - q0) - (2 v0 + v1) t1) / t1² with q1 - q0 = 10, v0 = v1 = 25, t1 = 0.3.",
        why=lambda c2: f"(3·10 - (2·25 + 25)·0.3) / 0.3² = 7.5 / 0.09 = {c2:.2f} °/s².",
    ),
    Question(
        "L2.2", "the peak velocity of the Fig. 5 cubic", lambda: 1.5 * 10 / 0.3 - 0.5 * 25, unit="°/s", tol=0.05,
        mistakes=(Mistake(10 / 0.3, "that is the mean speed h / t1. The cubic starts and ends at 25 °/s, below the "
                                    "mean, so it must run faster than the mean in the middle."),
                  Mistake(1.5 * 10 / 0.3, "1.5 h / t1 is the peak of a move from rest; with v_b = 25 °/s subtract "
                                          "0.5 v_b."),
                  Mistake(25.0, "25 °/s is the speed at the ends; the peak is in the middle, at t1 / 2.")),
        hint="v(t1/2) = 1.5 h / t1 - 0.5 v_b with h = 10°, t1 = 0.3 s, v_b = 25 °/s.",
        why=lambda v: f"1.5 · 10 / 0.3 - 0.5 · 25 = 50 - 12.5 = {v:.1f} °/s, at t = t1 / 2.",
    ),
    Question(
        "L2.3", "degrees turned in 0.3 s at 26.00 °/s", lambda: TABLE_1[1]["velocity"] * 0.3, unit="°",
        tol=0.05,
        mistakes=(Mistake(10.0, "10° is what the plan asks for; at PWM 8 this motor runs 26.00 °/s whatever the "
                                "plan says."),
                  Mistake(27.59 * 0.3, "that is motor 3's speed; the bare servo here is motor 1, 26.00 °/s."),
                  Mistake(26.0 / 0.3, "distance is speed times time, not speed over time.")),
        hint="distance = speed × time: 26.00 °/s × 0.3 s.",
        why=lambda d: f"26.00 °/s × 0.3 s = {d:.1f}°, instead of the 10° planned.",
    ),
)


def _peak_ratio_fig12() -> float:
    slower = ptp([0, 0, 0], [53, 18, 30]).peak_velocity()[0]
    return ptp([0, 0, 0], [53, 18, 30], profile="quintic").peak_velocity()[0] / slower


register(
    Question(
        "L3.1", "the Fig. 5 quintic's peak velocity", lambda: float(quintic(0, 10, 25, 25, 0, 0, 0.3)
                                                                     .peak_velocity()[0]),
        unit="°/s", tol=0.05,
        mistakes=(Mistake(37.5, "37.5 °/s is the cubic's peak (lesson 2); the quintic's factor is 1.875, not 1.5."),
                  Mistake(1.875 * 10 / 0.3, "1.875 h / t1 is the peak from rest; with v_b = 25 °/s it is "
                                            "v_b + 1.875 (h / t1 - v_b)."),
                  Mistake(37.5 * 1.25, "scaling the cubic's peak by 1.875 / 1.5 works only from rest (v_b = 0).")),
        hint="v(t1/2) = v_b + 1.875 (h / t1 - v_b) with h / t1 = 33.33 °/s and v_b = 25 °/s.",
        why=lambda v: f"25 + 1.875 · (33.33 - 25) = {v:.3f} °/s, against the cubic's 37.5.",
    ),
    Question(
        "L3.2", "the boundary speed at which cubic and quintic match mid-move", lambda: 10 / 0.3, unit="°/s",
        tol=0.05,
        mistakes=(Mistake(25.0, "at v_b = 25 °/s the quintic is 0.375 (h / t1 - v_b) faster: not equal."),
                  Mistake(0.0, "from rest the quintic peaks 25 % higher, not equal.")),
        hint="The difference is 0.375 (h / t1 - v_b). When is it zero?",
        why=lambda v: (f"When v_b = h / t1 = {v:.2f} °/s there is no bump at all: both profiles run at "
                       "v_b the whole way, a straight line in q."),
    ),
    Question(
        "L3.3", "joint 1's quintic peak over its cubic peak in Fig. 12", _peak_ratio_fig12, tol=0.003,
        mistakes=(Mistake(1.25, "1.875 / 1.5 = 1.25 holds from rest (v_b = 0); here v_b = 25 °/s, so the ratio is "
                                "(v_b + 1.875 (h/t1 - v_b)) / (v_b + 1.5 (h/t1 - v_b))."),
                  Mistake(1.2, "1.2 is the paper's 120 / 100, read off its plot; compute it from the closed forms.")),
        hint="h = 53°, t1 = 18 / 27.59 s, v_b = 25 °/s in v_b + f (h / t1 - v_b) with f = 1.875 and 1.5.",
        why=lambda r: (f"h / t1 = {53 * 27.59 / 18:.2f} °/s; the two mid-move speeds are "
                       f"{25 + 1.875 * (53 * 27.59 / 18 - 25):.1f} and {25 + 1.5 * (53 * 27.59 / 18 - 25):.1f} °/s, "
                       f"a ratio of {r:.3f}."),
    ),
)


def _largest_t1_unraised(start=(0, 0, 0), goal=(53, 18, 30), slots: int = 10) -> float:
    """The largest t1 at which the floor raises no command of the move (bisection: fewer commands
    are raised the faster the move, down to none)."""
    def raised(t1: float) -> bool:
        return bool(schedule(ptp(start, goal, t1=t1), slots).raised.any())

    hi = t1_max(start, goal)
    lo = 0.2 * hi
    if raised(lo) or not raised(hi):
        raise RuntimeError("the floor does not raise commands only above some t1 on this move")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if not raised(mid) else (lo, mid)
    return lo


register(
    Question(
        "L4.1", "t1,max for joint 1 across its whole range", lambda: t1_max([-100], [100]), unit="s",
        tol=0.005,
        mistakes=(Mistake(100 / 27.59, "joint 1 turns from -100° to +100°: 200° in all, not 100°."),
                  Mistake(200 * 27.59, "eq 16 divides the distance by the speed.")),
        hint="Joint 1's limits are -100° and 100°; divide the whole way by v_min = 27.59 °/s.",
        why=lambda t: f"200° / 27.59 °/s = {t:.2f} s: the slowest the arm may sweep its whole range.",
    ),
    Question(
        "L4.2", "the lowest speed of joint 2's cubic over t1 = 1 s", lambda: float(
            cubic(0, 18, 25, 25, 1.0).at([0.5]).v[0, 0]), unit="°/s", tol=0.05,
        mistakes=(Mistake(18.0, "18 °/s is the mean speed; the cubic starts and ends above it at 25 °/s, so it sags "
                                "below the mean in the middle."),
                  Mistake(25.0, "25 °/s is the speed at the ends; the lowest point is in the middle.")),
        hint="Lesson 2: v(t1/2) = 1.5 h / t1 - 0.5 v_b, here with h = 18°, t1 = 1 s, v_b = 25 °/s.",
        why=lambda v: f"1.5 · 18 / 1 - 0.5 · 25 = {v:.1f} °/s, deep below v_min: the motor would stall there.",
    ),
    Question(
        "L4.3", "the joint that sets t1,max for the move (53°, 0.5°, 30°)", lambda: 3,
        choices=("joint 1", "joint 2", "joint 3"),
        mistakes=(Mistake(2, "joint 2 would move 0.5°, less than the servo's smallest step of 1°: it holds still "
                             "and no longer counts."),
                  Mistake(1, "joint 1 has the longest way; the shortest way of the joints that move sets the clock.")),
        hint="A joint that does not move does not need a speed at all.",
        why="Joint 2 holds still (a SmallMoveWarning says so), so joint 3's 30° is the shortest way that moves: "
            "t1,max = 30 / 27.59 s.",
    ),
    Question(
        "L4.4", "the largest t1 with no raised command", _largest_t1_unraised, unit="s", tol=0.005,
        mistakes=(Mistake(lambda t: t1_max([0, 0, 0], [53, 18, 30]),
                          "at t1,max joint 2 starts and ends below v_min, and its first and last commands are "
                          "raised."),),
        hint="Watch the status line's count of raised slots (and the open triangles) while you move t1 down.",
        why=lambda t: (f"Below about {t:.3f} s even joint 2's first and last sampled speeds are above v_min, so "
                       "nothing needs raising."),
    ),
)


def _fig12_from_home():
    arm = _rrr()
    return ptp(arm.fk(arm.home), arm.fk([53.0, 18.0, 30.0]), robot=arm)


def _first_speed() -> float:
    """Joint 1's planned speed at the middle of the Fig. 12 move's first slot (of 10)."""
    return float(schedule(_fig12_from_home(), 10).planned[0, 0])


def _more_overshoot() -> int:
    """1 if the cubic makes joint 1 overshoot further on the simulator, 2 if the quintic does."""
    arm = _rrr()
    goal = [53.0, 18.0, 30.0]
    past = {}
    for profile in ("cubic", "quintic"):
        rec = SimBackend(arm, seed=0).run(schedule(ptp(arm.home, goal, profile=profile), 10))
        past[profile] = float((rec.q[:, 0] - goal[0]).max())
    return 2 if past["quintic"] > past["cubic"] else 1


register(
    Question(
        "L5.1", "joint 1's PWM in the first slot", lambda: int(schedule(_fig12_from_home(), 10).pwm[0, 0]),
        tol=0.0,
        mistakes=(Mistake(8, "PWM 8 covers speeds up to 37.05 °/s only; joint 1's first command is faster."),
                  Mistake(lambda p: p + 1, "round to the nearest whole PWM: (v - 8.974) / 3.5096 is a little "
                                           "above 9, not 9.5 or more."),
                  Mistake(lambda p: round(PAPER.forward.pwm(_first_speed()), 2),
                          "that is eq 17 before rounding: a PWM is a whole number, so round it.")),
        hint="x = (v - 8.974) / 3.5096 with v the printed speed, rounded to a whole number.",
        why=lambda p: (f"(v - 8.974) / 3.5096 with v = {_first_speed():.2f} °/s is "
                       f"{PAPER.forward.pwm(_first_speed()):.2f}, so PWM {p:.0f}: joint 1 starts above the floor, "
                       "so nothing is raised."),
    ),
    Question(
        "L5.2", "where joint 2 ends without lags", lambda: TABLE_1[2]["velocity"] * _fig12_from_home().duration,
        unit="°", tol=0.05,
        mistakes=(Mistake(18.0, "18° is the goal; at PWM 8 motor 2 runs 27.37 °/s, a little below the plan's "
                                "average of 27.59 °/s."),
                  Mistake(18.0 * 26.0 / 27.59, "that is motor 1's 26.00 °/s; joint 2 runs on motor 2, 27.37 °/s.")),
        hint="distance = 27.37 °/s × t1, with t1 = 18 / 27.59 s.",
        why=lambda q: (f"27.37 °/s × {_fig12_from_home().duration:.4f} s = {q:.2f}°: short before any lag. "
                       "The simulated joint ends shorter "
                       "still: it takes time to reach its speed, and its motor's seeded spread is a little slow."),
    ),
    Question(
        "L5.3", "which profile makes joint 1 overshoot further on the simulator", _more_overshoot,
        choices=("cubic", "quintic"),
        mistakes=(Mistake(1, "the cubic peaks lower (109 against 130 °/s): it has less speed to shed."),),
        hint="Which profile is faster when the plan wants joint 1 to slow down (lesson 3)?",
        why=lambda n: ("The quintic, as the paper says: it peaks at 130 against 109 °/s, and the simulated motor "
                       "sheds speed at a limited rate, so it coasts further past 53°. (The simulator decides "
                       "this answer: its coasting is an assumption.)"),
    ),
)


#: Lesson 5's Table 2 run: nine goals (joint angles, °) from the home pose, the joints' ways as unequal
#: as Fig. 12's (the paper does not list its five moves); lesson 11 plays them again.
TABLE_2_MOVES = ((53, 18, 30), (60, 20, -45), (-70, 25, 40), (45, -15, -60), (-50, -20, 75),
                 (80, 30, -20), (-65, 22, -50), (40, -14, 50), (-55, -18, -35))


@functools.lru_cache(maxsize=1)
def _table_2_cubic() -> tuple[np.ndarray, np.ndarray]:
    """Per move of TABLE_2_MOVES: the cubic's final TCP error (mm) on the simulator, as lesson 5
    plays it (10 slots, motor seed 0), and each joint's planned peak speed (°/s)."""
    arm = _rrr()
    errors, peaks = [], []
    for goal in TABLE_2_MOVES:
        plan = ptp(arm.home, goal, profile="cubic")
        errors.append(SimBackend(arm, seed=0).run(schedule(plan, 10)).metrics()["final_tcp_error_mm"])
        peaks.append(plan.peak_velocity())
    return np.array(errors), np.array(peaks)


def _worst_table_2_move() -> int:
    return int(np.argmax(_table_2_cubic()[0])) + 1


def _why_worst(n) -> str:
    errors, peaks = _table_2_cubic()
    n = int(n)
    ways = np.abs(np.subtract(TABLE_2_MOVES[n - 1], _rrr().home))
    second = np.sort(errors)[-2]
    fastest = ", the fastest joint 1 of the nine," if peaks[n - 1, 0] == peaks[:, 0].max() else ""
    return (f"Move {n}, {TABLE_2_MOVES[n - 1]}: joint 1 turns {ways[0]:g}° in the time the shortest way, "
            f"{ways.min():g}°, takes at v_min, so it peaks at {peaks[n - 1, 0]:.0f} °/s{fastest} and the tool "
            f"ends {errors[n - 1]:.1f} mm off (the next worst move {second:.1f} mm). Joint 1 "
            "swings the whole arm, so its overshoot moves the tool most; joint 3 only turns the tool. (The "
            "millimetres are the simulator's: its coasting is a model assumption.)")


register(
    Question(
        "L5.4", "the move of the Table 2 run that ends furthest off with the cubic", _worst_table_2_move,
        choices=tuple(str(goal) for goal in TABLE_2_MOVES),
        mistakes=(Mistake(4, "joint 3 peaks about as fast in that move as joint 1 in the worst one, but joint 3 only "
                             "turns the tool: its overshoot does not move the tool centre point."),
                  Mistake(5, "joint 3's 75° is the longest way of any joint, but joint 3 only turns the tool. Which "
                             "move makes joint 1, which swings the whole arm, run fastest?")),
        hint="Section 5.1: the more the joints' ways differ, the higher the peaks. The shortest way sets t1 "
             "(eq 16); in which move must joint 1 cover the most degrees in that time? "
             "ml.ptp(HOME, goal).peak_velocity() gives each joint's peak.",
        why=_why_worst,
    ),
)


_FIG7 = ([0.0, 50.0, 90.0, 40.0], [0.0, 1.5, 2.5, 4.0])
#: Lesson 6's panel task: joint 1 from 0° through 40° (at 1.0 s) and 60° to 100°.
_PANEL_6 = ([0.0, 40.0, 60.0, 100.0], 1.0, 2.5)


def _via_time_for_40() -> float:
    """The time of via point 2 at which eq 18 gives via point 1 a speed of 40 °/s (bisection over
    the package's via_velocities; the speed falls as the time grows)."""
    q, t1, goal_t = _PANEL_6

    def speed(t2: float) -> float:
        return float(via_velocities(q, [0.0, t1, t2, goal_t])[1])

    lo, hi = t1 + 1e-3, goal_t - 1e-3
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if speed(mid) > 40.0 else (lo, mid)
    return 0.5 * (lo + hi)

_TEST_POSES = [(161.37, -113.63, 0), (188.92, -3.77, 0), (137.38, 67.23, 0), (91.10, 110.04, 0), (209, 0, 0)]
_VIA_KINDS = ("pass-through", "reversal")


@functools.lru_cache(maxsize=1)
def _via_errors_by_kind() -> dict[str, float]:
    """Lesson 6's run through the test poses on the simulator (10 slots, motor seed 0): the mean
    |error at the planned time| (°) at its pass-through points and at its reversals."""
    move = continuous_ptp(_TEST_POSES, robot="rrr-scara")
    rows = SimBackend(_rrr(), seed=0).run(schedule(move, 10)).via_point_errors(move)
    return {kind: float(np.mean([abs(r["at_time"]) for r in rows if r["kind"] == kind])) for kind in _VIA_KINDS}


def _further_off_kind() -> int:
    means = _via_errors_by_kind()
    return _VIA_KINDS.index(max(means, key=means.get)) + 1


def _why_further_off(n) -> str:
    means = _via_errors_by_kind()
    worse, better = _VIA_KINDS[int(n) - 1], _VIA_KINDS[2 - int(n)]
    if worse == "pass-through":
        return (f"The pass-through points, {means[worse]:.2f}° off on average against {means[better]:.2f}° at the "
                "reversals, as in the paper's 5.2. (The simulator decides this answer.)")
    return (f"The reversal points, {means[worse]:.2f}° off on average against {means[better]:.2f}° at the "
            "pass-through points: the opposite of the paper's 5.2. Joint 1 comes into via point 3 fast and coasts "
            "past it, joint 2 falls behind on PWM 8-9, and this planner turns at the rest speed, not at zero. (The "
            "simulator decides this answer: its lags and coasting are model assumptions.)")

register(
    Question(
        "L6.1", "v at the Fig. 7 via point of t = 1.5 s", lambda: float(via_velocities(*_FIG7)[1]),
        unit="°/s", tol=0.02,
        mistakes=(Mistake(50 / 1.5, "that is d_k, the slope before the point only; eq 18 takes the mean of the "
                                    "slopes on both sides."),
                  Mistake(40.0, "that is d_k+1, the slope after the point only; eq 18 takes the mean."),
                  Mistake(0.0, "the joint keeps its direction here (50° then 90°): it passes through, it does not "
                               "turn.")),
        hint="d_k = (50 - 0) / 1.5, d_k+1 = (90 - 50) / (2.5 - 1.5); both positive, so v_k = (d_k + d_k+1) / 2.",
        why=lambda v: f"(33.33 + 40) / 2 = {v:.2f} °/s: both slopes are positive, so the joint passes through.",
    ),
    Question(
        "L6.2", "the velocity on arriving at the Fig. 7 reversal point, default margin", lambda: float(
            continuous_ptp([[0.0], [50.0], [90.0], [40.0]], t1=[1.5, 1.0, 1.5]).segments[1].v1[0]),
        unit="°/s", tol=0.02,
        mistakes=(Mistake(0.0, "0 is Fig. 7's choice \"for a better visibility\"; in practice the planner turns "
                                "at the rest speed, v_min - 2.59."),
                  Mistake(-25.0, "-25 °/s is the speed it leaves with, after the turn; it arrives still going up.")),
        hint="The rest speed is v_min - boundary_margin = 27.59 - 2.59 °/s, signed with the direction of travel.",
        why=lambda v: (f"It arrives at +{v:.0f} °/s, still climbing, and leaves at -{v:.0f} °/s: the floor "
                       "forbids the slow speeds in between."),
    ),
    Question(
        "L6.3", "the time of via point 2 that makes via point 1's speed 40 °/s", _via_time_for_40,
        unit="s", tol=0.03,
        mistakes=(Mistake(1.6, "1.6 s is the panel's default: via point 1 then passes at (40 + 33.3) / 2 = 36.7 °/s."),
                  Mistake(2.0, "then the slope after via point 1 is 20 °/s, and the mean (40 + 20) / 2 = 30 °/s.")),
        hint="Eq 18: v = (d_k + d_k+1) / 2 with d_k = 40° / 1.0 s. Which d_k+1 makes v = 40, and how long do "
             "20° take at that slope?",
        why=lambda t: (f"d_k = 40 °/s already, so d_k+1 must be 40 °/s too: 20° in 0.5 s, via point 2 at {t:.2f} s. "
                       "Unequal slopes average: at 1.6 s the joint passes at 36.7 °/s."),
    ),
    Question(
        "L6.4", "the duration of segment 3 through the test poses", lambda: float(
            continuous_ptp(_TEST_POSES, robot="rrr-scara").durations[2]), unit="s", tol=0.002,
        mistakes=(Mistake(lambda t: 33.7 / 27.59, "that is joint 1's way; eq 16 takes the shortest way of the "
                                                  "segment."),),
        hint="Eq 16 for one segment: the smallest |Δq| between via point 2 and via point 3, divided by 27.59 °/s.",
        why=lambda t: (f"Joint 2 moves only from 94° to 88°, about 6°: 6 / 27.59 = {t:.3f} s, while joint 1 "
                       "must turn about 34° in that time."),
    ),
    Question(
        "L6.5", "which kind of via point ends further off at the planned time on the simulator", _further_off_kind,
        choices=("pass-through points", "reversal points"),
        mistakes=(Mistake(1, "that is what the paper measured (5.2: reversal points 0-2° off, the others 3-11°), "
                             "not what this simulated run does. Which joints come into their reversals too fast "
                             "or too slowly?"),),
        hint="Read the rows of the two reversals with the largest errors: how fast does joint 1 come into via "
             "point 3 (segment 3 is short), and which PWM does joint 2 get on its way to via point 2?",
        why=_why_further_off,
    ),
)


_FIG9 = ([4, 5, 2], [10, 20, 5])
_FIG10 = ((161.37, -113.63, 0.0), (161.37, -113.63 + 123.76, 0.0))
#: The resolutions lesson 7's panel offers (mm): its slider's range and step.
LINE_RESOLUTIONS = tuple(2.0 + 0.5 * i for i in range(57))


def _synchronised_deviation(resolution: float) -> float:
    """How far (mm) the synchronised Fig. 10 line strays on the simulator at ``resolution``."""
    arm = _rrr()
    plan = linear(*_FIG10, robot=arm, resolution=resolution)
    rec = SimBackend(arm, seed=0).run(schedule(plan, 10))
    return replace(rec, line=np.array(_FIG10)).metrics()["max_line_deviation_mm"]


def _least_deviation() -> float:
    found = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SmallMoveWarning)
        for res in LINE_RESOLUTIONS:
            try:
                found[res] = _synchronised_deviation(res)
            except MorolabError:  # the panel says why; no answer there
                continue
    return min(found, key=found.get)


register(
    Question(
        "L7.1", "the point s_3 on the Fig. 9 line", lambda: line_points(*_FIG9, n=8).points[3], tol=0.005,
        size=3, parts=("x", "y", "z"),
        mistakes=(Mistake((2.25, 5.625, 1.125), "that is s · m alone; eq 20 adds the start point a."),
                  Mistake(lambda p: line_points(*_FIG9, n=8).points[4], "that is i = 4: the points count "
                                                                              "from i = 0, the start.")),
        hint="x(s) = a + s m with a = (4, 5, 2), m = (10, 20, 5) - (4, 5, 2) and s = 3 / 8.",
        why=lambda p: f"(4, 5, 2) + 3/8 · (6, 15, 3) = ({p[0]:g}, {p[1]:g}, {p[2]:g}).",
    ),
    Question(
        "L7.2", "n for a 123.76 mm line at 5 mm", lambda: line_points(
            _FIG10[0][:2], _FIG10[1][:2], resolution=5).n, tol=0.0,
        mistakes=(Mistake(25, "rounding 24.75 to the nearest whole number gives 25, but then the points are less "
                              "than 5 mm apart; morolab rounds down."),
                  Mistake(24.75, "n counts points: a whole number.")),
        hint="123.76 / 5 = 24.75; round down.",
        why="123.76 / 5 = 24.75, rounded down to 24: the points are 5.16 mm apart, never closer than the "
            "resolution. The paper's \"24 intermediate points\" fits that reading.",
    ),
    Question(
        "L7.3", "the mean speed of a 5° step in the t1,max of a 1° step", lambda: 5 / t1_max([0], [1]),
        unit="°/s", tol=1.0,
        mistakes=(Mistake(139, "that is the paper's 139 °/s, which rounds t1 to 36 ms first (5 / 0.036 = 138.9); "
                               "with t1 = 1 / 27.59 s unrounded the speed is a little lower."),
                  Mistake(5 * 27.59 / 5, "that is v_min; the 5° joint must finish in the 1° joint's time."),
                  Mistake(5 / 27.59, "that is the time 5° take at v_min, in s; the question asks for a speed.")),
        hint="t1,max of a 1° step is 1 / 27.59 s; the 5° joint must cover its way in that time.",
        why=lambda v: (f"5 / (1 / 27.59) = {v:.1f} °/s, five times v_min; the paper's 139 °/s rounds t1 to "
                       "0.036 s first."),
    ),
    Question(
        "L7.4", "the resolution with the smallest synchronised deviation", _least_deviation, unit="mm", tol=0.25,
        mistakes=(Mistake(2.0, "the finest points are not the best here: look at the status line at a few "
                               "resolutions just above."),
                  Mistake(5.0, "5 mm is the paper's resolution; other resolutions stray less.")),
        hint="Step the slider one notch at a time from 2 mm up to about 6 mm, and read the synchronised "
             "deviation in the status line.",
        why=lambda r: (f"At {r:g} mm the synchronised line strays least on this simulated robot. Its deviation "
                       "jumps about from one resolution to the next: the smallest step between two points sets "
                       "each segment's time, and it changes unevenly with the resolution."),
    ),
)


register(
    Question(
        "L9.1", "mm of tool travel per degree of joint 1 at (150, -100, 0)", lambda: math.radians(1) * math.hypot(
            150 - _rrr().a, -100), unit="mm", tol=0.02,
        mistakes=(Mistake(math.radians(1) * math.hypot(150, -100), "that measures from the base; joint 1 turns "
                                                                   "the arm about axis 1, a = 47 mm along x."),
                  Mistake(math.radians(1) * (92.9 + 70.52), "that is the stretched arm; at this pose the tool is "
                                                            "closer to axis 1.")),
        hint="An arc: r × (1° in radians), with r the tool's distance from axis 1 (lesson 1a).",
        why=lambda d: (f"r = sqrt(103² + 100²) = {math.hypot(150 - _rrr().a, -100):.1f} mm, and 1° is π/180 rad: "
                       f"{d:.2f} mm. Half a degree of readout is more than a millimetre at the tool."),
    ),
    Question(
        "L9.2", "the share of half periods at PWM 8 for a mean of 10 °/s", lambda: 10 / PAPER.v_min, tol=0.005,
        mistakes=(Mistake(10 / 37.05, "PWM 8 runs at Table 1's 27.59 °/s, not eq 17's 37.05 °/s (lesson 1)."),
                  Mistake(0.5, "half and half would give half of 27.59 °/s, about 13.8 °/s.")),
        hint="The mean speed is f × 27.59 + (1 - f) × 0 °/s; solve for f.",
        why=lambda f: f"f · 27.59 = 10 gives f = {f:.3f}: a little more than one half period in three at PWM 8.",
    ),
    Question(
        "L9.3", "the share of readings that say 11 for a joint at rest at 10.45° with noise of sd 0.2°",
        lambda: 0.5 * (1 - math.erf((119.5 * 360 / 4096 - 10.45) / (0.2 * math.sqrt(2)))), tol=0.02,
        mistakes=(Mistake(0.0, "without noise 10.45° always reads 10; with it, the angle read is 10.45° plus a normal "
                               "error, and it reads 11 whenever that error is above +0.05°."),
                  Mistake(0.5, "the cell's edge is at 10.5°, 0.05° above the joint: a little less than half the "
                               "errors reach it.")),
        hint="It reads 11 when 10.45 + e > 10.5, with e normal of sd 0.2°: P(e > 0.05) = P(z > 0.25).",
        why=lambda f: (f"P(z > 0.05 / 0.2 = 0.25) = 0.401; the encoder's 4096 counts put the cell's edge at "
                       f"10.503°, not 10.5°, which gives {f:.3f}: two readings in five say 11, and the share tells a "
                       "belief where in the cell the joint stands, which the ideal readout never did."),
    ),
)


#: Lesson 11's comparison: lesson 5's nine goals from home (TABLE_2_MOVES), the planner's profiles and
#: Ruckig's, on motor seeds 0-99. The options of L11.2, in the order the lesson lists them.
_L11_OPTIONS = ("cubic", "quintic", "trapezoid", "trapezoid(cruise=1.1)", "scurve", "ruckig")
_L11_LABELS = ("cubic", "quintic", "trapezoid", "trapezoid with cruise 1.1", "S-curve", "Ruckig")


@functools.lru_cache(maxsize=1)
def _l11_worst() -> dict[str, float]:
    """Each profile's worst final TCP error (mm) over lesson 11's 900 runs (the simulator's answer)."""
    from ..comparison import compare_profiles
    from ..profiles import profile

    profiles = ["cubic", "quintic", "trapezoid", profile("trapezoid", cruise=1.1), "scurve"]
    rows = compare_profiles(list(TABLE_2_MOVES), profiles, seeds=range(100)).summary()
    return {row["profile"]: float(row["worst_mm"]) for row in rows}


def _l11_peaks() -> int:
    """1, 2 or 3: joint 1's trapezoid peak (cruise 1.5) lower than, equal to or above the cubic's."""
    cubic_peak, trapezoid_peak = (ptp([0, 0, 0], [53, 18, 30], profile=p).peak_velocity()[0]
                                  for p in ("cubic", "trapezoid"))
    return 2 if math.isclose(cubic_peak, trapezoid_peak, rel_tol=1e-9) else 1 if trapezoid_peak < cubic_peak else 3


def _l11_least_worst() -> int:
    worst = _l11_worst()
    return _L11_OPTIONS.index(min(worst, key=worst.get)) + 1


def _l11_ratio() -> float:
    worst = _l11_worst()
    return worst["quintic"] / worst["trapezoid(cruise=1.1)"]


register(
    Question(
        "L11.1", "joint 1's trapezoid peak at r = 1.5 against its cubic peak", _l11_peaks,
        choices=("lower", "equal", "higher"),
        mistakes=(Mistake(1, "a cruise does not by itself lower the peak: at r = 1.5 the trapezoid's V is "
                             "v_b + 1.5 (Δq/t1 - v_b), and lesson 2's cubic peaks at the same."),
                  Mistake(3, "that is the quintic's way (15/8 of the mean speed from rest); the trapezoid at "
                             "r = 1.5 cruises at 3/2 of it, like the cubic's peak.")),
        hint="From rest the cubic peaks at 3/2 of the mean speed Δq/t1 (lesson 2), the trapezoid cruises at "
             "r times it. With r = 1.5?",
        why="Equal: the trapezoid's V - v_b = r (Δq/t1 - v_b) and the cubic's peak - v_b = 1.5 (Δq/t1 - v_b), "
            "so at r = 1.5 they are the same speed, reached and held at different times.",
    ),
    Question(
        "L11.2", "the profile with the smallest worst final error on 100 sets of motors", _l11_least_worst,
        choices=_L11_LABELS,
        mistakes=(Mistake(6, "Ruckig's moves are the fastest, and these motors coast on for longest after a "
                             "fast stop: its worst runs end furthest off."),
                  Mistake(2, "the quintic peaks highest of the planner's profiles, so its joints have the most "
                             "speed to shed at the stop.")),
        hint="What does a joint have to shed when the plan says stop? Which profile asks for the lowest peak?",
        why=lambda n: (f"Option {int(n)}, the {_L11_LABELS[int(n) - 1]}: in the simulator a motor played open loop coasts on after "
                       "the final stop, the further the faster it ran, so the profile with the lowest peaks ends "
                       "closest in the worst runs. (The simulator decides this answer: its coasting is a model "
                       "assumption.)"),
    ),
    Question(
        "L11.3", "the quintic's worst final error over the trapezoid (cruise 1.1)'s", _l11_ratio, tol=0.1,
        mistakes=(Mistake(lambda r: 1 / r, "that is the trapezoid's over the quintic's: the quintic's goes on top."),
                  Mistake(lambda r: _l11_worst()["quintic"] / _l11_worst()["cubic"],
                          "that divides by the cubic's worst error; the question asks for the trapezoid with "
                          "cruise 1.1.")),
        hint="Two numbers of the table's 'worst mm' column: the quintic's row over the "
             "'trapezoid(cruise=1.1)' row.",
        why=lambda r: (f"{_l11_worst()['quintic']:.2f} / {_l11_worst()['trapezoid(cruise=1.1)']:.2f} = {r:.2f}: "
                       f"the quintic's higher peak costs its worst run {r:.1f} times the error, on this model."),
    ),
)
