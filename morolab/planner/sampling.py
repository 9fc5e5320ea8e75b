"""From a Trajectory to the commands the servos get: k slots per segment, each slot's velocity
raised to the floor, then turned into PWM (paper 4.3.1 B and eq 17)."""

from __future__ import annotations

import numpy as np

from .._checks import as_choice, as_count
from ..errors import InvalidInputError, MotorLimitError
from ..motor import PAPER, as_servos
from ..profiles import evaluate
from ..trajectory import Schedule, Trajectory

__all__ = ["SAMPLINGS", "schedule"]

#: Where in its slot a command samples the planned velocity.
SAMPLINGS = ("midpoint", "start", "end")
_OFFSET = {"midpoint": 0.5, "start": 0.0, "end": 1.0}


def _slot_times(trajectory: Trajectory, k: int, offset: float):
    """Per slot: its start time, the instant it samples, its segment, the planned velocity."""
    rows_t, rows_s, rows_seg, rows_plan = [], [], [], []
    for i, (begin, seg) in enumerate(zip(trajectory.breaks[:-1], trajectory.segments)):
        dt = seg.t1 / k
        local = (np.arange(k) + offset) * dt
        rows_t.append(begin + np.arange(k) * dt)
        rows_s.append(begin + local)
        rows_seg.append(np.full(k, i))
        rows_plan.append(evaluate(seg.coefficients, local, derivative=1))
    return np.concatenate(rows_t), np.concatenate(rows_s), np.concatenate(rows_seg), np.vstack(rows_plan)


def _to_pwm(velocity: np.ndarray, t: np.ndarray, servos) -> np.ndarray:
    """Eq 17 per joint with that joint's servo; a speed beyond a servo's reach is refused."""
    pwm = np.zeros(velocity.shape, dtype=int)
    for s in dict.fromkeys(servos):  # each distinct servo once, on all of its joints
        cols = [j for j, other in enumerate(servos) if other == s]
        try:
            pwm[:, cols] = s.to_pwm(velocity[:, cols])
        except MotorLimitError:
            row, col = np.unravel_index(int(np.argmax(np.abs(velocity[:, cols]))), (len(t), len(cols)))
            j = cols[col]
            raise MotorLimitError(
                f"joint {j + 1} is commanded {velocity[row, j]:.1f} °/s at t = {t[row]:.4g} s, beyond servo "
                f"'{s.name}''s {s.v_max:.1f} °/s: plan the move for this servo."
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
    t, sample_t, segment, planned = _slot_times(trajectory, k, _OFFSET[sampling])
    moving = trajectory.moving[segment]
    direction = np.stack([np.sign(s.q1 - s.q0) for s in trajectory.segments])[segment] * moving
    along = direction * planned  # speed in the direction of travel (negative if it backs up)
    raised = moving & (along < v_min)
    velocity = np.where(moving, direction * np.maximum(along, v_min), 0.0)
    wp = trajectory.waypoints
    return Schedule(
        t, sample_t, planned, velocity, _to_pwm(velocity, t, servos), raised, segment, trajectory.duration,
        k, sampling, servos, start=wp[0].copy(), goal=wp[-1].copy(), robot=trajectory.robot,
    )
