"""From joint waypoints to a Trajectory: the steps of the paper's section 4.3, each a function.

1. :func:`split_moves`: which joint moves in which segment (a move below the servo's smallest
   step is held and carried into the next segment);
2. travel times under the floor (:mod:`.timing`, eq 16);
3. boundary and via velocities (:mod:`.via_points`, eq 18-19, or the profile's own);
4. each joint's pieces, from the profile (:mod:`morolab.profiles`; eq 1-15 for the paper's);
5. :func:`shape_problems`, :func:`speed_problems`, :func:`turn_problems`: every segment within
   the profile's own limits, the servos' top speed, and the floor (no turn inside a segment).

The rules, all in one place:

- A joint whose move is below ``min_step`` (1° for the Smart Servo) does not move: it holds its
  position, gets no PWM, and a :class:`~morolab.errors.SmallMoveWarning` says so.
- A segment's travel time is at most t1,max = min over moving joints of |Δq| / v_min: longer, and
  the shortest joint would have to run below v_min. A caller may ask for less, never more.
- A joint starts and stops at ``v_min - boundary_margin`` (paper: "slightly below the minimum
  velocity"), signed with its direction; at a via point it passes through with eq 18-19 (the rest
  speed where it changes direction).
- If a segment needs more speed than the servo has, planning stops with an error.
- A joint's commands are at least v_min in its direction of travel (the floor), which a motion
  that turns back inside a segment cannot follow: where a profile's lowest speed along the way
  falls below zero, the plan says so in its notes and a FloorWarning (the paper's cubic does,
  in about a third of random continuous moves: eq 18-19 give it via velocities it overshoots
  with; the spline's via velocities may too).
- A profile with limits of its own (a trapezoid's acceleration, an S-curve's) refuses a segment
  it cannot shape within them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._checks import as_float_array
from ..errors import (FloorWarning, InvalidInputError, MotorLimitError, NoMotionError, ProfileLimitError,
                      SmallMoveWarning)
from ..profiles import Pieces, Segment, speed_bounds
from ..trajectory import Trajectory
from .options import PlanOptions, Resolved
from .timing import durations, floor_times
from .via_points import through_velocities

__all__ = ["Moves", "split_moves", "plan_waypoints", "SpeedProblems", "speed_problems", "speed_words", "as_waypoints",
           "no_motion_message", "held_notes", "Boundaries", "Shaped", "shape_segments", "first_problems",
           "TurnProblems",
           "turn_problems", "turn_words", "turn_notes"]


def _joint(j: int) -> str:
    return f"joint {j + 1}"


@dataclass(frozen=True)
class Moves:
    """What each segment really moves: ``starts`` and ``goals`` (segments, joints) in °, which
    joints ``moving``, and ``notes`` on the small moves that were held."""

    starts: np.ndarray
    goals: np.ndarray
    moving: np.ndarray
    notes: tuple[str, ...]


def as_waypoints(points, name: str) -> np.ndarray:
    """Joint waypoints as a (points, joints) array of at least two rows."""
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


def _segment_name(i: int, last: int) -> str:
    return f" in segment {i + 1} (point {i + 1} to point {i + 2})" if last > 1 else ""


def no_motion_message(step: float, where: str, start: np.ndarray, goal: np.ndarray) -> str:
    """Why a segment in which no joint moves a whole step is refused."""
    return (
        f"no joint moves at least {step:g}° {where}: from {np.round(start, 4).tolist()} to "
        f"{np.round(goal, 4).tolist()}. Drop the repeated point or move it further."
    )


def held_notes(delta: np.ndarray, moves: np.ndarray, at: np.ndarray, step: float, where: str = "") -> list[str]:
    """A note for each joint whose move below the servo's smallest step is held."""
    return [
        f"{_joint(j)} would move only {abs(delta[j]):.3g}°{where}, less than the servo's "
        f"smallest step of {step:g}°: it holds at {at[j]:.4g}°."
        for j in np.flatnonzero((~moves) & (delta != 0))
    ]


def split_moves(points: np.ndarray, step: float, *, skip_still: bool = False) -> Moves:
    """Step 1: per segment, the joints that move at least ``step`` degrees. A smaller move is
    held (noted) and carried forward; a segment where nothing moves is refused, or passed over
    with ``skip_still`` (for the points of a line)."""
    last = points.shape[0] - 1
    starts, goals, moving, notes = [], [], [], []
    at = points[0].copy()
    for i in range(last):
        delta = points[i + 1] - at
        moves = np.abs(delta) >= step
        where = _segment_name(i, last)
        if not moves.any():
            if skip_still and (delta != 0).any():
                notes.append(f"no joint would move {step:g}°{where}: that point is passed over.")
                continue
            raise NoMotionError(no_motion_message(step, where.strip() or "in this move", at, points[i + 1]))
        notes += held_notes(delta, moves, at, step, where)
        starts.append(at)
        at = np.where(moves, points[i + 1], at)
        goals.append(at)
        moving.append(moves)
    if not moving:
        raise NoMotionError(
            f"no joint moves at least {step:g}° anywhere from {np.round(points[0], 4).tolist()} "
            f"to {np.round(points[-1], 4).tolist()}: give a goal further away."
        )
    return Moves(np.array(starts), np.array(goals), np.array(moving), tuple(notes))


def warn_small_moves(notes: tuple[str, ...], stacklevel: int) -> None:
    """One SmallMoveWarning for the held moves (the first three named)."""
    if len(notes) == 1:
        warnings.warn(notes[0], SmallMoveWarning, stacklevel=stacklevel + 1)
    elif notes:
        shown = "; ".join(n.rstrip(".") for n in notes[:3]) + ("; ..." if len(notes) > 3 else ".")
        warnings.warn(
            f"{len(notes)} moves below the servo's smallest step were held and carried on "
            f"(see the trajectory's notes): {shown}",
            SmallMoveWarning,
            stacklevel=stacklevel + 1,
        )


class SpeedProblems(NamedTuple):
    """The segments that need more speed than a servo has (``rows``, ascending) and, one per
    row, the numbers :func:`speed_words` says why with: the first ``joint`` too fast and the
    ``peak`` (°/s) it would need to move ``distance`` (°) in ``time`` (s), and the ``shortest``
    joint, whose ``shortest_distance`` (°) at v_min set that time."""

    rows: np.ndarray
    joint: np.ndarray
    peak: np.ndarray
    distance: np.ndarray
    time: np.ndarray
    shortest: np.ndarray
    shortest_distance: np.ndarray

    def numbers(self) -> dict[str, np.ndarray]:
        """Everything but the rows, by the names :func:`speed_words` takes."""
        return dict(zip(self._fields[1:], self[1:]))


class Boundaries(NamedTuple):
    """What a profile shapes: each segment's ``q0``, ``q1`` (°), ``v0``, ``v1`` (°/s) of shape
    (segments, joints) and travel time ``t1`` (s, (segments,))."""

    q0: np.ndarray
    q1: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    t1: np.ndarray

    def take(self, rows) -> "Boundaries":
        return Boundaries(*(x[rows] for x in self))


class Shaped(NamedTuple):
    """Step 4's result for every segment: the profile's ``pieces``, the accelerations ``a0``,
    ``a1`` each joint starts and ends with (°/s²), the joints the profile cannot shape within its
    own limits (``problems``, None if none), and bounds on each joint's peak speed (``top``) and
    on its lowest speed along its way (``low``), all (segments, joints)."""

    pieces: Pieces
    a0: np.ndarray
    a1: np.ndarray
    problems: object
    top: np.ndarray
    low: np.ndarray


def shape_segments(plan: Resolved, ends: Boundaries, way: np.ndarray) -> Shaped:
    """Step 4: the profile's pieces of every segment, and what step 5 checks them with, each
    joint's ``way`` (+1, -1, or 0 where it does not move) given. The bounds come from the
    pieces' Bernstein coefficients (:func:`~morolab.profiles.speed_bounds`): where they clear
    the servo and the floor, the profile's exact speeds need not be asked."""
    pieces = plan.profile.pieces(*ends)
    a0, a1 = plan.profile.end_accelerations(pieces)
    if pieces.count == 1:
        top, low = speed_bounds(pieces.coefficients[..., 0, :], ends.t1[:, None], way)
    else:
        top, low = speed_bounds(pieces.coefficients, pieces.lengths, way[..., None])
        top, low = top.max(axis=-1), low.min(axis=-1)
    return Shaped(pieces, a0, a1, plan.profile.problems(*ends), top, low)


def first_problems(mask: np.ndarray, numbers: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """The segments with a problem in ``mask`` (segments, joints), the first joint of each, and
    that joint's ``numbers`` (each an array (segments, joints)), row by row."""
    rows = np.flatnonzero(mask.any(axis=1))
    joint = np.argmax(mask[rows], axis=1)
    return rows, joint, {name: np.broadcast_to(v, mask.shape)[rows, joint] for name, v in numbers.items()}


def speed_problems(shaped: Shaped, ends: Boundaries, moving: np.ndarray, plan: Resolved) -> SpeedProblems:
    """Step 5, for segments of shape (segments, joints): the segments in which a joint's exact
    velocity peak exceeds its servo's top speed, with the numbers that say why, all on arrays.
    The peaks come from the profile, where the bound does not clear them."""
    v_max = np.array([s.v_max for s in plan.servos]) * (1 + 1e-9)
    unsure = moving & (shaped.top > v_max)  # where the bound is within, the peak is
    peaks = np.zeros_like(unsure, dtype=float)  # laid out as the moves are (a batch: joint by joint)
    rows = np.flatnonzero(unsure.any(axis=1))
    if rows.size:
        peaks[rows] = plan.profile.peak_speed(*ends.take(rows), pieces=shaped.pieces.take(rows))
    over = unsure & (peaks > v_max)
    rows, joint, _ = first_problems(over, {})
    distance = np.abs(ends.q1[rows] - ends.q0[rows])
    shortest = np.argmin(floor_times(distance, moving[rows], plan.v_min), axis=1)
    each = np.arange(rows.size)
    return SpeedProblems(rows, joint, peaks[rows, joint], distance[each, joint], ends.t1[rows], shortest,
                         distance[each, shortest])


class TurnProblems(NamedTuple):
    """The segments in which a joint would turn back (``rows``), with the first such ``joint``
    and its ``lowest`` speed along its way (°/s, below 0)."""

    rows: np.ndarray
    joint: np.ndarray
    lowest: np.ndarray

    def numbers(self) -> dict[str, np.ndarray]:
        return {"joint": self.joint, "lowest": self.lowest}


def turn_problems(shaped: Shaped, ends: Boundaries, moving: np.ndarray, plan: Resolved) -> TurnProblems:
    """The floor's rule on the profile's lowest speed: the segments in which a moving joint's
    speed along its way falls below zero (it turns back against its commands)."""
    unsure = moving & (shaped.low < 0)  # where the bound is above 0, the lowest speed is
    if not unsure.any():  # the usual case: every bound clears 0
        nothing = np.zeros(0, dtype=np.intp)
        return TurnProblems(nothing, nothing, np.zeros(0))
    rows = np.flatnonzero(unsure.any(axis=1))
    lowest = np.zeros(unsure.shape)
    if rows.size:
        sub = ends.take(rows)
        scale = 1e-9 * (np.abs(sub.v0) + np.abs(sub.v1) + np.abs(sub.q1 - sub.q0) / sub.t1[:, None])
        exact = plan.profile.lowest_speed(*sub, pieces=shaped.pieces.take(rows))
        lowest[rows] = np.where(exact < -scale, exact, 0.0)  # rounding below 0 is no turn
    rows, joint, numbers = first_problems(unsure & (lowest < 0), {"lowest": lowest})
    return TurnProblems(rows, joint, numbers["lowest"])


def turn_words(profile: str, joint: int, lowest: float, segment: int | None = None) -> str:
    """The note on a segment in which a joint would turn back."""
    where = "" if segment is None else f" in segment {segment + 1}"
    return (
        f"{_joint(joint)} turns back{where}: its {profile} motion falls to {lowest:.1f} °/s along its way, and "
        "its commands, at least v_min in its direction of travel (the floor), run on. Space the via points more "
        "evenly, or add one where it turns."
    )


def turn_notes(plan: Resolved, shaped: Shaped, ends: Boundaries, moving: np.ndarray) -> tuple[str, ...]:
    """The notes on the segments of one plan in which a joint turns back (one per segment)."""
    turns = turn_problems(shaped, ends, moving, plan)
    many = len(ends.t1) > 1
    return tuple(turn_words(str(plan.profile), int(j), float(low), int(row) if many else None)
                 for row, j, low in zip(turns.rows, turns.joint, turns.lowest))


def speed_words(servos, joint: int, peak: float, distance: float, time: float, shortest: int,
                shortest_distance: float, segment: int | None = None) -> str:
    """Why a segment (numbered from 0, or None for a single move) is too fast for a servo: the
    numbers of :class:`SpeedProblems` in a sentence."""
    where = "" if segment is None else f" in segment {segment + 1}"
    return (
        f"{_joint(joint)} would need {peak:.1f} °/s{where} to move {distance:.4g}° in "
        f"{time:.4g} s, but servo '{servos[joint].name}' reaches at most {servos[joint].v_max:.1f} °/s. "
        f"The time is set by {_joint(shortest)}'s {shortest_distance:.4g}° move at v_min: "
        "move the joints separately, or plan fewer, longer segments."
    )


def segments_from(plan: Resolved, pieces: Pieces, ends: Boundaries, a0, a1) -> tuple[Segment, ...]:
    """The Segment objects of a plan's arrays (one row per segment)."""
    a0 = np.broadcast_to(a0, ends.q0.shape)
    a1 = np.broadcast_to(a1, ends.q0.shape)
    name = str(plan.profile)
    return tuple(
        Segment(name, pieces.take(i), float(t), *(x[i].copy() for x in ends[:4]), a0[i].copy(), a1[i].copy())
        for i, t in enumerate(ends.t1)
    )


def check_segments(plan: Resolved, shaped: Shaped, ends: Boundaries, moving: np.ndarray) -> None:
    """Step 5 on one plan: the first problem of the profile's limits or the servos' speed, as the
    error a student reads."""
    many, problems = len(ends.t1) > 1, shaped.problems
    if problems is not None:
        rows, joint, numbers = first_problems(problems.joints & moving, problems.numbers)
        if rows.size:
            where = f" in segment {rows[0] + 1}" if many else ""
            first = {k: v[0] for k, v in numbers.items()}
            raise ProfileLimitError(plan.profile.problem_words(int(joint[0]), where, **first))
    speed = speed_problems(shaped, ends, moving, plan)
    if speed.rows.size:
        first = {name: values[0] for name, values in speed.numbers().items()}
        raise MotorLimitError(speed_words(plan.servos, **first, segment=speed.rows[0] if many else None))


def plan_waypoints(points: np.ndarray, options: PlanOptions, *, skip_still: bool = False,
                   stacklevel: int = 2) -> Trajectory:
    """Steps 1-5 on joint waypoints of shape (points, joints)."""
    plan = options.resolve(points.shape[1])
    moves = split_moves(points, plan.min_step, skip_still=skip_still)
    warn_small_moves(moves.notes, stacklevel + 1)
    distance = np.abs(moves.goals - moves.starts)
    limits = floor_times(distance, moves.moving, plan.v_min).min(axis=1)
    times = durations(plan.t1, limits)
    direction = np.sign(moves.goals - moves.starts) * moves.moving
    slopes = (moves.goals - moves.starts) / times[:, None]
    rest = direction * (plan.v_min - plan.boundary_margin)
    via = plan.profile.via_velocities(slopes, times, rest)
    v_start, v_end = through_velocities(slopes, rest) if via is None else via
    ends = Boundaries(moves.starts, moves.goals, v_start, v_end, times)
    shaped = shape_segments(plan, ends, direction)
    check_segments(plan, shaped, ends, moves.moving)
    turns = turn_notes(plan, shaped, ends, moves.moving)
    if turns:
        more = f" ({len(turns) - 1} more in the trajectory's notes)" if len(turns) > 1 else ""
        warnings.warn(turns[0] + more, FloorWarning, stacklevel=stacklevel + 1)
    segments = segments_from(plan, shaped.pieces, ends, shaped.a0, shaped.a1)
    return Trajectory(segments, plan.servos, moves.moving, limits, plan.boundary_margin, moves.notes + turns)
