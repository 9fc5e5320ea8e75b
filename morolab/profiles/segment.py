"""One segment of a move: every joint's pieces from ``q0`` to ``q1`` in ``t1`` seconds, and
the checks of what a student passes to make one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._checks import as_count, as_float_array
from ..errors import InvalidInputError
from .polynomials import evaluate_pieces, peak_speeds
from .registry import Pieces, Profile

__all__ = ["State", "Segment", "shaped_segment"]


class State(NamedTuple):
    """Position, velocity, acceleration and jerk at some times: arrays of shape (times, joints)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    jerk: np.ndarray


def _common_shape(names: tuple[str, ...], arrays: list[np.ndarray]) -> tuple[int, ...]:
    """The shape the boundary values broadcast to, or a clear error naming each shape."""
    try:
        return np.broadcast_shapes(*(a.shape for a in arrays))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
        raise InvalidInputError(
            f"the boundary values have shapes that do not fit together ({shapes}): "
            "give each one value per joint, or a single value for all joints."
        ) from None


_UNITS = {"q0": "°", "q1": "°", "v0": "°/s", "v1": "°/s", "a0": "°/s²", "a1": "°/s²", "t1": "s"}


def boundary_arrays(names: tuple[str, ...], values: tuple) -> list[np.ndarray]:
    """Boundary values (the last one t1) as float arrays broadcast together, checked: finite, and
    t1 positive."""
    arrays = [as_float_array(v, n, unit=_UNITS[n]) for n, v in zip(names, values)]
    shape = _common_shape(names, arrays)
    arrays = [np.broadcast_to(a, shape) for a in arrays]
    t1 = arrays[-1]
    if (t1 <= 0).any():
        bad = float(t1[t1 <= 0].flat[0])
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {bad}: a move needs time to happen.")
    return arrays


def segment_values(names: tuple[str, ...], values: tuple, t1) -> tuple[list[np.ndarray], float]:
    """One segment's boundary values, one per joint (or one for all), and its one t1, checked."""
    arrays = []
    for name, value in zip(names, values):
        arr = as_float_array(value, name, unit=_UNITS[name])
        if arr.ndim > 1:
            raise InvalidInputError(
                f"{name} must be one value per joint (a flat list), got an array of shape {arr.shape}.")
        arrays.append(np.atleast_1d(arr))
    t1_arr = as_float_array(t1, "t1", unit="s")
    if t1_arr.size != 1:
        raise InvalidInputError(
            f"t1 must be one travel time for all joints (they are synchronised), got shape {t1_arr.shape}."
        )
    t1f = float(t1_arr.reshape(()))
    if not t1f > 0:
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {t1f}: a move needs time to happen.")
    shape = _common_shape(names, arrays)
    return [np.array(np.broadcast_to(a, shape), dtype=float) for a in arrays], t1f


def shaped_segment(profile: Profile, q0, q1, v0, v1, t1) -> "Segment":
    """One Segment of ``profile`` (a Profile) through checked boundary values (one per joint, or
    one for all) in ``t1`` seconds."""
    (q0, q1, v0, v1), t1 = segment_values(("q0", "q1", "v0", "v1"), (q0, q1, v0, v1), t1)
    pieces = profile.pieces(q0[None], q1[None], v0[None], v1[None], np.array([t1]))
    a0, a1 = profile.end_accelerations(pieces)
    return Segment(str(profile), pieces.take(0), t1, q0, q1, v0, v1, a0[0], a1[0])


@dataclass(frozen=True, repr=False)
class Segment:
    """One move of every joint from ``q0`` to ``q1`` in ``t1`` seconds, with velocities ``v0``,
    ``v1`` and accelerations ``a0``, ``a1`` at its ends, as each joint's polynomial pieces
    (``pieces``: their breaks (joints, pieces + 1), s from the segment's start, and coefficients
    (joints, pieces, n + 1), ascending powers of the time since each piece's start). Build one
    with :func:`~morolab.cubic`, :func:`~morolab.quintic`, or the planner.

    >>> import morolab as ml
    >>> seg = ml.cubic(q0=[0, 0], q1=[10, 20], v0=0, v1=0, t1=1.0)
    >>> seg
    Segment(cubic, 2 joints, t1 = 1 s, q0 = [0, 0]° -> q1 = [10, 20]°)
    >>> seg.at(0.5).v
    array([15., 30.])
    """

    profile: str
    pieces: Pieces
    t1: float
    q0: np.ndarray
    q1: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    a0: np.ndarray
    a1: np.ndarray

    @property
    def joints(self) -> int:
        return self.pieces.coefficients.shape[0]

    @property
    def coefficients(self) -> np.ndarray:
        """The polynomial of each joint, (joints, n + 1), for a profile of one piece per joint
        (cubic, quintic, spline); a piecewise profile has :attr:`pieces` instead."""
        if self.pieces.count != 1:
            raise InvalidInputError(
                f"a {self.profile} segment has {self.pieces.count} pieces per joint, not one polynomial: read "
                "segment.pieces (their breaks and coefficients)."
            )
        return self.pieces.coefficients[:, 0, :]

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
        p = self.pieces
        return State(t, *(evaluate_pieces(p.coefficients, p.breaks, t[..., None], d) for d in range(4)))

    def peak_velocity(self) -> np.ndarray:
        """The largest |v| each joint reaches over [0, t1] (°/s), found from the roots of a(t)."""
        return peak_speeds(self.pieces.coefficients, self.pieces.lengths).max(axis=-1)

    def __repr__(self) -> str:
        return (
            f"Segment({self.profile}, {self.joints} joint{'s' if self.joints != 1 else ''}, "
            f"t1 = {self.t1:.4g} s, q0 = {_fmt(self.q0)}° -> q1 = {_fmt(self.q1)}°)"
        )

    @property
    def breaks(self) -> np.ndarray:
        """Start and end time (s): [0, t1]."""
        return np.array([0.0, self.t1])

    def sample(self, points: int = 200) -> State:
        """The state at ``points`` evenly spaced times from 0 to t1 (for plots)."""
        points = as_count(points, "points", minimum=2)
        return self.at(np.linspace(0.0, self.t1, points))

    def plot(self, quantities: str = "qvaj", *, points: int = 400):
        """Draw q, v, a and jerk (or the ``quantities`` picked from ``q v a j``) against time;
        returns a :class:`~morolab.viz.Plot`."""
        from ..viz import plot_trajectory

        return plot_trajectory(self, quantities, points=points)


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(values).ravel()) + "]"
