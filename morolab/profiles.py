"""Cubic and quintic joint profiles (paper section 4.2, eq 1-15), numeric and vectorised.

A profile is a polynomial in the time ``t`` elapsed since the start of a move
(``0 <= t <= t1``), one per joint, with coefficients ``c0..c3`` (cubic) or ``c0..c5`` (quintic)
in ascending powers. Degrees and seconds throughout: ``q`` in °, ``v`` in °/s, ``a`` in °/s²,
jerk in °/s³.

The coefficients follow the paper's equations, with ``c0 = q0`` where eq 3 and eq 10 print θ0
(the paper's θ0 is the start angle q0)::

    >>> import morolab as ml
    >>> ml.cubic_coefficients(q0=0, q1=10, v0=25, v1=25, t1=0.3).round(2)
    array([   0.  ,   25.  ,   83.33, -185.19])

Every function broadcasts over its arguments, so many joints (or many moves) are planned in one
call: pass arrays of equal shape and get one row of coefficients per element.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from ._checks import as_choice, as_float_array
from .errors import InvalidInputError

__all__ = [
    "ProfileKind",
    "PROFILES",
    "cubic_coefficients",
    "quintic_coefficients",
    "evaluate",
    "State",
    "Segment",
    "cubic",
    "quintic",
]

ProfileKind = Literal["cubic", "quintic"]
PROFILES: tuple[str, ...] = ("cubic", "quintic")


def _broadcast(names: tuple[str, ...], values: tuple) -> list[np.ndarray]:
    arrays = [as_float_array(v, n, unit=u) for n, v, u in zip(names, values, _UNITS[len(values)])]
    try:
        arrays = np.broadcast_arrays(*arrays)
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
        raise InvalidInputError(
            f"the boundary values have shapes that do not fit together ({shapes}): "
            "give each one value per joint, or a single value for all joints."
        ) from None
    t1 = arrays[-1]
    if (t1 <= 0).any():
        bad = float(t1[t1 <= 0].flat[0])
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {bad}: a move needs time to happen.")
    return arrays


_UNITS = {5: ("°", "°", "°/s", "°/s", "s"), 7: ("°", "°", "°/s", "°/s", "°/s²", "°/s²", "s")}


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
    q0, q1, v0, v1, t1 = _broadcast(("q0", "q1", "v0", "v1", "t1"), (q0, q1, v0, v1, t1))
    dq = q1 - q0
    c2 = (3 * dq - (2 * v0 + v1) * t1) / t1**2
    c3 = (-2 * dq + (v0 + v1) * t1) / t1**3
    return np.stack([q0, v0, c2, c3], axis=-1)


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
    q0, q1, v0, v1, a0, a1, t1 = _broadcast(
        ("q0", "q1", "v0", "v1", "a0", "a1", "t1"), (q0, q1, v0, v1, a0, a1, t1)
    )
    dq = q1 - q0
    c3 = (20 * dq - (12 * v0 + 8 * v1) * t1 - (3 * a0 - a1) * t1**2) / (2 * t1**3)
    c4 = (-30 * dq + (16 * v0 + 14 * v1) * t1 + (3 * a0 - 2 * a1) * t1**2) / (2 * t1**4)
    c5 = (12 * dq - 6 * (v0 + v1) * t1 - (a0 - a1) * t1**2) / (2 * t1**5)
    return np.stack([q0, v0, a0 / 2, c3, c4, c5], axis=-1)


def _derivative_coefficients(c: np.ndarray, derivative: int) -> np.ndarray:
    """Coefficients (ascending) of the ``derivative``-th time derivative, same last-axis length."""
    c = np.array(c, dtype=float, copy=True)
    n = c.shape[-1]
    for _ in range(derivative):
        powers = np.arange(1, n, dtype=float)
        c = np.concatenate([c[..., 1:] * powers, np.zeros(c.shape[:-1] + (1,))], axis=-1)
    return c


def evaluate(coefficients, t, derivative: int = 0) -> np.ndarray:
    """Evaluate polynomials (ascending coefficients on the last axis) at times ``t``.

    ``coefficients`` has shape ``(..., n + 1)`` (for example ``(joints, 4)``); ``t`` any shape.
    The result has shape ``t.shape + coefficients.shape[:-1]``: one row per time, one column per
    joint. ``derivative`` 0 gives position, 1 velocity, 2 acceleration, 3 jerk.

    >>> c = cubic_coefficients([0, 0], [10, -10], 0, 0, 1.0)
    >>> evaluate(c, [0.0, 0.5, 1.0])
    array([[  0.,   0.],
           [  5.,  -5.],
           [ 10., -10.]])
    >>> evaluate(c, 0.5, derivative=1)
    array([ 15., -15.])
    """
    c = as_float_array(coefficients, "coefficients")
    if c.ndim == 0 or c.shape[-1] < 1:
        raise InvalidInputError("coefficients must have the polynomial's coefficients on their last axis.")
    if derivative not in (0, 1, 2, 3):
        raise InvalidInputError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}.")
    t = as_float_array(t, "t", unit="s")
    d = _derivative_coefficients(c, derivative)
    tt = t.reshape(t.shape + (1,) * (d.ndim - 1))
    out = np.zeros(t.shape + d.shape[:-1])
    for k in range(d.shape[-1] - 1, -1, -1):  # Horner
        out = out * tt + d[..., k]
    return out


class State(NamedTuple):
    """Position, velocity, acceleration and jerk at some times: arrays of shape (times, joints)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True, repr=False)
class Segment:
    """One polynomial move of every joint from ``q0`` to ``q1`` in ``t1`` seconds.

    ``coefficients`` has one row per joint, ascending powers ``c0..cn`` of the time since the
    segment's start. Build one with :func:`cubic` or :func:`quintic`.

    >>> seg = cubic(q0=[0, 0], q1=[10, 20], v0=0, v1=0, t1=1.0)
    >>> seg
    Segment(cubic, 2 joints, t1 = 1 s, q0 = [0, 0]° -> q1 = [10, 20]°)
    >>> seg.at(0.5).v
    array([15., 30.])
    """

    profile: str
    coefficients: np.ndarray
    t1: float
    q0: np.ndarray
    q1: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    a0: np.ndarray
    a1: np.ndarray

    @property
    def joints(self) -> int:
        return self.coefficients.shape[0]

    @property
    def duration(self) -> float:
        """The segment's travel time t1 in seconds."""
        return self.t1

    def _times(self, t) -> np.ndarray:
        t = as_float_array(t, "t", unit="s")
        tol = 1e-9 * max(1.0, self.t1)
        if (t < -tol).any() or (t > self.t1 + tol).any():
            bad = t[(t < -tol) | (t > self.t1 + tol)].flat[0]
            raise InvalidInputError(
                f"t = {bad:g} s is outside this segment, which runs from 0 to t1 = {self.t1:g} s."
            )
        return np.clip(t, 0.0, self.t1)

    def at(self, t) -> State:
        """q, v, a and jerk at times ``t`` (s, from the segment's start): shape (times, joints)."""
        t = self._times(t)
        return State(t, *(evaluate(self.coefficients, t, d) for d in range(4)))

    def peak_velocity(self) -> np.ndarray:
        """The largest |v| each joint reaches over [0, t1] (°/s), found from the roots of a(t)."""
        return _peak_abs(self.coefficients, self.t1)

    def __repr__(self) -> str:
        return (
            f"Segment({self.profile}, {self.joints} joint{'s' if self.joints != 1 else ''}, "
            f"t1 = {self.t1:.4g} s, q0 = {_fmt(self.q0)}° -> q1 = {_fmt(self.q1)}°)"
        )

    def plot(self, **kwargs):
        """Draw q, v, a and jerk against time; returns the matplotlib Figure."""
        from .trajectory import Trajectory

        return Trajectory((self,)).plot(**kwargs)


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(values).ravel()) + "]"


def _peak_abs(coefficients: np.ndarray, t1: float) -> np.ndarray:
    """max over [0, t1] of |v(t)| per row of ``coefficients`` (exact: checks a(t) = 0 roots)."""
    vel = _derivative_coefficients(coefficients, 1)
    acc = _derivative_coefficients(coefficients, 2)
    peaks = np.empty(coefficients.shape[0])
    for j in range(coefficients.shape[0]):
        candidates = [0.0, t1]
        a = np.trim_zeros(acc[j], "b")
        if a.size > 1:
            roots = np.roots(a[::-1])
            roots = roots[np.abs(roots.imag) < 1e-9].real
            candidates.extend(r for r in roots if 0.0 < r < t1)
        peaks[j] = np.abs(evaluate(vel[j], np.array(candidates))).max()
    return peaks


def _segment(profile: str, q0, q1, v0, v1, a0, a1, t1) -> Segment:
    names = ("q0", "q1", "v0", "v1", "a0", "a1")
    arrays = []
    for name, value in zip(names, (q0, q1, v0, v1, a0, a1)):
        arr = as_float_array(value, name)
        if arr.ndim > 1:
            raise InvalidInputError(
                f"{name} must be one value per joint (a flat list), got an array of shape {arr.shape}."
            )
        arrays.append(np.atleast_1d(arr))
    t1_arr = as_float_array(t1, "t1", unit="s")
    if t1_arr.size != 1:
        raise InvalidInputError(
            f"t1 must be one travel time for all joints (they are synchronised), got shape {t1_arr.shape}."
        )
    t1f = float(t1_arr.reshape(()))
    if profile == "cubic":
        coeffs = cubic_coefficients(*arrays[:4], t1f)
    else:
        coeffs = quintic_coefficients(*arrays, t1f)
    coeffs = np.atleast_2d(coeffs)
    shape = coeffs.shape[:-1]
    arrays = [np.broadcast_to(a, shape).copy() for a in arrays]
    if profile == "cubic":  # what a cubic ends with, for plots and for the next segment
        arrays[4] = evaluate(coeffs, 0.0, 2)
        arrays[5] = evaluate(coeffs, t1f, 2)
    return Segment(profile, coeffs, t1f, *arrays)


def cubic(q0, q1, v0, v1, t1) -> Segment:
    """A cubic segment (eq 1-6): position q0 → q1 (°) in t1 (s), velocities v0 and v1 (°/s).

    Each of q0, q1, v0, v1 is one value per joint or one value for all joints.

    >>> seg = cubic(0, 10, 25, 25, 0.3)
    >>> seg.coefficients.round(2)
    array([[   0.  ,   25.  ,   83.33, -185.19]])
    >>> float(seg.at(0.3).q[0])
    10.0
    """
    return _segment("cubic", q0, q1, v0, v1, 0.0, 0.0, t1)


def quintic(q0, q1, v0, v1, a0, a1, t1) -> Segment:
    """A quintic segment (eq 7-15): position, velocity and acceleration given at both ends.

    >>> seg = quintic(0, 10, 0, 0, 0, 0, 1.0)
    >>> seg.at([0.0, 0.5, 1.0]).q.ravel()
    array([ 0.,  5., 10.])
    """
    return _segment("quintic", q0, q1, v0, v1, a0, a1, t1)


def make_segment(profile: str, q0, q1, v0, v1, t1, a0=0.0, a1=0.0) -> Segment:
    """A segment of either kind (the planner's entry point); a0/a1 are used by quintics only."""
    as_choice(profile, "profile", PROFILES)
    return _segment(profile, q0, q1, v0, v1, a0, a1, t1)
