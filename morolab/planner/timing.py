"""How long a segment may take under the velocity floor (paper eq 16), and the travel times a
caller may ask for within it."""

from __future__ import annotations

import numpy as np

from .._checks import as_float_array, as_positive, as_vector
from ..errors import InvalidInputError, NoMotionError, TravelTimeError
from .options import MIN_STEP, PlanOptions

__all__ = ["floor_times", "t1_max", "durations", "too_long_message", "TOLERANCE"]

#: Relative slack when comparing an asked time with t1,max (rounding in the caller's arithmetic).
TOLERANCE = 1e-9


def floor_times(distance: np.ndarray, moving: np.ndarray, v_min: np.ndarray) -> np.ndarray:
    """Eq 16 per joint: distance / v_min for moving joints, infinity for the others.

    A segment's t1,max is the minimum over the last axis: any longer, and the joint with the
    shortest way would have to run below v_min.
    """
    return np.divide(distance, v_min, out=np.full_like(distance, np.inf, dtype=float), where=moving)


def t1_max(start, goal, *, servo="paper", min_step: float = MIN_STEP) -> float:
    """The longest synchronised travel time (s) from ``start`` to ``goal`` (°), paper eq 16:
    the smallest distance a joint has to move, divided by v_min (per joint, if the servos differ).

    Joints that move less than ``min_step`` do not count (they do not move at all).

    >>> import morolab as ml
    >>> round(ml.t1_max([0], [200]), 2)        # joint 1 across its whole range
    7.25
    >>> round(ml.t1_max([0], [1]) * 1000)      # the smallest commandable move, in ms
    36
    >>> round(ml.t1_max([0, 0, 0], [53, 18, 30]), 4)
    0.6524
    """
    q0 = as_vector(start, "start")
    q1 = as_vector(goal, "goal", length=q0.size)
    plan = PlanOptions(servo=servo, min_step=min_step, boundary_margin=0.0).resolve(q0.size)
    distance = np.abs(q1 - q0)
    moving = distance >= plan.min_step
    if not moving.any():
        raise NoMotionError(
            f"no joint moves at least {plan.min_step:g}° from {q0.tolist()} to {q1.tolist()}: "
            "give a goal that differs from the start."
        )
    return float(floor_times(distance, moving, plan.v_min).min())


def durations(t1, limits: np.ndarray) -> np.ndarray:
    """Each segment's travel time: its t1,max (``limits``) when ``t1`` is None, all of them
    shortened in proportion for one total ``t1``, or one asked time per segment. Asking for more
    than a limit raises :class:`~morolab.errors.TravelTimeError`."""
    if t1 is None:
        return limits.copy()
    values = as_float_array(t1, "t1", unit="s")
    if values.ndim == 0 or values.size == 1 and limits.size == 1:
        return _total(values.reshape(-1)[0], limits)
    values = values.ravel()
    if values.size != limits.size:
        raise InvalidInputError(
            f"t1 must be one total time or one time per segment ({limits.size}), got {values.size} values."
        )
    for i, (want, limit) in enumerate(zip(values, limits)):
        if want <= 0:
            raise InvalidInputError(f"t1 for segment {i + 1} must be a positive time in seconds, got {want:g}.")
        if want > limit * (1 + TOLERANCE):
            raise TravelTimeError(
                f"t1 = {want:g} s for segment {i + 1} is longer than its t1,max = {limit:.4g} s: the "
                "joint with the shortest move would fall below v_min and stall. Ask for at most "
                f"{limit:.4g} s."
            )
    return values.astype(float)


def too_long_message(total: float, limit: float, what: str = "t1,max") -> str:
    """Why a travel time longer than the floor allows is refused."""
    return (
        f"t1 = {total:g} s is longer than {what} = {limit:.4g} s: the joint with the "
        "shortest move would fall below v_min and stall. Ask for a shorter t1, or leave it "
        "out to use t1,max."
    )


def _total(value, limits: np.ndarray) -> np.ndarray:
    total = as_positive(value, "t1", why="a move needs time to happen.")
    if total > limits.sum() * (1 + TOLERANCE):
        what = "t1,max" if limits.size == 1 else "the sum of the segments' t1,max"
        raise TravelTimeError(too_long_message(total, limits.sum(), what))
    if limits.size == 1:  # one segment takes the time asked (at most its t1,max), not limit * (asked / limit)
        return np.minimum(limits, total)
    return limits * min(1.0, total / limits.sum())
