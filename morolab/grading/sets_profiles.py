"""The profiles beyond the paper (E12): the trapezoid (LSPB) under the velocity floor, and how it
compares with the cubic on the simulator.

Every expected value comes from the package: the trapezoid's velocity from its profile
(:class:`~morolab.profiles.Trapezoid`), the floor's distance from the planner's plan and
schedule of the same move.
"""

from __future__ import annotations

import numpy as np

from ..motor import PAPER
from ..planner import BOUNDARY_MARGIN, ptp, schedule
from ..profiles import Trapezoid, profile, shaped_segment
from .kit import Case, Exercise, Rule, drawn, fixed

__all__ = ["TRAPEZOID", "FLOOR", "FLOOR_RUBRIC", "PROFILES_SETS", "floor_distance"]

#: The speed the planner leaves and arrives with, in the direction of travel (°/s).
V_B = PAPER.v_min - BOUNDARY_MARGIN


# ---- the trapezoid's velocity -------------------------------------------------------------------
def _trapezoid_ref(q0, q1, vb, t1, r, times):
    way = 1.0 if q1 >= q0 else -1.0
    seg = shaped_segment(Trapezoid(cruise=float(r)), [q0], [q1], [way * vb], [way * vb], t1)
    return seg.at(np.asarray(times, dtype=float)).v[:, 0]


def _times(t1: float, n: int = 9) -> list[float]:
    """Instants across the move, both ramps and the cruise (never its ends)."""
    return [round(float(t1 * (i + 0.5) / n), 6) for i in range(n)]


def _trapezoid_draw(backwards=False, rest=False, triangle=False):
    """A trapezoid's move and instants: backwards (or either way), leaving from rest (``rest``
    True), on the move (False) or either (None), a triangle (r = 2; with ``triangle`` None, half
    the time)."""

    def draw(rng):
        dq = float(rng.uniform(10, 90)) * (-1 if backwards else float(rng.choice([-1, 1])))
        q0 = round(float(rng.uniform(-60, 60)), 2)
        t1 = round(abs(dq) / PAPER.v_min * float(rng.uniform(0.4, 1.0)), 4)
        at_rest = rng.uniform() < 0.5 if rest is None else rest
        vb = 0.0 if at_rest else round(float(rng.uniform(1.0, V_B)), 2)
        sharp = rng.uniform() < 0.5 if triangle is None else triangle
        r = 2.0 if sharp else round(float(rng.uniform(1.1, 1.9)), 2)
        return [q0, round(q0 + dq, 2), vb, t1, r, _times(t1, int(rng.integers(5, 15)))]

    return draw


def _from_rest(args, expected) -> bool:
    return args[2] == 0


def _on_the_move(args, expected) -> bool:
    return args[2] > 0


def _a_triangle(args, expected) -> bool:
    return args[4] == 2.0


def _a_trapezoid(args, expected) -> bool:
    return args[4] < 2.0


TRAPEZOID_RULES = (
    Rule("the ramps", r"It ramps at a constant acceleration from `vb` for the first $(1 - 1/r)\,t_1$, cruises at "
                      r"$V$, and ramps down to `vb` over the last $(1 - 1/r)\,t_1$."),
    Rule("the cruise", r"$V$ is not given: the area under $v(t)$ is the distance $|q_1 - q_0|$; find $V$ from that "
                       "(a trapezoid's area is easy to write down)."),
    Rule("triangle", r"At $r = 2$ the cruise has no length (a triangle)."),
    Rule("backwards", "A move backwards has negative velocities."),
)


def _trapezoid_category(name, rule, needs=(), count=5, weight=1.0, **kwargs):
    return Case(name, drawn(_trapezoid_draw(**kwargs), _trapezoid_ref, count=count, needs=needs), hidden=True,
                rule=rule, weight=weight)


TRAPEZOID = Exercise(
    "trapezoid-velocity", "The trapezoid's velocity (ramp, cruise, ramp)", "trapezoid_velocity", 2.0,
    (
        Case("the paper's move of joint 1: 53° in 0.6524 s, r = 1.5",
             fixed("trapezoid_velocity", [(0.0, 53.0, V_B, 0.6524, 1.5, _times(0.6524))], _trapezoid_ref),
             rule="the ramps"),
        Case("from rest to rest (vb = 0): V = r Δq / t1",
             fixed("trapezoid_velocity", [(10.0, 40.0, 0.0, 1.0, 1.5, _times(1.0))], _trapezoid_ref),
             rule="the cruise"),
        Case("leaving and arriving at vb: the ramps start there, and V is found from the distance",
             fixed("trapezoid_velocity", [(0.0, 30.0, 20.0, 1.0, 1.25, _times(1.0))], _trapezoid_ref),
             rule="the cruise"),
        Case("r = 2: a triangle, no cruise",
             fixed("trapezoid_velocity", [(0.0, 30.0, 10.0, 1.0, 2.0, _times(1.0, 10))], _trapezoid_ref),
             rule="triangle"),
        Case("a move backwards: the velocities are negative",
             fixed("trapezoid_velocity", [(20.0, -30.0, V_B, 1.5, 1.5, _times(1.5))], _trapezoid_ref),
             rule="backwards"),
        _trapezoid_category("moves from rest and on the move", "the cruise", (_from_rest, _on_the_move), rest=None),
        _trapezoid_category("triangles (r = 2) and trapezoids", "triangle", (_a_triangle, _a_trapezoid),
                            triangle=None),
        _trapezoid_category("moves backwards", "backwards", backwards=True),
        _trapezoid_category("random moves", "the ramps", count=10, weight=2.0),
    ),
    forbidden=("Trapezoid", "ptp", "schedule"),
    withheld=("profiles", "symbolic", "planner.sampling"),
    rules=TRAPEZOID_RULES,
)


# ---- the distance the floor adds ----------------------------------------------------------------
def floor_distance(q0, q1, t1, k, name):
    """How far (°, along the way) the floor's raised commands carry joint ``q0 -> q1`` beyond the
    plan's own midpoint commands: the planner's move with profile ``name`` ("cubic", or
    "trapezoid" with r = 1.5) in ``t1`` s, its ``k`` slots sampled at their midpoints, each
    command raised to v_min where slower (the schedule's) against the plan's speed there."""
    move = ptp([q0], [q1], t1=t1, profile=profile(name))
    mid = (np.arange(int(k)) + 0.5) * t1 / int(k)
    planned = move.at(mid).v[:, 0]
    commanded = schedule(move, int(k)).velocity[:, 0]
    return float(np.sign(q1 - q0) * (commanded - planned).sum() * t1 / int(k))


def _floor_draw(name=None, backwards=False, slow=False):
    def draw(rng):
        dq = float(rng.uniform(15, 90)) * (-1 if backwards else float(rng.choice([-1, 1])))
        q0 = round(float(rng.uniform(-60, 60)), 2)
        share = float(rng.uniform(0.85, 1.0) if slow else rng.uniform(0.4, 1.0))  # near t1,max more slots are raised
        t1 = float(np.floor(abs(dq) / PAPER.v_min * share * 1e4) / 1e4)
        return [q0, round(q0 + dq, 2), t1, int(rng.integers(5, 30)), name or str(rng.choice(["cubic", "trapezoid"]))]

    return draw


def _adds(args, expected) -> bool:
    """The floor raises a slot: it carries the joint further than the plan."""
    return abs(float(expected)) > 1e-6


FLOOR_RULES = (
    Rule("cubic", r'`"cubic"`: eq 3-6 give its velocity $v(t) = v_b + 2c_2 t + 3c_3 t^2$'),
    Rule("trapezoid", r'`"trapezoid"`: your part 1, with $r = 1.5$'),
    Rule("the floor", r"each slot commands the planned velocity at its midpoint, raised to $v_{min}$ in the direction "
                      r"of travel where it is slower (to $-v_{min}$ backwards)"),
    Rule("backwards", "counted along the way (positive backwards too)"),
)


def _floor_category(category, rule, weight=1.0, **kwargs):
    return Case(category, drawn(_floor_draw(**kwargs), floor_distance, count=5, tol=1e-4, needs=(_adds,)),
                hidden=True, rule=rule, weight=weight)


FLOOR = Exercise(
    "floor-distance", "The distance the floor adds, trapezoid and cubic", "floor_distance", 3.0,
    (
        Case("the paper's move of joint 2 as a cubic: 18° in 0.6524 s, 10 slots",
             fixed("floor_distance", [(0.0, 18.0, 0.6524, 10, "cubic")], floor_distance, tol=1e-4), rule="cubic"),
        Case("the same move as a trapezoid: its ramps stay under the floor longer",
             fixed("floor_distance", [(0.0, 18.0, 0.6524, 10, "trapezoid")], floor_distance, tol=1e-4),
             rule="trapezoid"),
        Case("joint 1's 53° in the same time: no command under the floor",
             fixed("floor_distance", [(0.0, 53.0, 0.6524, 10, "trapezoid")], floor_distance, tol=1e-4),
             rule="the floor"),
        Case("a move backwards counts along its way",
             fixed("floor_distance", [(30.0, -30.0, 2.0, 12, "cubic")], floor_distance, tol=1e-4), rule="backwards"),
        _floor_category("cubic moves", "cubic", name="cubic"),
        _floor_category("trapezoid moves", "trapezoid", name="trapezoid"),
        _floor_category("moves backwards", "backwards", backwards=True),
        _floor_category("slow moves near t1,max", "the floor", weight=2.0, slow=True),
    ),
    timeout=5.0,
    forbidden=("Trapezoid", "ptp", "schedule", "cubic_coefficients"),
    withheld=("profiles", "symbolic", "planner.sampling"),
    rules=FLOOR_RULES,
)

#: E12's question in words (graded by hand): what earns each of its 3 points.
FLOOR_RUBRIC = (
    (1.0, "the simulator's numbers read right: which profile ends further from the goal, by about how much"),
    (1.0, "the reason from part 2: the trapezoid's linear ramps spend longer under v_min, so the floor adds more "
          "distance (the last slots' coast adds to it)"),
    (1.0, "a remedy that follows: a cruise ratio nearer 2 or a boundary speed at v_min, fewer or later slots, or a "
          "closed loop"),
)

COMPARE = Exercise(
    "trapezoid-vs-cubic", "Trapezoid against cubic on the simulator (answer in words)", "", 3.0, kind="manual",
)

PROFILES_SETS = (TRAPEZOID, FLOOR, COMPARE)
