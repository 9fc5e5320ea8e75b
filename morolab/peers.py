"""The planners a course compares with, played on the same motors: Ruckig, the time-optimal,
jerk-limited trajectory generator (an optional extra: ``pip install ruckig``).

:func:`ruckig_ptp` asks Ruckig for the fastest move from a start to a goal within the servo's
top speed and an acceleration and jerk limit, with the planner's boundary speeds, and returns it
as a :class:`~morolab.Trajectory`: each joint's seven phases of constant jerk become its
polynomial pieces, exactly. ``ml.schedule`` then applies the same floor and PWM as to any plan,
and a backend plays it, so a lesson sees what a planner that assumes a motor runs at any speed
does on motors that cannot run slowly. Ruckig knows no floor: where its move takes longer than
eq 16 allows, a joint runs below v_min on average and the floor raises its commands.

>>> import morolab as ml
>>> move = ml.peers.ruckig_ptp([0, 0, 0], [53, 18, 30])          # doctest: +SKIP
>>> move                                                          # doctest: +SKIP
Trajectory(ruckig, 3 joints, 1 segment, 0.2857 s (t1,max 0.6524 s), [0, 0, 0]° -> [53, 18, 30]°)
"""

from __future__ import annotations

import numpy as np

from ._checks import as_positive, as_vector
from .errors import InvalidInputError, MotorLimitError
from .planner import BOUNDARY_MARGIN, MIN_STEP, PlanOptions
from .planner.poses import as_pose, joints_for_poses, no_branch
from .planner.timing import floor_times
from .profiles import Pieces, Segment
from .trajectory import Trajectory

__all__ = ["ruckig_ptp", "ruckig_available", "RUCKIG_ACCEL", "RUCKIG_JERK"]

#: Ruckig's limits unless given: the S-curve profile's defaults (°/s², °/s³), about what the
#: simulated Smart Servo reaches.
RUCKIG_ACCEL = 2000.0
RUCKIG_JERK = 50000.0


def ruckig_available() -> bool:
    """Whether the ruckig package is installed."""
    try:
        import ruckig  # noqa: F401
    except ImportError:
        return False
    return True


def _ruckig():
    try:
        import ruckig
    except ImportError:
        raise InvalidInputError(
            "ruckig_ptp needs the ruckig package, an optional extra: pip install ruckig (or pip install -e '.[peers]')."
        ) from None
    return ruckig


def ruckig_ptp(start, goal, *, robot=None, branch: str | None = None, servo="paper", accel: float = RUCKIG_ACCEL,
               jerk: float = RUCKIG_JERK, boundary_margin: float = BOUNDARY_MARGIN,
               min_step: float = MIN_STEP) -> Trajectory:
    """Ruckig's time-optimal, jerk-limited move from ``start`` to ``goal`` (joint angles, °; with
    ``robot``, poses solved by IK as :func:`~morolab.ptp` does), as a Trajectory.

    Each joint's speed is limited to its servo's top speed (``servo`` as for ``ptp``), its
    acceleration to ``accel`` (°/s²) and its jerk to ``jerk`` (°/s³); it starts and stops at
    the planner's rest speed v_min - ``boundary_margin`` in its direction, with zero
    acceleration, and all joints arrive together (Ruckig's time synchronisation). A joint that
    moves less than ``min_step`` holds, as the planner holds it. The Trajectory's ``t1_max`` is
    eq 16's limit, for comparison: Ruckig does not keep it.
    """
    ruckig = _ruckig()
    a_max = as_positive(accel, "accel", unit="°/s²")
    j_max = as_positive(jerk, "jerk", unit="°/s³")
    r = None
    if robot is not None:
        r, q = joints_for_poses(np.vstack([as_pose(start, "start"), as_pose(goal, "goal")]), robot, branch)
        q0, q1 = q
    else:
        no_branch(branch)
        q0 = as_vector(start, "start")
        q1 = as_vector(goal, "goal", length=q0.size)
    plan = PlanOptions(servo=servo, boundary_margin=boundary_margin, min_step=min_step).resolve(q0.size)
    moving = np.abs(q1 - q0) >= plan.min_step
    if not moving.any():
        raise InvalidInputError(f"no joint moves at least {plan.min_step:g}° from {q0.tolist()} to {q1.tolist()}.")
    q1 = np.where(moving, q1, q0)
    rest = np.sign(q1 - q0) * moving * (plan.v_min - plan.boundary_margin)
    duration, pieces = _calculate(ruckig, q0, q1, rest, [s.v_max for s in plan.servos], a_max, j_max)
    seg = Segment("ruckig", pieces, duration, q0.copy(), q1.copy(), rest.copy(), rest.copy(), np.zeros(q0.size),
                  np.zeros(q0.size))
    limit = floor_times(np.abs(q1 - q0), moving, plan.v_min).min(keepdims=True)
    notes = () if duration <= limit[0] * (1 + 1e-9) else (
        f"Ruckig's move takes {duration:.4g} s, longer than eq 16's t1,max = {limit[0]:.4g} s: a joint runs below "
        "v_min on average, and the floor raises its commands.",)
    move = Trajectory((seg,), plan.servos, moving[None, :], limit, plan.boundary_margin, notes)
    return move if r is None else move.on(r)


def _calculate(ruckig, q0, q1, v, v_max, a_max: float, j_max: float) -> tuple[float, Pieces]:
    """Ruckig's offline calculation, and each joint's phases of constant jerk as pieces: (its
    duration, Pieces of shape (joints, phases + 1) and (joints, phases, 4))."""
    n = q0.size
    inp = ruckig.InputParameter(n)
    inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
    inp.current_velocity = inp.target_velocity = v.tolist()
    inp.current_acceleration = inp.target_acceleration = [0.0] * n
    inp.max_velocity = list(v_max)
    inp.max_acceleration, inp.max_jerk = [a_max] * n, [j_max] * n
    out = ruckig.Trajectory(n)
    result = ruckig.Ruckig(n).calculate(inp, out)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise MotorLimitError(f"Ruckig cannot make this move within the limits ({result.name}): check the servo's top "
                              f"speed, accel = {a_max:g} °/s² and jerk = {j_max:g} °/s³.")
    profiles = [out.profiles[0][j] for j in range(n)]
    braking = any(p.brake.duration > 0 for p in profiles)
    breaks, coefficients = [], []
    for p in profiles:
        phases = [(t, j, a, v, q) for t, j, a, v, q in zip(p.t, p.j, p.a, p.v, p.p)]
        if braking:
            phases = [(t, j, a, v, q) for t, j, a, v, q in zip(p.brake.t, p.brake.j, p.brake.a, p.brake.v, p.brake.p)] \
                + phases
        coefficients.append([[q, v, a / 2, j / 6] for t, j, a, v, q in phases])
        breaks.append(np.concatenate([[0.0], np.cumsum([t for t, *_ in phases])]))
    breaks = np.array(breaks)
    breaks[:, -1] = out.duration  # the same end for every joint (time synchronised), not a sum that rounds near it
    return float(out.duration), Pieces(np.minimum(breaks, out.duration), np.array(coefficients))
