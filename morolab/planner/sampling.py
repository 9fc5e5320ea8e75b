"""From a Trajectory to the commands the servos get: k slots per segment, each slot's velocity
raised to the floor, then turned into PWM (paper 4.3.1 B and eq 17)."""

from __future__ import annotations

import numpy as np

from .._checks import as_choice, as_count
from ..errors import InvalidInputError, MotorLimitError
from ..motor import PAPER, as_servos
from ..profiles import evaluate
from ..trajectory import Schedule, Trajectory

__all__ = ["SAMPLINGS", "schedule", "sample_slots", "to_pwm"]

#: Where in its slot a command samples the planned velocity.
SAMPLINGS = ("midpoint", "start", "end")
#: Where in its slot each sampling choice samples, as a fraction of the slot.
OFFSETS = {"midpoint": 0.5, "start": 0.0, "end": 1.0}


def sample_slots(coefficients: np.ndarray, t1: np.ndarray, begin: np.ndarray, moving: np.ndarray,
                 direction: np.ndarray, k: int, offset: float, v_min: np.ndarray, out: dict | None = None):
    """The k slots of each of S segments, all at once: ``coefficients`` (S, joints, n), their
    travel times ``t1`` and start times ``begin`` (S,), which joints are ``moving`` and in which
    ``direction`` (S, joints: +1 or -1 where moving, 0 where not). Returns per slot its start
    time and sampled instant (S, k), and per slot and joint the planned velocity, the commanded
    one after the floor, and whether the floor raised it (S, k, joints). ``out`` may hold arrays
    of that shape (``planned``, ``velocity``, ``raised``) to write into instead of new ones."""
    step = (t1 / k)[:, None]
    local = (np.arange(k) + offset) * step  # (S, k)
    t = begin[:, None] + np.arange(k) * step
    # worked out as (S, joints, k), time running along the last axis, then handed out as (S, k, joints)
    native = {name: None if out is None else out[name].transpose(0, 2, 1) for name in ("planned", "velocity", "raised")}
    planned = evaluate(coefficients[:, :, None, :], local[:, None, :], derivative=1, outer=False, out=native["planned"])
    sign = direction[:, :, None]
    velocity = np.multiply(planned, sign, out=native["velocity"])  # the speed in the direction of travel
    raised = np.logical_and(velocity < v_min[:, None], moving[:, :, None], out=native["raised"])
    np.maximum(velocity, v_min[:, None], out=velocity)  # the floor
    velocity *= sign  # back to signed velocity; 0 for joints that do not move
    planned, velocity, raised = (x.transpose(0, 2, 1) for x in (planned, velocity, raised))  # views
    return t, begin[:, None] + local, planned, velocity, raised


def to_pwm(velocity: np.ndarray, t: np.ndarray, servos) -> np.ndarray:
    """Eq 17 per joint with that joint's servo; a speed beyond a servo's reach is refused.

    ``velocity`` has the joints on its last axis and any shape before it (slots, or moves and
    slots); ``t`` gives each command's time, with that leading shape. The PWM keeps the
    velocity's memory layout.
    """
    groups = {s: [j for j, other in enumerate(servos) if other == s] for s in dict.fromkeys(servos)}
    if len(groups) == 1:  # one servo type on every joint: its conversion on the whole array
        groups = {servos[0]: slice(None)}
    pwm = np.empty_like(velocity, dtype=int)
    for s, cols in groups.items():  # each distinct servo once, on all of its joints
        try:
            pwm[..., cols] = s.to_pwm(velocity[..., cols])
        except MotorLimitError:
            speeds = np.abs(velocity[..., cols])
            where = np.unravel_index(int(np.argmax(speeds)), speeds.shape)
            j = int(np.arange(velocity.shape[-1])[cols][where[-1]])
            raise MotorLimitError(
                f"joint {j + 1} is commanded {velocity[where[:-1] + (j,)]:.1f} °/s at t = {t[where[:-1]]:.4g} s, "
                f"beyond servo '{s.name}''s {s.v_max:.1f} °/s: plan the move for this servo."
            ) from None
    return pwm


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
    v_min = np.array([s.v_min for s in servos])
    segs = trajectory.segments
    coefficients = trajectory.coefficients
    direction = np.stack([np.sign(seg.q1 - seg.q0) for seg in segs]) * trajectory.moving
    t, sample_t, planned, velocity, raised = sample_slots(
        coefficients, trajectory.durations, trajectory.breaks[:-1], trajectory.moving, direction, k,
        OFFSETS[sampling], v_min,
    )
    rows = t.size
    t, sample_t = t.ravel(), sample_t.ravel()
    planned, velocity, raised = (x.reshape(rows, -1) for x in (planned, velocity, raised))
    segment = np.repeat(np.arange(len(segs)), k)
    wp = trajectory.waypoints
    return Schedule(
        t, sample_t, planned, velocity, to_pwm(velocity, t, servos), raised, segment, trajectory.duration,
        k, sampling, servos, start=wp[0].copy(), goal=wp[-1].copy(), robot=trajectory.robot,
    )
