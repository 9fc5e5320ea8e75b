"""From a Trajectory to the commands the servos get: k slots per segment, each slot's velocity
raised to the floor, then turned into PWM (paper 4.3.1 B and eq 17)."""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_choice, as_count
from ..errors import InvalidInputError, MotorLimitError
from ..motor import PAPER, as_servos, floor_bounds, floored_pwm
from ..profiles import Pieces, evaluate_pieces, fractions_at
from ..trajectory import Schedule, Trajectory

__all__ = ["SAMPLINGS", "SLOT_ARRAYS", "schedule", "slot_arrays", "sample_slots", "speed_message"]

#: Where in its slot a command samples the planned velocity.
SAMPLINGS = ("midpoint", "start", "end")
#: Where in its slot each sampling choice samples, as a fraction of the slot.
OFFSETS = {"midpoint": 0.5, "start": 0.0, "end": 1.0}
#: What :func:`sample_slots` works out for each slot: its start time and sampled instant (S, k);
#: per joint the planned velocity, the commanded one after the floor, its PWM, and whether the
#: floor raised it (S, k, joints).
SLOT_ARRAYS = ("slot_t", "sample_t", "planned", "velocity", "pwm", "raised")


def slot_arrays(segments: int, k: int, joints: int) -> dict[str, np.ndarray]:
    """The :data:`SLOT_ARRAYS` for :func:`sample_slots` to write into, of shape (k, segments,
    joints) and (k, segments), laid out slot by slot and joint by joint: one slot's values of
    one joint for all segments lie together, as the batch planner keeps its per-move arrays
    (column-major), so every step is a pass over long runs.

    They share one allocation: for ten thousand moves that is one large mapping the system
    backs with few, large pages, where six arrays of a few MB each would be mapped, faulted in
    4 kB at a time and handed back on every batch (a third of the batch's time went there)."""
    shapes = [(k, segments)] * 2 + [(k, joints, segments)] * 4
    dtypes = [np.dtype(x) for x in (float, float, float, float, int, bool)]
    nbytes = [-(-math.prod(shape) * d.itemsize // 64) * 64 for shape, d in zip(shapes, dtypes)]  # 64-byte aligned
    block, arrays, at = np.empty(sum(nbytes), dtype=np.uint8), {}, 0
    for name, shape, dtype, n in zip(SLOT_ARRAYS, shapes, dtypes, nbytes):
        view = np.ndarray(shape, dtype, buffer=block, offset=at)
        arrays[name], at = view if len(shape) == 2 else view.transpose(0, 2, 1), at + n
    return arrays


def sample_slots(pieces: Pieces, t1: np.ndarray, begin: np.ndarray, direction: np.ndarray, k: int,
                 offset: float, servos, out: dict | None = None) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The k slots of each of S segments, all at once: their ``pieces`` (S, joints, ...), travel
    times ``t1`` and start times ``begin`` (S,), and each joint's ``direction`` (S, joints: +1
    or -1 where it moves, 0 where not); ``offset`` is where in its slot a command samples
    (:data:`OFFSETS`), ``servos`` one per joint. ``out`` may hold arrays from
    :func:`slot_arrays` (or views of their segments) to write into instead of new ones.

    A moving joint's command is its planned velocity raised to its servo's v_min in its
    direction of travel (the floor); a joint that does not move is commanded 0. Returns the
    :data:`SLOT_ARRAYS` by name, as (S, k, ...) views, and per segment whether a command is
    too fast for a servo (its PWM is not to be sent: :func:`speed_message` says why).
    """
    into = slot_arrays(len(t1), k, direction.shape[1]) if out is None else out
    step, later, i = t1 / k, np.any(begin), np.arange(k, dtype=float)  # a batch's moves all begin at 0
    for name, first in (("slot_t", i), ("sample_t", i + offset)):  # begin + (i + first) t1 / k
        np.multiply(first[:, None], step, out=into[name])
        if later:
            into[name] += begin
    planned = planned_velocities(pieces, t1, (i + offset) / k, into["planned"])
    low, high = floor_bounds(direction, servos)
    velocity = np.minimum(np.maximum(planned, low, out=into["velocity"]), high, out=into["velocity"])
    raised = np.not_equal(velocity, planned, out=into["raised"])
    raised &= direction != 0
    top = [s.v_max for s in servos]
    too_fast = np.zeros(len(t1), dtype=bool)
    if max(velocity.max(), -velocity.min()) > min(v + 1e-9 * v for v in top):  # what Servo.to_pwm refuses
        top = np.array(top)
        too_fast = (np.maximum(velocity.max(axis=0), -velocity.min(axis=0)) > top + 1e-9 * top).any(axis=1)
    floored_pwm(velocity, direction, servos, out=into["pwm"])
    return {name: into[name].swapaxes(0, 1) for name in SLOT_ARRAYS}, too_fast


def planned_velocities(pieces: Pieces, t1: np.ndarray, fractions: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The planned velocity of every joint of S segments at the same ``fractions`` of their
    travel times ``t1``, into ``out`` (fractions, S, joints): one polynomial per joint in the
    fraction of t1 (:func:`~morolab.profiles.at_fractions`, unchecked); pieces at their own times."""
    if pieces.count == 1:
        return fractions_at(pieces.coefficients[..., 0, :], t1, fractions, 1, out)
    for slot, s in enumerate(fractions):
        out[slot] = evaluate_pieces(pieces.coefficients, pieces.breaks, (s * t1)[:, None], 1)
    return out


def speed_message(velocity: np.ndarray, t: np.ndarray, servos) -> str | None:
    """Why commands are beyond a servo's reach (None if none is): the fastest command of the
    first servo (in joint order) that cannot run one. ``velocity`` has the joints on its last
    axis and any shape before it (slots, or segments and slots); ``t`` gives each command's
    time, with that leading shape."""
    groups = {s: [j for j, other in enumerate(servos) if other == s] for s in dict.fromkeys(servos)}
    for s, cols in groups.items():  # each distinct servo once, on all of its joints
        speeds = np.abs(velocity[..., cols])
        if (speeds > s.v_max + 1e-9 * s.v_max).any():
            where = np.unravel_index(int(np.argmax(speeds)), speeds.shape)
            j = cols[where[-1]]
            return (
                f"joint {j + 1} is commanded {velocity[where[:-1] + (j,)]:.1f} °/s at t = {t[where[:-1]]:.4g} s, "
                f"beyond servo '{s.name}''s {s.v_max:.1f} °/s: plan the move for this servo."
            )
    return None


def schedule(trajectory: Trajectory, slots: int = 10, *, sampling: str = "midpoint", servo=None) -> Schedule:
    """Divide each segment's travel time into ``slots`` equal parts (the paper's k) and command
    one velocity, as PWM, per slot and joint (paper 4.3.1 B: "divide the total travel time t1 in
    k parts").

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
        raise InvalidInputError(
            f"schedule() needs a Trajectory (from ptp(), continuous_ptp() or linear()), got {trajectory!r}."
        )
    k = as_count(slots, "slots")
    sampling = as_choice(sampling, "sampling", SAMPLINGS)
    servos = as_servos(servo if servo is not None else (trajectory.servos or PAPER), trajectory.joints)
    segs = trajectory.segments
    direction = np.stack([np.sign(seg.q1 - seg.q0) for seg in segs]) * trajectory.moving
    slots, too_fast = sample_slots(trajectory.pieces, trajectory.durations, trajectory.breaks[:-1], direction, k,
                                   OFFSETS[sampling], servos)
    rows = too_fast.size * k
    t, sample_t = (slots[name].ravel() for name in SLOT_ARRAYS[:2])
    planned, velocity, pwm, raised = (slots[name].reshape(rows, -1) for name in SLOT_ARRAYS[2:])
    if too_fast.any():
        raise MotorLimitError(speed_message(velocity, t, servos))
    wp = trajectory.waypoints
    return Schedule(
        t, sample_t, planned, velocity, pwm, raised, np.repeat(np.arange(len(segs)), k), trajectory.duration, k,
        sampling, servos, start=wp[0].copy(), goal=wp[-1].copy(), robot=trajectory.robot,
    )
