"""From joint waypoints to a Trajectory: the steps of the paper's section 4.3, each a function.

1. :func:`split_moves`: which joint moves in which segment (a move below the servo's smallest
   step is held and carried into the next segment);
2. travel times under the floor (:mod:`.timing`, eq 16);
3. boundary and via velocities (:mod:`.via`, eq 18-19);
4. the polynomials (:func:`~morolab.profiles.segment_coefficients`, eq 1-15);
5. :func:`speed_problems`: every segment within the servos' top speed.

The rules, all in one place:

- A joint whose move is below ``min_step`` (1° for the Smart Servo) does not move: it holds its
  position, gets no PWM, and a :class:`~morolab.errors.SmallMoveWarning` says so.
- A segment's travel time is at most t1,max = min over moving joints of |Δq| / v_min: longer, and
  the shortest joint would have to run below v_min. A caller may ask for less, never more.
- A joint starts and stops at ``v_min - boundary_margin`` (paper: "slightly below the minimum
  velocity"), signed with its direction; at a via point it passes through with eq 18-19 (the rest
  speed where it changes direction).
- If a segment needs more speed than the servo has, planning stops with an error.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._checks import as_float_array
from ..errors import InvalidInputError, MotorLimitError, NoMotionError, SmallMoveWarning
from ..profiles import Segment, peak_speeds, segment_coefficients, speed_bound
from ..trajectory import Trajectory
from .options import PlanOptions, Resolved
from .timing import durations, floor_times
from .via_points import through_velocities

__all__ = ["Moves", "split_moves", "plan_waypoints", "SpeedProblems", "speed_problems", "speed_words", "as_waypoints",
           "no_motion_message", "held_notes"]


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


def speed_problems(coefficients: np.ndarray, times: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                   moving: np.ndarray, plan: Resolved) -> SpeedProblems:
    """Step 5, for segments of shape (segments, joints): the segments in which a joint's exact
    velocity peak exceeds its servo's top speed, with the numbers that say why, all on arrays."""
    v_max = np.array([s.v_max for s in plan.servos]) * (1 + 1e-9)
    unsure = moving & (speed_bound(coefficients, times) > v_max)  # where the bound is within, the peak is
    peaks = np.zeros_like(unsure, dtype=float)  # laid out as the moves are (a batch: joint by joint)
    rows = np.flatnonzero(unsure.any(axis=1))
    if rows.size:
        peaks[rows] = peak_speeds(coefficients[rows], times[rows, None])
    over = unsure & (peaks > v_max)
    rows = np.flatnonzero(over.any(axis=1))
    joint = np.argmax(over[rows], axis=1)
    distance = np.abs(goals[rows] - starts[rows])
    shortest = np.argmin(floor_times(distance, moving[rows], plan.v_min), axis=1)
    each = np.arange(rows.size)
    return SpeedProblems(rows, joint, peaks[rows, joint], distance[each, joint], times[rows], shortest,
                         distance[each, shortest])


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


def segments_from(plan: Resolved, coefficients, times, starts, goals, v_start, v_end, a0, a1) -> tuple[Segment, ...]:
    """The Segment objects of a plan's arrays (one row per segment)."""
    a0 = np.broadcast_to(a0, starts.shape)
    a1 = np.broadcast_to(a1, starts.shape)
    return tuple(
        Segment(plan.profile, coefficients[i], float(t), starts[i].copy(), goals[i].copy(), v_start[i].copy(),
                v_end[i].copy(), a0[i].copy(), a1[i].copy())
        for i, t in enumerate(times)
    )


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
    v_start, v_end = through_velocities(slopes, direction * (plan.v_min - plan.boundary_margin))
    zero = np.zeros(moves.starts.shape)  # quintic end accelerations
    coefficients, a0, a1 = segment_coefficients(plan.profile, moves.starts, moves.goals, v_start, v_end, zero, zero, times)
    problems = speed_problems(coefficients, times, moves.starts, moves.goals, moves.moving, plan)
    if problems.rows.size:
        first = {name: values[0] for name, values in problems.numbers().items()}
        raise MotorLimitError(speed_words(plan.servos, **first, segment=problems.rows[0] if len(times) > 1 else None))
    segments = segments_from(plan, coefficients, times, moves.starts, moves.goals, v_start, v_end, a0, a1)
    return Trajectory(segments, plan.servos, moves.moving, limits, plan.boundary_margin, moves.notes)
