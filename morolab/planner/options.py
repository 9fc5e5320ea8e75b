"""The planning options every move shares, held in one object instead of five keywords repeated
on every planning function.

>>> import morolab as ml
>>> fast = ml.PlanOptions(profile="quintic", t1=0.5)
>>> fast
PlanOptions(profile='quintic', servo='paper', t1=0.5, boundary_margin=2.59, min_step=1)
>>> ml.ptp([0], [30], options=fast).duration
0.5
>>> ml.ptp([0], [30], options=fast, t1=0.4).duration      # a keyword overrides the options
0.4
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .._checks import as_scalar
from ..errors import InvalidInputError
from ..motor import Servo, as_servos
from ..profiles import Profile, profile as as_profile

__all__ = ["PlanOptions", "Resolved", "MIN_STEP", "BOUNDARY_MARGIN", "options_from"]

#: The smallest move a Smart Servo can be commanded to make (°): its angle API is whole degrees.
MIN_STEP = 1.0
#: How far below v_min a joint starts and stops (°/s): 27.59 - 2.59 = 25 °/s, the boundary
#: velocity of the paper's Fig. 5.
BOUNDARY_MARGIN = 2.59


@dataclass(frozen=True)
class PlanOptions:
    """How to plan a move: the same five choices for :func:`~morolab.ptp`,
    :func:`~morolab.continuous_ptp` and :func:`~morolab.linear`.

    - ``profile``: a registered profile's name (``'cubic'``, eq 1-6; ``'quintic'``, eq 7-15 with
      zero end accelerations; ``'trapezoid'``, ``'scurve'``, ``'spline'``: ``ml.profiles.PROFILES``
      lists them) or a profile with its parameters, ``ml.profile("trapezoid", cruise=1.8)``;
    - ``servo``: a :class:`~morolab.motor.Servo`, a preset name (``'paper'``, ``'morobot'``) or
      one per joint: its v_min sets the travel time (eq 16), its v_max the speed limit;
    - ``t1``: the travel time (s): None for t1,max, one total time, or one time per segment;
    - ``boundary_margin``: joints start and stop at v_min - boundary_margin (°/s);
    - ``min_step``: a joint moving less than this (°) holds still (the servo's smallest step).

    Values are checked when a move is planned, against its joints and servos.
    """

    profile: str = "cubic"
    servo: Any = "paper"
    t1: Any = None
    boundary_margin: float = BOUNDARY_MARGIN
    min_step: float = MIN_STEP

    def __repr__(self) -> str:
        servo = self.servo.name if isinstance(self.servo, Servo) else self.servo
        profile = str(self.profile) if isinstance(self.profile, Profile) else self.profile
        return (
            f"PlanOptions(profile={profile!r}, servo={servo!r}, t1={self.t1!r}, "
            f"boundary_margin={self.boundary_margin:g}, min_step={self.min_step:g})"
        )

    def resolve(self, joints: int) -> "Resolved":
        """The options checked and made concrete for a move of ``joints`` joints."""
        profile = as_profile(self.profile)
        servos = as_servos(self.servo, joints)
        v_min = np.array([s.v_min for s in servos])
        step = as_scalar(self.min_step, "min_step", unit="°")
        if step <= 0:
            raise InvalidInputError(
                f"min_step must be a positive angle in degrees, got {step:g}: it is the smallest move "
                f"a servo can make ({MIN_STEP:g}° for the Smart Servo)."
            )
        margin = as_scalar(self.boundary_margin, "boundary_margin", unit="°/s")
        if not 0 <= margin <= v_min.min():
            raise InvalidInputError(
                f"boundary_margin must lie between 0 and v_min = {v_min.min():g} °/s, got {margin:g}: "
                "joints start and stop at v_min - boundary_margin."
            )
        return Resolved(profile, servos, v_min, self.t1, margin, step)


@dataclass(frozen=True)
class Resolved:
    """Checked options for one move (what the planner's steps take)."""

    profile: Profile
    servos: tuple[Servo, ...]
    v_min: np.ndarray
    t1: Any
    boundary_margin: float
    min_step: float


_NAMES = tuple(f.name for f in fields(PlanOptions))


def options_from(options: PlanOptions | None, keywords: dict, caller: str) -> PlanOptions:
    """``options`` (default: PlanOptions()) with the planning ``keywords`` a caller passed on top;
    an unknown keyword is refused with the list of the known ones."""
    if options is None:
        options = PlanOptions()
    elif not isinstance(options, PlanOptions):
        raise InvalidInputError(
            f"options must be a PlanOptions (ml.PlanOptions(profile='quintic', ...)), got {type(options).__name__}."
        )
    unknown = sorted(set(keywords) - set(_NAMES))
    if unknown:
        raise InvalidInputError(
            f"{caller}() has no option {unknown[0]!r}: the planning options are "
            f"{', '.join(_NAMES)} (see PlanOptions)."
        )
    return replace(options, **keywords) if keywords else options
