"""Joint profiles: how each joint moves over a segment, as polynomial pieces (paper section 4.2
for the cubic and quintic, eq 1-15; the trapezoid, the S-curve and the spline beyond it).

A profile is one module here: a :class:`Profile` subclass registered by name
(:mod:`.registry`), which gives each joint's polynomial :class:`Pieces` and its peak and lowest
speed. The rest of the house works on pieces (:mod:`.polynomials`, :class:`Segment`) and never
names a profile. The segment builders :func:`morolab.cubic` and :func:`morolab.quintic` are in
their profiles' modules (``morolab.profiles.cubic`` is the module). Degrees and seconds
throughout: ``q`` in °, ``v`` in °/s, ``a`` in °/s², jerk in °/s³.

>>> import morolab as ml
>>> ml.cubic_coefficients(q0=0, q1=10, v0=25, v1=25, t1=0.3).round(2)
array([   0.  ,   25.  ,   83.33, -185.19])
>>> list(ml.profiles.PROFILES)[:5]
['cubic', 'quintic', 'trapezoid', 'scurve', 'spline']
"""

import importlib
import pkgutil

from .registry import (PROFILES, Pieces, Profile, ShapeProblems, one_piece, parameter, parameters, profile,
                       register_profile, unregister_profile)
from .polynomials import (at_fractions, cubic_roots, evaluate, evaluate_pieces, fractions_at, lowest_speeds,
                          peak_speeds, piece_index, shift_origin, speed_bounds)
from .segment import Segment, State, shaped_segment
from .cubic import Cubic, cubic_coefficients
from .quintic import Quintic, quintic_coefficients
from .trapezoid import Trapezoid
from .scurve import SCurve
from .spline import Spline

#: The modules of the profiles' math and results; every other module here is a profile.
_MACHINERY = frozenset({"registry", "polynomials", "segment"})
for _module in pkgutil.iter_modules(__path__):  # a profile added here is one file: it registers on import
    if _module.name not in _MACHINERY:
        importlib.import_module(f"{__name__}.{_module.name}")

__all__ = [
    "PROFILES", "Profile", "Pieces", "ShapeProblems", "register_profile", "unregister_profile", "profile",
    "parameters", "parameter", "one_piece",
    "evaluate", "at_fractions", "fractions_at", "shift_origin", "speed_bounds", "peak_speeds", "lowest_speeds",
    "piece_index", "evaluate_pieces",
    "cubic_roots", "State", "Segment", "shaped_segment",
    "Cubic", "Quintic", "Trapezoid", "SCurve", "Spline", "cubic_coefficients", "quintic_coefficients",
]
