"""The one planner: every step from waypoints to the Schedule a backend plays (paper 4.3).

- :func:`t1_max`: the longest synchronised travel time, smallest joint distance / v_min (eq 16).
- :func:`ptp`: point-to-point, every joint starting and stopping together (4.3.1);
  :func:`ptp_many`: N of them, planned and scheduled in one call.
- :func:`continuous_ptp`: through via points without stopping (4.3.2, eq 18-19).
- :func:`via_velocities`: the via-point heuristic on its own (eq 18-19).
- :func:`linear`, :func:`line_points`, :func:`line_poses`: straight lines (4.3.3, eq 20-22).
- :func:`schedule`: k slots per segment, velocity to PWM (4.3.1 B, eq 17).
- :class:`PlanOptions`: the planning choices these share.

Its modules, one step each: :mod:`.options`, :mod:`.timing` (eq 16), :mod:`.via` (eq 18-19),
:mod:`.moves` (waypoints to a Trajectory, with the rules), :mod:`.poses` (IK for task-space
input), :mod:`.line` (eq 20-22) and :mod:`.sampling` (the Schedule).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._checks import as_vector
from ..trajectory import Trajectory
from .batch_plan import ptp_many
from .line import DEFAULT_RESOLUTION, LinePath, line_points, line_poses, linear
from .moves import as_waypoints, plan_waypoints
from .options import BOUNDARY_MARGIN, MIN_STEP, PlanOptions, options_from
from .poses import as_pose, as_poses, joints_for_poses, no_branch
from .sampling import SAMPLINGS, schedule
from .timing import t1_max
from .via_points import via_velocities

__all__ = [
    "MIN_STEP",
    "BOUNDARY_MARGIN",
    "DEFAULT_RESOLUTION",
    "SAMPLINGS",
    "PlanOptions",
    "t1_max",
    "ptp",
    "ptp_many",
    "continuous_ptp",
    "linear",
    "via_velocities",
    "schedule",
    "LinePath",
    "line_points",
    "line_poses",
]


def _plan(points_or_poses: np.ndarray, robot, branch, options: PlanOptions) -> Trajectory:
    """Plan joint waypoints, or (with a robot) poses solved by IK and checked on the robot."""
    if robot is None:
        no_branch(branch)
        return plan_waypoints(points_or_poses, options, stacklevel=3)
    r, q = joints_for_poses(points_or_poses, robot, branch)
    trajectory = plan_waypoints(q, options, stacklevel=3)
    return replace(trajectory.on(r), poses=points_or_poses)


def ptp(start, goal, *, robot=None, branch: str | None = None, options: PlanOptions | None = None,
        **planning) -> Trajectory:
    """A synchronised point-to-point move from ``start`` to ``goal`` (joint angles, °).

    With ``robot`` (a Robot or its name), ``start`` and ``goal`` are poses instead, turned into
    joint angles by the robot's IK (``branch`` as in :meth:`~morolab.robots.Robot.ik`).

    Every moving joint starts and stops together after ``t1`` seconds (default and maximum:
    :func:`t1_max`), leaving and arriving at ``v_min - boundary_margin`` in its own direction.
    The planning keywords are those of :class:`PlanOptions`: ``profile`` ``'cubic'`` (eq 1-6)
    or ``'quintic'`` (eq 7-15, zero end accelerations); ``servo`` a
    :class:`~morolab.motor.Servo`, a preset name or one per joint; ``t1``; ``boundary_margin``;
    ``min_step``. Give them one by one, or as ``options`` (keywords win over it).

    >>> import morolab as ml
    >>> move = ml.ptp([0, 0, 0], [53, 18, 30], profile="quintic")
    >>> move.peak_velocity().round(1)
    array([130.4,  29.9,  64.3])
    >>> ml.ptp([188.92, -3.77, 0], [137.38, 67.23, 0], robot="rrr-scara").waypoints.round(2)
    array([[27., 60., 33.],
           [ 2., 94., 92.]])
    """
    chosen = options_from(options, planning, "ptp")
    if robot is not None:
        points = np.vstack([as_pose(start, "start"), as_pose(goal, "goal")])
    else:
        q0 = as_vector(start, "start")
        points = np.vstack([q0, as_vector(goal, "goal", length=q0.size)])
    return _plan(points, robot, branch, chosen)


def continuous_ptp(waypoints, *, robot=None, branch: str | None = None, options: PlanOptions | None = None,
                   **planning) -> Trajectory:
    """A move through ``waypoints`` (shape (points, joints), °) without stopping at via points.

    Each segment's time follows the velocity-floor rule of :func:`t1_max`; at a via point a joint
    keeps the mean of its neighbouring slopes, or comes to rest speed where it changes direction
    (eq 18-19). ``t1`` may be one total time (every segment shortened in proportion) or one time
    per segment, never longer than the floor allows. With ``robot``, the waypoints are poses,
    each turned into joint angles by IK (the solution nearest the previous point's). The planning
    keywords are those of :class:`PlanOptions`, as for :func:`ptp`.

    >>> import morolab as ml
    >>> move = ml.continuous_ptp([[0, 0], [30, 20], [60, 10]])
    >>> move.durations.round(3)
    array([0.725, 0.362])
    >>> move.segments[0].v1.round(2)    # joint 1 passes through; joint 2 arrives at rest speed to turn back
    array([62.08, 25.  ])
    """
    chosen = options_from(options, planning, "continuous_ptp")
    if robot is not None:
        return _plan(as_poses(waypoints, "waypoints"), robot, branch, chosen)
    return _plan(as_waypoints(waypoints, "waypoints"), None, branch, chosen)
