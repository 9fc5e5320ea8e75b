"""Many point-to-point moves planned in one call, by the same steps and rules as :func:`ptp`
and :func:`schedule` (the same functions, on arrays of moves), with refusals reported per move."""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import numpy as np

from .._checks import as_choice, as_count, as_float_array
from ..move_batch import MoveBatch, Note, Notes, Reasons, Refusal
from ..errors import (InvalidInputError, MotorLimitError, NoMotionError, ProfileLimitError, TravelTimeError,
                      UnreachableError)
from ..profiles import Pieces, evaluate_pieces
from ..robots import robot as get_robot
from ..trajectory import motion_limit_message
from .moves import (Boundaries, Shaped, first_problems, held_notes, no_motion_message, shape_segments,
                    speed_problems, speed_words, turn_problems, turn_words)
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
    pieces: Pieces
    a0: np.ndarray
    a1: np.ndarray
    notes: Notes


class _Refusals:
    """The first reason each move is refused for: a code per move, each code a :class:`Refusal`
    (its error class, its words and their numbers, in arrays)."""

    def __init__(self, n: int):
        self.ok = np.ones(n, dtype=bool)
        self.codes = np.zeros(n, dtype=np.uint8)
        self.kinds: list[Refusal] = []

    def refuse(self, refused: np.ndarray, kind: Refusal) -> None:
        """Refuse the moves marked in ``refused`` (a mask over the batch) that no earlier step
        refused, for ``kind``."""
        new = refused & self.ok
        if new.any():
            self.kinds.append(kind)
            self.codes[new] = len(self.kinds)
            self.ok &= ~new

    def refuse_rows(self, kind: Refusal) -> None:
        """Refuse the moves of ``kind.rows``."""
        refused = np.zeros_like(self.ok)
        refused[kind.rows] = True
        self.refuse(refused, kind)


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
    out.refuse(~reach, Refusal(UnreachableError, partial(_robot_words, partial(robot.ik, branch=branch)),
                               {"pose": np.where(first[:, None], p1, p0)}))  # ptp solves the start first
    if reach.any():
        q0[reach] = robot.ik(p0[reach], branch=branch)
        q1[reach] = robot.ik(p1[reach], branch=branch, near=q0[reach])
    return q0, q1


def _robot_words(check, **numbers) -> str:
    """What a robot's own ``check`` raises for one move's numbers: the single call's words."""
    try:
        check(**numbers)
    except UnreachableError as err:
        return str(err)
    return "unreachable"  # pragma: no cover - the batch refuses only what the robot's check refuses


def _travel_times(t1, limits: np.ndarray, out: _Refusals) -> np.ndarray:
    """Each move's t1: its t1,max, or the asked time where the floor allows it (refused if not)."""
    if t1 is None:
        return limits.copy()
    asked = np.broadcast_to(as_float_array(t1, "t1", unit="s"), limits.shape).astype(float)
    if (asked <= 0).any():
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {float(asked[asked <= 0][0]):g}.")
    too_long = (asked > limits * (1 + TOLERANCE)) & np.isfinite(limits)  # no finite limit: nothing moves
    out.refuse(too_long, Refusal(TravelTimeError, too_long_message, {"total": asked, "limit": limits}))
    return np.minimum(asked, limits)  # as ptp: the time asked, at most t1,max


def _motion_limits(robot, pieces: Pieces, times, ok) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The moves (of those ``ok``) that leave the robot's joint limits between their in-limit
    ends, sampled at the instants :meth:`Trajectory.on` checks, and where each first does: its
    indices, the time and the joint angles there."""
    t = np.linspace(0.0, times, 33, axis=1)
    q = evaluate_pieces(pieces.coefficients[:, None], pieces.breaks[:, None], t[:, :, None])  # (N, 33, joints)
    bad = ~robot.within_limits(np.nan_to_num(q)) & ok[:, None]
    rows = np.flatnonzero(bad.any(axis=1))
    k = np.argmax(bad[rows], axis=1)
    return rows, t[rows, k], q[rows, k]


def _check_motion(robot, q0: np.ndarray, rows: "_Rows", out: _Refusals) -> None:
    """What :meth:`Trajectory.on` checks, for every move: its start and its goal (where a held
    joint keeps its start, which a rule on several joints may forbid), then the motion between
    them, a chunk at a time; a move that breaks them is refused with its words."""
    waypoints = np.stack([q0, rows.goal], axis=1)  # (N, 2, joints)
    out.refuse(~robot.within_limits(waypoints).all(axis=1),
               Refusal(UnreachableError, partial(_robot_words, partial(robot.check_joints, name="the waypoints")),
                       {"q": waypoints}))
    found = []
    for i in range(0, len(rows.t1), MOVES_PER_CHUNK):
        part = slice(i, i + MOVES_PER_CHUNK)
        bad, t, q = _motion_limits(robot, rows.pieces.take(part), rows.t1[part], out.ok[part])
        found.append((bad + i, t, q))
    bad, t, q = (np.concatenate(x) for x in zip(*found))
    if bad.size:
        out.refuse_rows(Refusal(UnreachableError, partial(motion_limit_message, robot), {"t": t, "q": q}, rows=bad))


def _schedule_rows(plan: Resolved, rows: _Rows, k: int, offset: float, out: _Refusals) -> dict[str, np.ndarray]:
    """The slots of every move, a chunk at a time, written into the batch's arrays; a refused move
    gets no commands, and one whose command the servo cannot make is refused with the single
    call's words."""
    n, joints = rows.goal.shape
    arrays = slot_arrays(n, k, joints)
    direction = rows.direction * out.ok[:, None]
    too_fast = np.zeros(n, dtype=bool)
    for i in range(0, n, MOVES_PER_CHUNK):
        part = slice(i, min(n, i + MOVES_PER_CHUNK))
        _, too_fast[part] = sample_slots(rows.pieces.take(part), rows.t1[part], np.zeros(part.stop - i),
                                         direction[part], k, offset, plan.servos,
                                         {name: a[:, part] for name, a in arrays.items()})
    slots = {name: arrays[name].swapaxes(0, 1) for name in SLOT_ARRAYS}
    if too_fast.any():
        out.refuse(too_fast, Refusal(MotorLimitError, partial(speed_message, servos=plan.servos),
                                     {"velocity": slots["velocity"], "t": slots["slot_t"]}))
        slots["pwm"][too_fast] = 0
    return slots


def _held_words(step: float, delta: np.ndarray, moves: np.ndarray, at: np.ndarray) -> tuple[str, ...]:
    """The notes ptp makes on a move's held joints."""
    return tuple(held_notes(delta, moves, at, step))


def _plan_rows(plan: Resolved, q0: np.ndarray, q1: np.ndarray, out: _Refusals) -> _Rows:
    """Steps 1-5 of :mod:`.moves` on N one-segment moves at once."""
    delta = q1 - q0
    moving = np.abs(delta) >= plan.min_step
    out.refuse(~moving.any(axis=1), Refusal(NoMotionError, partial(no_motion_message, plan.min_step, "in this move"),
                                            {"start": q0, "goal": q1}))
    goal = np.where(moving, q1, q0)
    held = (~moving & (delta != 0)).any(axis=1)
    notes = Notes(held, partial(_held_words, plan.min_step), {"delta": delta, "moves": moving, "at": q0})
    travel = goal - q0
    limits = floor_times(np.abs(travel), moving, plan.v_min).min(axis=1)
    times = _travel_times(plan.t1, limits, out)
    np.putmask(times, ~(out.ok & np.isfinite(times)), 1.0)  # refused rows: any finite time
    direction = np.sign(travel) * moving
    rest = direction * (plan.v_min - plan.boundary_margin)
    ends = Boundaries(q0, goal, rest, rest, times)
    shaped = shape_segments(plan, ends, direction)
    _check_rows(plan, shaped, ends, moving, out)
    turns = turn_problems(shaped, ends, moving, plan)
    keep = out.ok[turns.rows]  # a refused move has no plan to note on
    if keep.any():
        numbers = {name: values[keep] for name, values in turns.numbers().items()}
        notes.more += (Note(turns.rows[keep], partial(turn_words, str(plan.profile)), numbers),)
    return _Rows(goal, moving, limits, times, direction, rest, shaped.pieces, shaped.a0, shaped.a1, notes)


def _check_rows(plan: Resolved, shaped: Shaped, ends: Boundaries, moving: np.ndarray, out: _Refusals) -> None:
    """Step 5 on every move, in the single call's order: the profile's limits, then the servos'
    speed; each move refused for the first, with the single call's words."""
    if shaped.problems is not None:
        rows, joint, numbers = first_problems(shaped.problems.joints & moving, shaped.problems.numbers)
        if rows.size:
            words = partial(plan.profile.problem_words, where="")
            out.refuse_rows(Refusal(ProfileLimitError, words, {"joint": joint, **numbers}, rows=rows))
    speed = speed_problems(shaped, ends, moving, plan)
    if speed.rows.size:
        out.refuse_rows(Refusal(MotorLimitError, partial(speed_words, plan.servos), speed.numbers(), rows=speed.rows))


def _batch_inputs(starts, goals, robot, branch):
    """The robot (or None), the start and goal joints (N, joints), the refusals so far (the poses
    IK cannot reach) and the poses (N, 2, pose) or None, for :func:`ptp_many`."""
    r = None if robot is None else get_robot(robot)
    if r is None:
        if branch is not None:
            raise InvalidInputError("branch chooses an IK solution, so it needs robot=...: give the robot, or drop branch.")
        q0, q1 = _pairs(starts, goals, "starts", "goals")
        return None, q0, q1, _Refusals(len(q0)), None
    p0, p1 = _pairs(starts, goals, "starts", "goals", width=len(r.pose_names))
    out = _Refusals(len(p0))
    q0, q1 = _joints_from_poses(r, p0, p1, branch, out)
    return r, q0, q1, out, np.stack([p0, p1], axis=1)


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
    r, q0, q1, out, poses = _batch_inputs(starts, goals, robot, branch)
    plan = chosen.resolve(q0.shape[1])
    q0, q1 = np.asfortranarray(q0), np.asfortranarray(q1)  # joint by joint: every pass runs over all the moves
    rows = _plan_rows(plan, q0, q1, out)
    if r is not None:
        _check_motion(r, q0, rows, out)
    slots = _schedule_rows(plan, rows, k, OFFSETS[sampling], out)
    refused = ~out.ok
    rows.pieces.coefficients[refused] = np.nan
    return MoveBatch(
        str(plan.profile), plan.servos, plan.boundary_margin, k, sampling, q0, rows.goal, rows.moving,
        np.where(refused, np.nan, rows.t1), rows.t1_max, rows.rest, rows.rest.copy(order="K"), rows.a0, rows.a1,
        rows.pieces, *(slots[name] for name in SLOT_ARRAYS), out.ok.copy(), Reasons(out.codes, out.kinds),
        rows.notes, r, poses,
    )
