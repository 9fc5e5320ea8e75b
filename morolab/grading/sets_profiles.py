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
from .kit import Case, Exercise, drawn, fixed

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
    def draw(rng):
        dq = float(rng.uniform(10, 90)) * (-1 if backwards else float(rng.choice([-1, 1])))
        q0 = round(float(rng.uniform(-60, 60)), 2)
        t1 = round(abs(dq) / PAPER.v_min * float(rng.uniform(0.4, 1.0)), 4)
        vb = 0.0 if rest else round(float(rng.uniform(0, V_B)), 2)
        r = 2.0 if triangle else round(float(rng.uniform(1.1, 2.0)), 2)
        return [q0, round(q0 + dq, 2), vb, t1, r, _times(t1, int(rng.integers(5, 15)))]

    return draw


TRAPEZOID = Exercise(
    "trapezoid-velocity", "The trapezoid's velocity (ramp, cruise, ramp)", "trapezoid_velocity", 2.0,
    (
        Case("the paper's move of joint 1: 53° in 0.6524 s, r = 1.5",
             fixed("trapezoid_velocity", [(0.0, 53.0, V_B, 0.6524, 1.5, _times(0.6524))], _trapezoid_ref),
             rule="the ramps"),
        Case("from rest to rest (vb = 0): V = r Δq / t1",
             fixed("trapezoid_velocity", [(10.0, 40.0, 0.0, 1.0, 1.5, _times(1.0))], _trapezoid_ref), rule="rest"),
        Case("r = 2: a triangle, no cruise",
             fixed("trapezoid_velocity", [(0.0, 30.0, 10.0, 1.0, 2.0, _times(1.0, 10))], _trapezoid_ref),
             rule="triangle"),
        Case("a move backwards: the velocities are negative",
             fixed("trapezoid_velocity", [(20.0, -30.0, V_B, 1.5, 1.5, _times(1.5))], _trapezoid_ref),
             rule="backwards"),
        Case("moves from rest to rest", drawn(_trapezoid_draw(rest=True), _trapezoid_ref, count=5), hidden=True,
             rule="rest"),
        Case("triangles (r = 2)", drawn(_trapezoid_draw(triangle=True), _trapezoid_ref, count=5), hidden=True,
             rule="triangle"),
        Case("moves backwards", drawn(_trapezoid_draw(backwards=True), _trapezoid_ref, count=5), hidden=True,
             rule="backwards"),
        Case("random moves", drawn(_trapezoid_draw(), _trapezoid_ref, count=10), hidden=True, weight=2.0),
    ),
    forbidden=("Trapezoid", "ptp", "schedule"),
    withheld=("profiles", "symbolic", "planner.sampling"),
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
             rule="trapezoid"),
        Case("a move backwards counts along its way",
             fixed("floor_distance", [(30.0, -30.0, 2.0, 12, "cubic")], floor_distance, tol=1e-4), rule="backwards"),
        Case("cubic moves", drawn(_floor_draw("cubic"), floor_distance, count=5, tol=1e-4), hidden=True, rule="cubic"),
        Case("trapezoid moves", drawn(_floor_draw("trapezoid"), floor_distance, count=5, tol=1e-4), hidden=True,
             rule="trapezoid"),
        Case("moves backwards", drawn(_floor_draw(backwards=True), floor_distance, count=5, tol=1e-4), hidden=True,
             rule="backwards"),
        Case("slow moves near t1,max", drawn(_floor_draw(slow=True), floor_distance, count=5, tol=1e-4), hidden=True,
             weight=2.0),
    ),
    timeout=5.0,
    forbidden=("Trapezoid", "ptp", "schedule", "cubic_coefficients"),
    withheld=("profiles", "symbolic", "planner.sampling"),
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
