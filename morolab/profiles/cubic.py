"""The cubic profile (paper section 4.2, eq 1-6): one third-degree polynomial per joint through
the boundary positions and speeds.

The coefficients follow the paper's equations, with ``c0 = q0`` where eq 3 prints θ0 (the
paper's θ0 is the start angle q0)::

    >>> import morolab as ml
    >>> ml.cubic_coefficients(q0=0, q1=10, v0=25, v1=25, t1=0.3).round(2)
    array([   0.  ,   25.  ,   83.33, -185.19])

Its acceleration jumps at the ends (a cubic cannot start and stop at a = 0 with given speeds);
from rest to rest its peak speed is 1.5 times the mean, at the middle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .polynomials import _stack_last
from .registry import Pieces, Profile, one_piece, register_profile
from .segment import Segment, boundary_arrays, shaped_segment

__all__ = ["Cubic", "cubic_coefficients", "cubic"]


def cubic_coefficients(q0, q1, v0, v1, t1) -> np.ndarray:
    """Coefficients ``c0..c3`` of the cubic through (q0, v0) at 0 and (q1, v1) at t1 (eq 3-6).

    Arguments broadcast together; the result has their common shape plus a last axis of 4.

    ``c0 = q0``, ``c1 = v0``,
    ``c2 = (3 (q1 - q0) - (2 v0 + v1) t1) / t1²``,
    ``c3 = (-2 (q1 - q0) + (v0 + v1) t1) / t1³``.

    >>> cubic_coefficients([0, 10], [90, 20], 0, 0, 2.0)
    array([[  0. ,   0. ,  67.5, -22.5],
           [ 10. ,   0. ,   7.5,  -2.5]])
    """
    return _cubic(*boundary_arrays(("q0", "q1", "v0", "v1", "t1"), (q0, q1, v0, v1, t1)))


def _cubic(q0, q1, v0, v1, t1) -> np.ndarray:
    """Eq 3-6 on clean, broadcast-compatible arrays (the one copy of the formulas)."""
    dq = q1 - q0
    c2 = (3 * dq - (2 * v0 + v1) * t1) / t1**2
    c3 = (-2 * dq + (v0 + v1) * t1) / t1**3
    return _stack_last((q0, v0, c2, c3))


@register_profile
@dataclass(frozen=True)
class Cubic(Profile):
    """The paper's cubic (eq 1-6): one polynomial per joint, its acceleration free at the ends.
    No parameters."""

    name = "cubic"
    degree = 3

    def pieces(self, q0, q1, v0, v1, t1) -> Pieces:
        t = np.asarray(t1, dtype=float)[..., None]
        return one_piece(_cubic(q0, q1, v0, v1, t), t)


def cubic(q0, q1, v0, v1, t1) -> Segment:
    """A cubic segment (eq 1-6): position q0 → q1 (°) in t1 (s), velocities v0 and v1 (°/s).

    Each of q0, q1, v0, v1 is one value per joint or one value for all joints.

    >>> seg = cubic(0, 10, 25, 25, 0.3)
    >>> seg.coefficients.round(2)
    array([[   0.  ,   25.  ,   83.33, -185.19]])
    >>> float(seg.at(0.3).q[0])
    10.0
    """
    return shaped_segment(Cubic(), q0, q1, v0, v1, t1)
