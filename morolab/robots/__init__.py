"""The five morobots: forward and inverse kinematics, joint limits, reach checks, drawing.

>>> import morolab as ml
>>> robot = ml.robot("rrr-scara")
>>> robot.fk(robot.zero).round(2)              # stretched straight along +x
array([210.42,   0.  ,   0.  ])
>>> sorted(ml.ROBOTS)
['delta-2d', 'delta-3d', 'palletiser', 'rrp-scara', 'rrr-scara']
"""

from __future__ import annotations

from ..errors import InvalidInputError
from .base import Robot, wrap180
from .delta import Delta2D, Delta3D
from .palletiser import Palletiser
from .scara import RRPScara, RRRScara

__all__ = ["Robot", "RRRScara", "RRPScara", "Delta2D", "Delta3D", "Palletiser", "ROBOTS", "robot", "wrap180"]

#: Robot classes by their command-line names.
ROBOTS: dict[str, type[Robot]] = {
    cls.name: cls for cls in (RRRScara, RRPScara, Palletiser, Delta2D, Delta3D)
}


def robot(name: str | Robot) -> Robot:
    """The robot called ``name`` (``rrr-scara``, ``rrp-scara``, ``palletiser``, ``delta-2d``,
    ``delta-3d``), or ``name`` itself if it already is a Robot."""
    if isinstance(name, Robot):
        return name
    try:
        return ROBOTS[name]()
    except (KeyError, TypeError):
        raise InvalidInputError(
            f"unknown robot {name!r}: choose one of {', '.join(ROBOTS)}."
        ) from None
