"""The errors and warnings morolab raises.

Every error says what was wrong, with the offending value and the limit it broke, and what to
try instead. All of them derive from :class:`MorolabError`, so a notebook can catch the family::

    >>> import morolab as ml
    >>> try:
    ...     ml.cubic(0, 10, 0, 0, t1=-1)
    ... except ml.MorolabError as err:
    ...     print(err)
    t1 must be a positive time in seconds, got -1.0: a move needs time to happen.
"""

from __future__ import annotations

__all__ = [
    "MorolabError",
    "InvalidInputError",
    "TravelTimeError",
    "NoMotionError",
    "MotorLimitError",
    "ProfileLimitError",
    "UnreachableError",
    "CalibrationError",
    "MorolabWarning",
    "SmallMoveWarning",
    "FloorWarning",
]


class MorolabError(Exception):
    """Base of every error morolab raises on purpose."""


class InvalidInputError(MorolabError, ValueError):
    """A value a caller passed is not usable: NaN, infinite, the wrong shape, out of range."""


class TravelTimeError(MorolabError):
    """A requested travel time breaks the velocity floor (longer than t1,max, paper eq 16)."""


class NoMotionError(MorolabError):
    """Nothing would move: every joint (or the line) has zero length."""


class MotorLimitError(MorolabError):
    """A plan needs a velocity the servo cannot reach."""


class ProfileLimitError(MotorLimitError):
    """A profile cannot make a move within the limits it was given (a trapezoid's acceleration,
    an S-curve's acceleration and jerk): the motor limits it stands for."""


class MorolabWarning(UserWarning):
    """Base of morolab's warnings."""


class SmallMoveWarning(MorolabWarning):
    """A joint's move is below the servo's smallest commandable step (1°) and is dropped."""


class UnreachableError(MorolabError):
    """A pose is outside a robot's reach, or needs a joint outside its limits."""


class CalibrationError(MorolabError):
    """Self-calibration could not learn a motor: a joint did not turn at any dead band the motor
    model allows (a blocked joint, a servo without power, a loose cable)."""


class FloorWarning(MorolabWarning):
    """A plan turns back inside a segment, against its commands: the floor commands a moving joint
    at least v_min in its direction of travel, so the servo runs on where the plan turns."""
