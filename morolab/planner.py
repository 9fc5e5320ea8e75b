"""Synchronised joint moves under the servos' velocity floor (paper section 4.3).

- :func:`t1_max`: the longest synchronised travel time, smallest joint distance / v_min (eq 16).
- :func:`ptp`: point-to-point, every joint starting and stopping together (4.3.1).
- :func:`continuous_ptp`: through via points without stopping (4.3.2, eq 18-19).
- :func:`via_velocities`: the via-point heuristic on its own (eq 18-19).
- :func:`schedule`: k slots per segment, velocity to PWM (4.3.1 B).
- :func:`line_points`: intermediate points on a straight line (4.3.3, eq 20-22).

The rules, all in one place:

1. A joint whose move is below ``min_step`` (the servo's smallest commandable step, 1°) does
   not move: it holds its position, gets no PWM, and a :class:`~morolab.errors.SmallMoveWarning`
   says so; in a continuous move the dropped part is carried into the next segment.
2. A segment's travel time is at most t1,max = min over moving joints of |Δq| / v_min: longer,
   and the shortest joint would have to run below v_min. A caller may ask for less, never more.
3. A joint starts and stops at ``v_min - boundary_margin`` (paper: "slightly below the minimum
   velocity"), signed with its direction; at a via point it passes through with eq 18-19
   (0 on a change of direction, which the floor then turns into a stop at the rest speed).
4. Every command a moving joint gets lies at or above v_min in its direction of travel (where
   the polynomial dips lower, the command is raised to v_min), so no PWM falls inside the dead
   band; if a segment needs more speed than the servo has, planning stops with an error.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ._checks import as_choice, as_count, as_float_array, as_positive, as_scalar, as_vector
from .errors import (
    InvalidInputError,
    MotorLimitError,
    NoMotionError,
    SmallMoveWarning,
    TravelTimeError,
    UnreachableError,
)
from .motor import PAPER, Servo, as_servos
from .profiles import PROFILES, _derivative_coefficients, _horner, build_segment
from .trajectory import Schedule, Trajectory

__all__ = [
    "MIN_STEP",
    "BOUNDARY_MARGIN",
    "SAMPLINGS",
    "t1_max",
    "ptp",
    "continuous_ptp",
    "linear",
    "via_velocities",
    "schedule",
    "LinePath",
    "line_points",
    "line_poses",
]

#: The smallest move a Smart Servo can be commanded to make (°): its angle API is whole degrees.
MIN_STEP = 1.0
#: How far below v_min a joint starts and stops (°/s): 27.59 - 2.59 = 25 °/s, the boundary
#: velocity of the paper's Fig. 5.
BOUNDARY_MARGIN = 2.59
SAMPLINGS = ("midpoint", "start", "end")


def _joint(j: int) -> str:
    return f"joint {j + 1}"


def _v_min(servos: Sequence[Servo]) -> np.ndarray:
    return np.array([s.v_min for s in servos])


def _floor_times(distance: np.ndarray, moving: np.ndarray, v_min: np.ndarray) -> np.ndarray:
    """Eq 16 per joint: distance / v_min for moving joints, infinity for the others; the
    travel time is the minimum over the last axis."""
    return np.where(moving, distance / v_min, np.inf)


def _min_step(value) -> float:
    step = as_scalar(value, "min_step", unit="°")
    if step <= 0:
        raise InvalidInputError(
            f"min_step must be a positive angle in degrees, got {step:g}: it is the smallest move "
            f"a servo can make ({MIN_STEP:g}° for the Smart Servo)."
        )
    return step


def t1_max(start, goal, *, servo=PAPER, min_step: float = MIN_STEP) -> float:
    """The longest synchronised travel time (s) from ``start`` to ``goal`` (°), paper eq 16:
    the smallest distance a joint has to move, divided by v_min (per joint, if the servos differ).

    Joints that move less than ``min_step`` do not count (they do not move at all).

    >>> round(t1_max([0], [200]), 2)        # joint 1 across its whole range
    7.25
    >>> round(t1_max([0], [1]) * 1000)      # the smallest commandable move, in ms
    36
    >>> round(t1_max([0, 0, 0], [53, 18, 30]), 4)
    0.6524
    """
    q0 = as_vector(start, "start")
    q1 = as_vector(goal, "goal", length=q0.size)
    servos = as_servos(servo, q0.size)
    step = _min_step(min_step)
    distance = np.abs(q1 - q0)
    moving = distance >= step
    if not moving.any():
        raise NoMotionError(
            f"no joint moves at least {step:g}° from {q0.tolist()} to {q1.tolist()}: "
            "give a goal that differs from the start."
        )
    return float(_floor_times(distance, moving, _v_min(servos)).min())


def via_velocities(q, t) -> np.ndarray:
    """Velocities at the via points by the heuristic of paper eq 18-19.

    ``q`` has shape (points, joints) (or (points,) for one joint), ``t`` the time (s) of each
    point. With the slopes ``d_k = (q_k - q_{k-1}) / (t_k - t_{k-1})``, the velocity at via
    point k is 0 where the direction changes (or a joint rests on either side) and
    ``(d_k + d_{k+1}) / 2`` where it keeps its direction. Start and end get 0.

    >>> via_velocities([0, 10, 30, 20], [0, 1, 2, 3])
    array([ 0., 15.,  0.,  0.])
    """
    q = as_float_array(q, "q", unit="°")
    one_joint = q.ndim == 1
    if one_joint:
        q = q[:, None]
    if q.ndim != 2:
        raise InvalidInputError(f"q must have shape (points, joints), got {q.shape}.")
    t = as_vector(t, "t", length=q.shape[0], unit="s")
    if q.shape[0] < 2:
        raise InvalidInputError(f"need at least two points (start and goal), got {q.shape[0]}.")
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0))
        raise InvalidInputError(
            f"the times must increase from point to point, but t[{k + 1}] = {t[k + 1]:g} s "
            f"follows t[{k}] = {t[k]:g} s."
        )
    d = np.diff(q, axis=0) / dt[:, None]  # d[k-1] is the paper's d_k
    v = np.zeros_like(q)
    same = (np.sign(d[:-1]) == np.sign(d[1:])) & (d[:-1] != 0)
    v[1:-1] = np.where(same, 0.5 * (d[:-1] + d[1:]), 0.0)
    return v[:, 0] if one_joint else v


def _waypoints(points, name: str) -> np.ndarray:
    q = as_float_array(points, name, unit="°")
    if q.ndim == 1:
        q = q[:, None]
    if q.ndim != 2:
        raise InvalidInputError(
            f"{name} must have shape (points, joints), one row of joint angles per point, got shape {q.shape}."
        )
    if q.shape[0] < 2:
        raise InvalidInputError(
            f"{name} needs at least two points (a start and a goal), got {q.shape[0]}: "
            "add the goal, or use ptp() for a single move."
        )
    if q.shape[1] < 1:
        raise InvalidInputError(f"{name} has no joints: give one column per joint.")
    return q


def _plan(
    points: np.ndarray,
    *,
    profile: str,
    servo,
    t1,
    boundary_margin: float,
    min_step: float,
    stacklevel: int,
    skip_still: bool = False,
) -> Trajectory:
    profile = as_choice(profile, "profile", PROFILES)
    joints = points.shape[1]
    servos = as_servos(servo, joints)
    v_min = _v_min(servos)
    step = _min_step(min_step)
    margin = as_scalar(boundary_margin, "boundary_margin", unit="°/s")
    if not 0 <= margin <= v_min.min():
        raise InvalidInputError(
            f"boundary_margin must lie between 0 and v_min = {v_min.min():g} °/s, got {margin:g}: "
            "joints start and stop at v_min - boundary_margin."
        )

    # 1. which joints move in which segment; a dropped small move is carried forward.
    last = points.shape[0] - 1
    starts_l, goals_l, moving_l = [], [], []
    notes: list[str] = []
    at = points[0].copy()
    for i in range(last):
        delta = points[i + 1] - at
        moves = np.abs(delta) >= step
        where = f" in segment {i + 1} (point {i + 1} to point {i + 2})" if last > 1 else ""
        if not moves.any():
            if skip_still and (delta != 0).any():
                notes.append(f"no joint would move {step:g}°{where}: that point is passed over.")
                continue
            what = f"in segment {i + 1} (point {i + 1} to point {i + 2})" if last > 1 else "in this move"
            raise NoMotionError(
                f"no joint moves at least {step:g}° {what}: from {np.round(at, 4).tolist()} "
                f"to {np.round(points[i + 1], 4).tolist()}. Drop the repeated point or move it further."
            )
        for j in np.flatnonzero((~moves) & (delta != 0)):
            notes.append(
                f"{_joint(j)} would move only {abs(delta[j]):.3g}°{where}, less than the servo's "
                f"smallest step of {step:g}°: it holds at {at[j]:.4g}°."
            )
        starts_l.append(at)
        at = np.where(moves, points[i + 1], at)
        goals_l.append(at)
        moving_l.append(moves)
    if not moving_l:
        raise NoMotionError(
            f"no joint moves at least {step:g}° anywhere from {np.round(points[0], 4).tolist()} "
            f"to {np.round(points[-1], 4).tolist()}: give a goal further away."
        )
    starts, goals, moving = np.array(starts_l), np.array(goals_l), np.array(moving_l)
    segments_n = len(moving_l)
    if len(notes) == 1:
        warnings.warn(notes[0], SmallMoveWarning, stacklevel=stacklevel)
    elif notes:
        shown = "; ".join(n.rstrip(".") for n in notes[:3]) + ("; ..." if len(notes) > 3 else ".")
        warnings.warn(
            f"{len(notes)} moves below the servo's smallest step were held and carried on "
            f"(see the trajectory's notes): {shown}",
            SmallMoveWarning,
            stacklevel=stacklevel,
        )

    # 2. travel times under the floor (eq 16), then any shorter time the caller asked for.
    distance = np.abs(goals - starts)
    limits = _floor_times(distance, moving, v_min).min(axis=1)
    durations = _durations(t1, limits)

    # 3. boundary and via velocities (eq 18-19 on the motion that really happens).
    direction = np.sign(goals - starts) * moving
    rest = direction * (v_min - margin)
    slopes = (goals - starts) / durations[:, None]
    v_start = rest.copy()
    v_end = rest.copy()
    for i in range(1, segments_n):  # the via point between segment i-1 and i
        through = (direction[i - 1] == direction[i]) & (direction[i] != 0)
        mean = 0.5 * (slopes[i - 1] + slopes[i])
        v_end[i - 1] = np.where(through, mean, rest[i - 1])
        v_start[i] = np.where(through, mean, rest[i])

    zero = np.zeros(joints)  # quintic end accelerations
    segments = tuple(
        build_segment(profile, starts[i], goals[i], v_start[i], v_end[i], zero, zero, float(durations[i]))
        for i in range(segments_n)
    )

    # 4. enough speed? Check each segment's exact velocity peak against every servo's limit.
    for i, seg in enumerate(segments):
        peak = seg.peak_velocity()
        for j in range(joints):
            if moving[i, j] and peak[j] > servos[j].v_max * (1 + 1e-9):
                shortest = int(np.argmin(_floor_times(distance[i], moving[i], v_min)))
                where = f" in segment {i + 1}" if segments_n > 1 else ""
                raise MotorLimitError(
                    f"{_joint(j)} would need {peak[j]:.1f} °/s{where} to move {distance[i, j]:.4g}° in "
                    f"{durations[i]:.4g} s, but servo '{servos[j].name}' reaches at most "
                    f"{servos[j].v_max:.1f} °/s. The time is set by {_joint(shortest)}'s "
                    f"{distance[i, shortest]:.4g}° move at v_min: move the joints separately, or "
                    "plan fewer, longer segments."
                )
    return Trajectory(segments, servos, moving, limits, margin, tuple(notes))


def _durations(t1, limits: np.ndarray) -> np.ndarray:
    if t1 is None:
        return limits.copy()
    tol = 1e-9
    values = as_float_array(t1, "t1", unit="s")
    if values.ndim == 0 or values.size == 1 and limits.size == 1:
        total = as_positive(values.reshape(-1)[0], "t1", why="a move needs time to happen.")
        if total > limits.sum() * (1 + tol):
            what = "t1,max" if limits.size == 1 else "the sum of the segments' t1,max"
            raise TravelTimeError(
                f"t1 = {total:g} s is longer than {what} = {limits.sum():.4g} s: the joint with the "
                "shortest move would fall below v_min and stall. Ask for a shorter t1, or leave it "
                "out to use t1,max."
            )
        return limits * min(1.0, total / limits.sum())
    values = values.ravel()
    if values.size != limits.size:
        raise InvalidInputError(
            f"t1 must be one total time or one time per segment ({limits.size}), got {values.size} values."
        )
    for i, (want, limit) in enumerate(zip(values, limits)):
        if want <= 0:
            raise InvalidInputError(f"t1 for segment {i + 1} must be a positive time in seconds, got {want:g}.")
        if want > limit * (1 + tol):
            raise TravelTimeError(
                f"t1 = {want:g} s for segment {i + 1} is longer than its t1,max = {limit:.4g} s: the "
                "joint with the shortest move would fall below v_min and stall. Ask for at most "
                f"{limit:.4g} s."
            )
    return values.astype(float)


def ptp(
    start,
    goal,
    *,
    robot=None,
    branch: str | None = None,
    profile: str = "cubic",
    servo=PAPER,
    t1: float | None = None,
    boundary_margin: float = BOUNDARY_MARGIN,
    min_step: float = MIN_STEP,
) -> Trajectory:
    """A synchronised point-to-point move from ``start`` to ``goal`` (joint angles, °).

    With ``robot`` (a Robot or its name), ``start`` and ``goal`` are poses instead, turned into
    joint angles by the robot's IK (``branch`` as in :meth:`~morolab.robots.Robot.ik`).

    Every moving joint starts and stops together after ``t1`` seconds (default and maximum:
    :func:`t1_max`), leaving and arriving at ``v_min - boundary_margin`` in its own direction.
    ``profile`` is ``'cubic'`` (eq 1-6) or ``'quintic'`` (eq 7-15, zero end accelerations);
    ``servo`` a :class:`~morolab.motor.Servo`, a preset name or one per joint.

    >>> import morolab as ml
    >>> move = ml.ptp([0, 0, 0], [53, 18, 30], profile="quintic")
    >>> move.peak_velocity().round(1)
    array([130.4,  29.9,  64.3])
    >>> ml.ptp([188.92, -3.77, 0], [137.38, 67.23, 0], robot="rrr-scara").waypoints.round(2)
    array([[27., 60., 33.],
           [ 2., 94., 92.]])
    """
    options = dict(profile=profile, servo=servo, t1=t1, boundary_margin=boundary_margin, min_step=min_step)
    if robot is not None:
        return _plan_poses(np.vstack([_pose(start, "start"), _pose(goal, "goal")]), robot, branch, options)
    _no_branch(branch)
    q0 = as_vector(start, "start")
    q1 = as_vector(goal, "goal", length=q0.size)
    return _plan(np.vstack([q0, q1]), stacklevel=3, **options)


def continuous_ptp(
    waypoints,
    *,
    robot=None,
    branch: str | None = None,
    profile: str = "cubic",
    servo=PAPER,
    t1=None,
    boundary_margin: float = BOUNDARY_MARGIN,
    min_step: float = MIN_STEP,
) -> Trajectory:
    """A move through ``waypoints`` (shape (points, joints), °) without stopping at via points.

    Each segment's time follows the velocity-floor rule of :func:`t1_max`; at a via point a joint
    keeps the mean of its neighbouring slopes, or comes to rest speed where it changes direction
    (eq 18-19). ``t1`` may be one total time (every segment shortened in proportion) or one time
    per segment, never longer than the floor allows. With ``robot``, the waypoints are poses,
    each turned into joint angles by IK (the solution nearest the previous point's).

    >>> import morolab as ml
    >>> move = ml.continuous_ptp([[0, 0], [30, 20], [60, 10]])
    >>> move.durations.round(3)
    array([0.725, 0.362])
    >>> move.segments[0].v1.round(2)    # joint 1 passes through; joint 2 arrives at rest speed to turn back
    array([62.08, 25.  ])
    """
    options = dict(profile=profile, servo=servo, t1=t1, boundary_margin=boundary_margin, min_step=min_step)
    if robot is not None:
        return _plan_poses(_pose(waypoints, "waypoints", many=True), robot, branch, options)
    _no_branch(branch)
    return _plan(_waypoints(waypoints, "waypoints"), stacklevel=3, **options)


def linear(
    start,
    goal,
    *,
    robot,
    resolution: float | None = 5.0,
    n: int | None = None,
    branch: str | None = None,
    profile: str = "cubic",
    servo=PAPER,
    t1=None,
    boundary_margin: float = BOUNDARY_MARGIN,
    min_step: float = MIN_STEP,
) -> Trajectory:
    """A linear move of the TCP from pose ``start`` to pose ``goal``, synchronised point by point
    (paper section 4.3.3 with the continuous PTP of 4.3.2, as in its Fig. 10).

    The points are every ``resolution`` mm on the line (or ``n`` of them, which then wins over the
    default resolution; eq 20-22) through the
    pose's positions in mm; a SCARA's rotation is spread evenly along it. Every point is solved
    by IK on one branch before anything is planned, so a line that leaves the workspace halfway
    is refused with the first point it cannot reach. A point at which no joint would move at
    least ``min_step`` is passed over (and said so in the notes).

    >>> import morolab as ml
    >>> move = ml.linear([188.92, -3.77, 0], [137.38, 67.23, 0], robot="rrr-scara", resolution=10)
    >>> move.path
    LinePath(n = 8 points after the start, 87.73 mm long, 10.97 mm apart)
    >>> move.waypoints.shape
    (9, 3)
    """
    from .robots import robot as get_robot

    r = get_robot(robot)
    if resolution is not None and n is not None:
        resolution = None  # n wins when both are given explicitly
    path, poses = line_poses(r, start, goal, resolution=resolution, n=n)
    q = r.ik_path(poses, branch=branch)
    options = dict(profile=profile, servo=servo, t1=t1, boundary_margin=boundary_margin, min_step=min_step)
    traj = _plan(q, stacklevel=3, skip_still=True, **options)
    _check_motion_limits(traj, r)
    return replace(traj, robot=r, poses=poses, path=path)


def line_poses(robot, start, goal, *, resolution: float | None = 5.0, n: int | None = None):
    """The poses of a linear move: the LinePath through the poses' positions in mm (eq 20-22)
    and, per point, the whole pose (a SCARA's rotation spread evenly along the line).

    >>> import morolab as ml
    >>> path, poses = line_poses(ml.robot("rrr-scara"), [150, 0, 0], [150, 20, 90], resolution=10)
    >>> poses
    array([[150.,   0.,   0.],
           [150.,  10.,  45.],
           [150.,  20.,  90.]])
    """
    p0, p1 = robot._poses(_pose(start, "start"), "start"), robot._poses(_pose(goal, "goal"), "goal")
    metric = np.array([u == "mm" for u in robot.pose_units])
    path = line_points(p0[metric], p1[metric], resolution=resolution, n=n)
    poses = p0 + path.s[:, None] * (p1 - p0)  # eq 20 on every coordinate; positions as in path
    poses[:, metric] = path.points
    return path, poses


def _pose(value, name: str, *, many: bool = False) -> np.ndarray:
    arr = as_float_array(value, name, unit="mm")
    if many:
        if arr.ndim != 2 or arr.shape[0] < 2:
            raise InvalidInputError(
                f"{name} must have shape (points, coordinates) with at least two poses, got shape {arr.shape}."
            )
        return arr
    if arr.ndim != 1:
        raise InvalidInputError(f"{name} must be one pose (a flat list of coordinates), got shape {arr.shape}.")
    return arr


def _no_branch(branch) -> None:
    if branch is not None:
        raise InvalidInputError("branch chooses an IK solution, so it needs robot=...: give the robot, or drop branch.")


def _plan_poses(poses: np.ndarray, robot, branch, options: dict) -> Trajectory:
    from .robots import robot as get_robot

    r = get_robot(robot)
    q = np.empty((poses.shape[0], r.joints))
    prev = None
    for i, pose in enumerate(r._poses(poses, "poses")):
        q[i] = r.ik(pose, branch=branch, near=prev)
        prev = q[i]
    traj = _plan(q, stacklevel=4, **options)
    _check_motion_limits(traj, r)
    return replace(traj, robot=r, poses=poses)


def _check_motion_limits(traj: Trajectory, robot) -> None:
    """Refuse a plan whose motion between in-limit waypoints would still leave a joint's range."""
    t = np.concatenate([start + np.linspace(0, seg.t1, 33) for start, seg in zip(traj.breaks[:-1], traj.segments)])
    q = traj.at(t).q
    bad = ~robot.within_limits(q)
    if bad.any():
        k = int(np.argmax(bad))
        raise UnreachableError(
            f"the planned motion breaks the {robot.name}'s limits at t = {t[k]:.4g} s although every "
            f"waypoint is inside: {robot.limit_problem(q[k])}. Move the via points away from the "
            "limit, or use fewer of them."
        )


def schedule(trajectory: Trajectory, slots: int = 10, *, sampling: str = "midpoint", servo=None) -> Schedule:
    """Divide each segment's travel time into ``slots`` equal parts and command one velocity,
    as PWM, per slot and joint (paper 4.3.1 B: "divide the total travel time t1 in k parts").

    The velocity of a slot is the planned one at its ``sampling`` instant: ``'midpoint'``
    (default: the slot's middle, the best single value for the whole slot, and never an end
    of the move, where the speed is below v_min by design), ``'start'``, or ``'end'`` (the
    published morobot library's choice, t = t1 (i + 1) / k). Then the floor applies: a moving
    joint is commanded at least v_min in its direction of travel, so its PWM is never inside the
    dead band; a joint that does not move in a segment gets PWM 0. At the end comes a stop
    (PWM 0 for every joint), which the published library never sent.

    ``servo`` overrides the calibration the trajectory was planned with.

    >>> import morolab as ml
    >>> sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), slots=4)
    >>> sched.pwm
    array([[15,  8,  8],
           [27,  8, 13],
           [27,  8, 13],
           [15,  8,  8]])
    """
    if not isinstance(trajectory, Trajectory):
        raise InvalidInputError(f"schedule() needs a Trajectory (from ptp() or continuous_ptp()), got {trajectory!r}.")
    k = as_count(slots, "slots")
    sampling = as_choice(sampling, "sampling", SAMPLINGS)
    servos = as_servos(servo if servo is not None else (trajectory.servos or PAPER), trajectory.joints)
    v_min = _v_min(servos)
    offset = {"midpoint": 0.5, "start": 0.0, "end": 1.0}[sampling]
    starts = trajectory.breaks[:-1]
    rows_t, rows_s, rows_seg, rows_plan = [], [], [], []
    for i, seg in enumerate(trajectory.segments):
        dt = seg.t1 / k
        local = (np.arange(k) + offset) * dt
        rows_t.append(starts[i] + np.arange(k) * dt)
        rows_s.append(starts[i] + local)
        rows_seg.append(np.full(k, i))
        rows_plan.append(_horner(_derivative_coefficients(seg.coefficients, 1), local))
    t = np.concatenate(rows_t)
    sample_t = np.concatenate(rows_s)
    segment = np.concatenate(rows_seg)
    planned = np.vstack(rows_plan)
    moving = trajectory.moving[segment]
    direction = np.stack([np.sign(s.q1 - s.q0) for s in trajectory.segments])[segment] * moving
    along = direction * planned  # speed in the direction of travel (negative if it backs up)
    raised = moving & (along < v_min)
    velocity = np.where(moving, direction * np.maximum(along, v_min), 0.0)
    pwm = np.zeros(velocity.shape, dtype=int)
    for s in dict.fromkeys(servos):  # each distinct servo once, on all of its joints
        cols = [j for j, other in enumerate(servos) if other == s]
        try:
            pwm[:, cols] = s.to_pwm(velocity[:, cols])
        except MotorLimitError:
            row, col = np.unravel_index(int(np.argmax(np.abs(velocity[:, cols]))), (len(t), len(cols)))
            j = cols[col]
            raise MotorLimitError(
                f"{_joint(j)} is commanded {velocity[row, j]:.1f} °/s at t = {t[row]:.4g} s, beyond servo "
                f"'{s.name}''s {s.v_max:.1f} °/s: plan the move for this servo."
            ) from None
    wp = trajectory.waypoints
    return Schedule(
        t, sample_t, planned, velocity, pwm, raised, segment, trajectory.duration, k, sampling, servos,
        start=wp[0].copy(), goal=wp[-1].copy(), robot=trajectory.robot,
    )


@dataclass(frozen=True, repr=False)
class LinePath:
    """Points on a straight line from ``start`` to ``goal`` (mm), paper eq 20-22.

    ``points`` has ``n + 1`` rows: the start, then the n points at ``s_i = i / n`` (eq 21), the
    last of which is the goal. The paper counts those n as its "intermediate points".

    >>> path = line_points([4, 5, 2], [10, 20, 5], n=8)
    >>> path
    LinePath(n = 8 points after the start, 16.43 mm long, 2.054 mm apart)
    >>> path.points[1]
    array([4.75 , 6.875, 2.375])
    """

    start: np.ndarray
    goal: np.ndarray
    points: np.ndarray
    n: int
    resolution: float | None

    @property
    def length(self) -> float:
        """Length of the line (mm)."""
        return float(np.linalg.norm(self.goal - self.start))

    @property
    def spacing(self) -> float:
        """Distance between neighbouring points (mm): length / n, at least the resolution."""
        return self.length / self.n

    @property
    def s(self) -> np.ndarray:
        """The line parameter of each point, 0 to 1 (eq 21)."""
        return np.arange(self.n + 1) / self.n

    def __repr__(self) -> str:
        return (
            f"LinePath(n = {self.n} point{'s' if self.n != 1 else ''} after the start, "
            f"{self.length:.4g} mm long, {self.spacing:.4g} mm apart)"
        )

    def plot(self, ax=None):
        """The line and its points in 3-D (paper Fig. 9); returns the Figure."""
        from .viz import plot_line

        return plot_line(self, ax=ax)


def line_points(start, goal, *, resolution: float | None = None, n: int | None = None) -> LinePath:
    """Points every ``resolution`` mm on the line from ``start`` to ``goal`` (or ``n`` of them).

    Give exactly one of ``resolution`` (mm) and ``n``. With a resolution,
    ``n = floor(length / resolution)`` (eq 22, rounded down so the points are at least
    ``resolution`` apart): the paper's Fig. 10 line of 123.76 mm at 5 mm gives 24 points,
    5.157 mm apart. ``start`` and ``goal`` are 2-D or 3-D positions (mm).

    >>> line_points([0, 0, 0], [123.76, 0, 0], resolution=5).n
    24
    """
    a = as_vector(start, "start", unit="mm")
    b = as_vector(goal, "goal", length=a.size, unit="mm")
    if a.size not in (2, 3):
        raise InvalidInputError(f"start and goal must be 2-D or 3-D positions in mm, got {a.size} coordinates.")
    length = float(np.linalg.norm(b - a))
    if length == 0:
        raise NoMotionError(f"start and goal are the same point {a.tolist()}: a line needs two distinct ends.")
    if (resolution is None) == (n is None):
        raise InvalidInputError("give exactly one of resolution (mm between points) and n (number of points).")
    if resolution is not None:
        res = as_positive(resolution, "resolution", unit="mm", why="the distance between points must be above 0 mm.")
        if res > length * (1 + 1e-12):
            raise InvalidInputError(
                f"resolution = {res:g} mm is longer than the line itself ({length:.4g} mm): "
                f"choose a resolution of at most {length:.4g} mm."
            )
        count = max(1, int(np.floor(length / res + 1e-9)))
    else:
        res = None
        count = as_count(n, "n")
    s = np.arange(count + 1) / count
    points = a + s[:, None] * (b - a)  # eq 20 with s_i = i / n (eq 21)
    return LinePath(a, b, points, count, res)
