"""Many point-to-point moves planned in one call, by the same steps and rules as :func:`ptp`
and :func:`schedule` (the same functions, on arrays of moves), with refusals reported per move."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._checks import as_choice, as_count, as_float_array
from ..move_batch import MoveBatch, Reasons
from ..errors import InvalidInputError, MotorLimitError, NoMotionError, TravelTimeError, UnreachableError
from ..profiles import evaluate, segment_coefficients
from ..robots import robot as get_robot
from .moves import held_notes, no_motion_message, speed_problems
from .options import PlanOptions, Resolved, options_from
from .sampling import OFFSETS, SAMPLINGS, SLOT_ARRAYS, sample_slots, slot_arrays, speed_message
from .timing import TOLERANCE, floor_times, too_long_message

__all__ = ["ptp_many", "MOVES_PER_CHUNK"]

#: Moves whose slots are worked out together (the moves themselves are planned all at once): it
#: bounds the temporary arrays (a few MB) of a huge batch. Fewer would not pay: a chunk is a strided
#: slice of the batch's slot arrays, which numpy copies through buffers, and each chunk repeats
#: some fifty calls (measured: 2048 moves a chunk cost 0.2 us a move more than one chunk of 10,000).
MOVES_PER_CHUNK = 16384


class _Rows(NamedTuple):
    """Steps 1-5 for every move of a batch, one row per move."""

    goal: np.ndarray
    moving: np.ndarray
    t1_max: np.ndarray
    t1: np.ndarray
    direction: np.ndarray
    rest: np.ndarray
    coefficients: np.ndarray
    a0: np.ndarray
    a1: np.ndarray
    notes: list


class _Refusals:
    """The first reason each move is refused for, and its error class."""

    def __init__(self, n: int):
        self.reasons = [""] * n
        self.errors: list[type | None] = [None] * n
        self.ok = np.ones(n, dtype=bool)
        self.later: dict[int, object] = {}

    def refuse(self, i: int, error: type, reason: str) -> None:
        if self.ok[i]:
            self.errors[i], self.reasons[i] = error, reason
            self.ok[i] = False

    def refuse_later(self, i: int, error: type, words) -> None:
        """Refuse move i now; ``words()`` gives the reason when it is first read."""
        if self.ok[i]:
            self.errors[i] = error
            self.ok[i] = False
            self.later[i] = words

    def part(self, start: int, stop: int) -> "_Part":
        return _Part(self, start, min(stop, len(self.ok)))


class _Part:
    """The refusals of moves start..stop of a batch, indexed from 0."""

    def __init__(self, whole: _Refusals, start: int, stop: int):
        self.whole, self.start = whole, start
        self.ok = whole.ok[start:stop]  # a view: refusals show at once

    def refuse(self, i: int, error: type, reason: str) -> None:
        self.whole.refuse(self.start + i, error, reason)


def _pairs(starts, goals, name0: str, name1: str, width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Starts and goals as (N, columns) arrays; one row on either side stands for all."""
    a = as_float_array(starts, name0)
    b = as_float_array(goals, name1)
    a, b = (x[None, :] if x.ndim == 1 else x for x in (a, b))
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or a.shape[1] == 0:
        raise InvalidInputError(
            f"{name0} and {name1} must have shape (moves, columns) with the same columns (or one row "
            f"for all moves), got shapes {np.shape(starts)} and {np.shape(goals)}."
        )
    if width is not None and a.shape[1] != width:
        raise InvalidInputError(f"{name0} needs {width} values per move, got {a.shape[1]}.")
    try:
        return tuple(np.array(x, order="F") for x in np.broadcast_arrays(a, b))  # joint by joint: see ptp_many
    except ValueError:
        raise InvalidInputError(
            f"{name0} has {a.shape[0]} moves and {name1} {b.shape[0]}: give as many of each, or one for all."
        ) from None


def _joints_from_poses(robot, p0: np.ndarray, p1: np.ndarray, branch, out: _Refusals):
    """IK of every start and goal pose, the goal's solution nearest its start's, as ptp does."""
    q0 = np.zeros((len(p0), robot.joints))
    q1 = np.zeros_like(q0)
    first = robot.reachable(p0, branch=branch)
    reach = first & robot.reachable(p1, branch=branch)
    for i in np.flatnonzero(~reach):
        out.refuse_later(int(i), UnreachableError, _ik_words(robot, p0[i] if not first[i] else p1[i], branch))
    if reach.any():
        q0[reach] = robot.ik(p0[reach], branch=branch)
        q1[reach] = robot.ik(p1[reach], branch=branch, near=q0[reach])
    return q0, q1


def _ik_words(robot, pose: np.ndarray, branch):
    """What ptp would say of an unreachable pose: the robot's own IK error."""

    def words() -> str:
        try:
            robot.ik(pose, branch=branch)
        except UnreachableError as err:
            return str(err)
        return "unreachable"  # pragma: no cover - reachable() and ik() agree

    return words


def _travel_times(t1, limits: np.ndarray, out: _Refusals) -> np.ndarray:
    """Each move's t1: its t1,max, or the asked time where the floor allows it (refused if not)."""
    if t1 is None:
        return limits.copy()
    asked = np.broadcast_to(as_float_array(t1, "t1", unit="s"), limits.shape).astype(float)
    if (asked <= 0).any():
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {float(asked[asked <= 0][0]):g}.")
    for i in np.flatnonzero(asked > limits * (1 + TOLERANCE)):
        if np.isfinite(limits[i]):
            out.refuse(int(i), TravelTimeError, too_long_message(asked[i], limits[i]))
    return np.minimum(asked, limits)  # as ptp: the time asked, at most t1,max


def _motion_limits(robot, coefficients, times, ok, out: _Refusals) -> None:
    """Refuse a move that leaves the robot's joint limits between its in-limit ends."""
    s = np.linspace(0.0, 1.0, 33)
    t = times[:, None] * s[None, :]
    q = evaluate(coefficients[:, None, :, :], t[:, :, None], outer=False)  # (N, 33, joints)
    bad = ~robot.within_limits(np.nan_to_num(q)) & ok[:, None]
    for i in np.flatnonzero(bad.any(axis=1)):
        k = int(np.argmax(bad[i]))
        out.refuse(int(i), UnreachableError, (
            f"the planned motion breaks the {robot.name}'s limits at t = {t[i, k]:.4g} s although every "
            f"waypoint is inside: {robot.limit_problem(q[i, k])}. Move the via points away from the "
            "limit, or use fewer of them."
        ))


def _schedule_rows(plan: Resolved, rows: _Rows, k: int, offset: float, out: _Refusals) -> dict[str, np.ndarray]:
    """The slots of every move, a chunk at a time, written into the batch's arrays; a refused move
    gets no commands, and one whose command the servo cannot make is refused with the single
    call's words."""
    n, joints = rows.goal.shape
    arrays = slot_arrays(n, k, joints)
    direction = rows.direction * out.ok[:, None]
    for i in range(0, n, MOVES_PER_CHUNK):
        part = slice(i, min(n, i + MOVES_PER_CHUNK))
        got, too_fast = sample_slots(rows.coefficients[part], rows.t1[part], np.zeros(part.stop - i), direction[part],
                                     k, offset, plan.servos, {name: a[:, part] for name, a in arrays.items()})
        for m in np.flatnonzero(too_fast):
            out.refuse(i + int(m), MotorLimitError, speed_message(got["velocity"][m], got["slot_t"][m], plan.servos))
            got["pwm"][m] = 0
    return {name: arrays[name].swapaxes(0, 1) for name in SLOT_ARRAYS}


def _plan_rows(plan: Resolved, q0: np.ndarray, q1: np.ndarray, out: _Refusals) -> _Rows:
    """Steps 1-5 of :mod:`.moves` on N one-segment moves at once."""
    delta = q1 - q0
    moving = np.abs(delta) >= plan.min_step
    for i in np.flatnonzero(~moving.any(axis=1)):
        out.refuse(int(i), NoMotionError, no_motion_message(plan.min_step, "in this move", q0[i], q1[i]))
    goal = np.where(moving, q1, q0)
    held = ~moving & (delta != 0)
    notes = [()] * len(q0)
    for i in np.flatnonzero(held.any(axis=1)):
        notes[i] = tuple(held_notes(delta[i], moving[i], q0[i], plan.min_step))
    travel = goal - q0
    limits = floor_times(np.abs(travel), moving, plan.v_min).min(axis=1)
    times = _travel_times(plan.t1, limits, out)
    np.putmask(times, ~(out.ok & np.isfinite(times)), 1.0)  # refused rows: any finite time
    direction = np.sign(travel) * moving
    rest = direction * (plan.v_min - plan.boundary_margin)
    zero = np.zeros_like(q0)
    coefficients, a0, a1 = segment_coefficients(plan.profile, q0, goal, rest, rest, zero, zero, times)
    for i, problem in speed_problems(coefficients, times, q0, goal, moving, plan, many_segments=False).items():
        out.refuse(i, MotorLimitError, problem)
    return _Rows(goal, moving, limits, times, direction, rest, coefficients, a0, a1, notes)


def ptp_many(starts, goals, *, robot=None, branch: str | None = None, slots: int = 10,
             sampling: str = "midpoint", options: PlanOptions | None = None, **planning) -> MoveBatch:
    """N synchronised point-to-point moves, planned and scheduled in one call.

    ``starts`` and ``goals`` have shape (N, joints) (one row on either side stands for every
    move); with ``robot`` they are poses, solved by IK as :func:`ptp` does. The planning keywords
    are :func:`ptp`'s (:class:`PlanOptions`; ``t1`` may be one time or one per move), ``slots``
    and ``sampling`` :func:`schedule`'s. Row i of the result is exactly ``ptp(starts[i],
    goals[i], ...)`` scheduled with ``schedule(..., slots)``; a move either would refuse is
    marked in ``ok`` with the same reason, and the rest of the batch is planned.

    >>> import morolab as ml
    >>> targets = [[150, -100, 0], [180, 60, 0], [300, 0, 0]]
    >>> batch = ml.ptp_many([209, 0, 0], targets, robot="rrr-scara")
    >>> batch.ok, batch.t1.round(3)
    (array([ True,  True, False]), array([0.713, 0.283,   nan]))
    >>> batch.refused[0][1]
    'UnreachableError'
    """
    chosen = options_from(options, planning, "ptp_many")
    k = as_count(slots, "slots")
    sampling = as_choice(sampling, "sampling", SAMPLINGS)
    r = None if robot is None else get_robot(robot)
    if r is None:
        if branch is not None:
            raise InvalidInputError("branch chooses an IK solution, so it needs robot=...: give the robot, or drop branch.")
        q0, q1 = _pairs(starts, goals, "starts", "goals")
        out, poses = _Refusals(len(q0)), None
    else:
        p0, p1 = _pairs(starts, goals, "starts", "goals", width=len(r.pose_names))
        out, poses = _Refusals(len(p0)), np.stack([p0, p1], axis=1)
        q0, q1 = _joints_from_poses(r, p0, p1, branch, out)
    plan = chosen.resolve(q0.shape[1])
    q0, q1 = np.asfortranarray(q0), np.asfortranarray(q1)  # joint by joint: every pass runs over all the moves
    rows = _plan_rows(plan, q0, q1, out)
    if r is not None:
        for i in range(0, len(q0), MOVES_PER_CHUNK):
            part = slice(i, i + MOVES_PER_CHUNK)
            _motion_limits(r, rows.coefficients[part], rows.t1[part], out.ok[part].copy(), out.part(i, i + MOVES_PER_CHUNK))
    slots = _schedule_rows(plan, rows, k, OFFSETS[sampling], out)
    refused = ~out.ok
    rows.coefficients[refused] = np.nan
    return MoveBatch(
        plan.profile, plan.servos, plan.boundary_margin, k, sampling, q0, rows.goal, rows.moving,
        np.where(refused, np.nan, rows.t1), rows.t1_max, rows.rest, rows.rest.copy(order="K"), rows.a0, rows.a1,
        rows.coefficients, *(slots[name] for name in SLOT_ARRAYS), out.ok.copy(), Reasons(out.reasons, out.later),
        tuple(out.errors), tuple(rows.notes), r, poses,
    )
