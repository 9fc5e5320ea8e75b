"""The quintic profile (paper section 4.2, eq 7-15): one fifth-degree polynomial per joint with
position, velocity and acceleration given at both ends (the planner gives a = 0 there).

From rest to rest its peak speed is 1.875 times the mean, at the middle; its acceleration is
continuous, and 0 at the ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .polynomials import _stack_last
from .registry import Pieces, Profile, one_piece, register_profile
from .segment import Segment, boundary_arrays, segment_values

__all__ = ["Quintic", "quintic_coefficients", "quintic"]


def quintic_coefficients(q0, q1, v0, v1, a0, a1, t1) -> np.ndarray:
    """Coefficients ``c0..c5`` of the quintic with position, velocity and acceleration given
    at 0 and at t1 (eq 10-15).

    ``c0 = q0``, ``c1 = v0``, ``c2 = a0 / 2``,
    ``c3 = (20 (q1 - q0) - (12 v0 + 8 v1) t1 - (3 a0 - a1) t1²) / (2 t1³)``,
    ``c4 = (30 (q0 - q1) + (16 v0 + 14 v1) t1 + (3 a0 - 2 a1) t1²) / (2 t1⁴)``,
    ``c5 = (12 (q1 - q0) - 6 (v0 + v1) t1 - (a0 - a1) t1²) / (2 t1⁵)``.

    >>> quintic_coefficients(0, 10, 0, 0, 0, 0, 1.0)
    array([   0.,    0.,    0.,  100., -150.,   60.])
    """
    return _quintic(*boundary_arrays(("q0", "q1", "v0", "v1", "a0", "a1", "t1"), (q0, q1, v0, v1, a0, a1, t1)))


def _quintic(q0, q1, v0, v1, a0, a1, t1) -> np.ndarray:
    """Eq 10-15 on clean, broadcast-compatible arrays (the one copy of the formulas); ``a0`` and
    ``a1`` None stand for end accelerations of 0, whose terms are left out."""
    dq = q1 - q0
    c3 = 20 * dq - (12 * v0 + 8 * v1) * t1
    c4 = -30 * dq + (16 * v0 + 14 * v1) * t1
    c5 = 12 * dq - 6 * (v0 + v1) * t1
    if a0 is not None:
        c3 -= (3 * a0 - a1) * t1**2
        c4 += (3 * a0 - 2 * a1) * t1**2
        c5 -= (a0 - a1) * t1**2
    c3 /= 2 * t1**3
    c4 /= 2 * t1**4
    c5 /= 2 * t1**5
    return _stack_last((q0, v0, np.zeros_like(c3) if a0 is None else a0 / 2, c3, c4, c5))


@register_profile
@dataclass(frozen=True)
class Quintic(Profile):
    """The paper's quintic (eq 7-15) with zero acceleration at both ends of every segment. No
    parameters."""

    name = "quintic"
    degree = 5

    def pieces(self, q0, q1, v0, v1, t1) -> Pieces:
        t = np.asarray(t1, dtype=float)[..., None]
        return one_piece(_quintic(q0, q1, v0, v1, None, None, t), t)

    def end_accelerations(self, pieces: Pieces) -> tuple[np.ndarray, np.ndarray]:
        zero = np.zeros(pieces.coefficients.shape[:-2])
        return zero, zero.copy()


def quintic(q0, q1, v0, v1, a0, a1, t1) -> Segment:
    """A quintic segment (eq 7-15): position, velocity and acceleration given at both ends.

    >>> seg = quintic(0, 10, 0, 0, 0, 0, 1.0)
    >>> seg.at([0.0, 0.5, 1.0]).q.ravel()
    array([ 0.,  5., 10.])
    """
    (q0, q1, v0, v1, a0, a1), t1 = segment_values(("q0", "q1", "v0", "v1", "a0", "a1"), (q0, q1, v0, v1, a0, a1), t1)
    c = _quintic(q0[None], q1[None], v0[None], v1[None], a0[None], a1[None], np.array([[t1]]))
    return Segment("quintic", one_piece(c, t1).take(0), t1, q0, q1, v0, v1, a0, a1)
