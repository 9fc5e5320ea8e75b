"""The trapezoid profile (LSPB, linear segments with parabolic blends): each joint speeds up at a
constant acceleration from its start speed v0 to a cruise speed V, cruises, and slows down at a
constant acceleration to its end speed v1. Three pieces per joint (the middle one a line).

Two ways to choose V, as the Robotics Toolbox's ``trapezoidal`` and Modern Robotics do:

- ``cruise`` r (1 < r <= 2, default 1.5): every joint ramps for the same share 1 - 1/r of t1 at
  each end (a third at 1.5, half at 2: a triangle), so all joints ramp together, and its cruise
  speed rises above its mean boundary speed v̄ = (v0 + v1) / 2 r times as far as its mean speed
  does: V - v̄ = r (Δq / t1 - v̄). From rest to rest V = r Δq / t1, the textbook's range
  Δq / t1 < V <= 2 Δq / t1.
- ``accel`` a (°/s²): every joint ramps at the same |a|, and its V follows from Δq, t1 and its
  boundary speeds (a quadratic); a joint whose move needs more acceleration than that is refused.

>>> import morolab as ml
>>> move = ml.ptp([0, 0], [60, 20], profile="trapezoid")
>>> move.peak_velocity().round(1)        # V - 25 = 1.5 (60 / 0.7249 - 25) °/s: the cubic's peak
array([111.7,  28.9])
>>> ml.ptp([0, 0], [60, 20], profile=ml.profile("trapezoid", accel=300))      # doctest: +ELLIPSIS
Traceback (most recent call last):
...
morolab.errors.ProfileLimitError: joint 1 cannot move 60° in 0.7249 s ... it needs at least 318.8 °/s². Give ...
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from .registry import Pieces, Profile, ShapeProblems, parameter, register_profile

__all__ = ["Trapezoid"]


def travel_frame(q0, q1, v0, v1, t1):
    """Boundary values in each joint's direction of travel: its sign ``d`` (+1 where it does not
    move), distance D >= 0, speeds u0, u1 along the way and the time t, all (S, J)."""
    q0, q1, v0, v1 = (np.asarray(x, dtype=float) for x in (q0, q1, v0, v1))
    d = np.where(q1 < q0, -1.0, 1.0)
    t = np.broadcast_to(np.asarray(t1, dtype=float)[..., None], q0.shape)
    return d, np.abs(q1 - q0), d * v0, d * v1, t


def phase_pieces(q0, frame: tuple, phases: list, degree: int) -> Pieces:
    """Pieces from phases in the travel frame: ``phases`` lists, first to last, (duration, accel,
    jerk): arrays (S, J) but for accel, which is None where the acceleration carries on from the
    phase before (0 at the start). They start at (0, u0) and end at (D, u1); the state is carried
    forward up to the longest phase (a cruise, say) and back from the end for the phases after
    it, so that the move ends at q1 however the phases' times were rounded. ``frame`` is
    :func:`travel_frame`'s; the pieces go from ``q0`` in each joint's own direction, with
    ``degree + 1`` coefficients each."""
    d, D, u0, u1, t = frame
    q0 = np.asarray(q0, dtype=float)
    split = int(np.argmax([np.max(p[0], initial=0.0) for p in phases]))
    q, v, a = np.zeros_like(u0), u0, np.zeros_like(u0)
    coefficients = []
    for k, (tau, accel, jerk) in enumerate(phases):
        if k == split + 1:  # the rest is carried back from the end
            q, v, a = _back_from_end(D, u1, phases[k:])
        a = a if accel is None else accel
        c = [q0 + d * q, d * v, d * a / 2, d * jerk / 6]
        coefficients.append(np.stack(c[: degree + 1], axis=-1))
        q, v, a = q + tau * (v + tau * (a / 2 + tau * jerk / 6)), v + tau * (a + tau * jerk / 2), a + tau * jerk
    ends = np.minimum(np.cumsum(np.stack([p[0] for p in phases], axis=-1), axis=-1), t[..., None])
    breaks = np.concatenate([np.zeros_like(t)[..., None], ends], axis=-1)
    breaks[..., -1] = t  # the last break is t1 itself, not a sum that rounds near it (nor one too long)
    return Pieces(breaks, np.stack(coefficients, axis=-2))


def _back_from_end(distance, u1, phases: list) -> tuple:
    """The state (q, v, a) from which ``phases`` end at (distance, u1), a = 0 at the end where
    the accelerations carry on."""
    q, v, a = distance, u1, np.zeros_like(u1)
    for tau, accel, jerk in reversed(phases):
        a = a - tau * jerk if accel is None else accel
        v = v - tau * (a + tau * jerk / 2)
        q = q - tau * (v + tau * (a / 2 + tau * jerk / 6))
    return q, v, a


@register_profile
@dataclass(frozen=True)
class Trapezoid(Profile):
    """Speed up at a constant acceleration, cruise, slow down (LSPB): ``cruise`` r in (1, 2],
    each ramp 1 - 1/r of t1 (default 1.5 when ``accel`` is not given), or ``accel`` (°/s²), the
    same ramp acceleration for every joint. Give one of the two."""

    name = "trapezoid"
    degree = 2
    pieces_per_joint = 3

    cruise: float | None = None
    accel: float | None = None

    def __post_init__(self) -> None:
        if self.cruise is not None and self.accel is not None:
            raise InvalidInputError(
                f"the trapezoid profile takes a cruise or an accel, not both (got cruise={self.cruise!r}, "
                f"accel={self.accel!r}): drop one."
            )
        accel = parameter(self.accel, "accel", self.name, unit="°/s²", optional=True)
        cruise = None if accel is not None else parameter(1.5 if self.cruise is None else self.cruise, "cruise",
                                                           self.name, unit="times the mean speed", above=1.0, most=2.0)
        object.__setattr__(self, "cruise", cruise)
        object.__setattr__(self, "accel", accel)

    def cruise_speed(self, q0, q1, v0, v1, t1):
        """Each joint's cruise speed V and its two ramp times, in the travel frame, with the frame
        (:func:`travel_frame`): ``(V, ramp0, ramp1, (d, D, u0, u1, t))``."""
        frame = d, D, u0, u1, t = travel_frame(q0, q1, v0, v1, t1)
        if self.cruise is not None:
            share = 1.0 - 1.0 / self.cruise
            ramp = share * t
            V = (D / t - share * (u0 + u1) / 2) / (1.0 - share)
            return V, ramp, ramp, frame
        a = np.maximum(self.accel, _least_accel(D, u0, u1, t))  # a refused joint still gets a finite shape
        V = _accel_cruise(a, D, u0, u1, t)
        return V, np.abs(V - u0) / a, np.abs(V - u1) / a, frame

    def pieces(self, q0, q1, v0, v1, t1) -> Pieces:
        V, ramp0, ramp1, frame = self.cruise_speed(q0, q1, v0, v1, t1)
        d, D, u0, u1, t = frame
        zero = np.zeros_like(V)
        with np.errstate(divide="ignore", invalid="ignore"):  # a ramp of no length has no acceleration
            up, down = (np.where(r > 0, (w - u) / np.where(r > 0, r, 1.0), 0.0) for r, w, u in
                        ((ramp0, V, u0), (ramp1, u1, V)))
        phases = [(ramp0, up, zero), (np.maximum(t - ramp0 - ramp1, 0.0), zero, zero), (ramp1, down, zero)]
        return phase_pieces(q0, frame, phases, self.degree)

    def peak_speed(self, q0, q1, v0, v1, t1, pieces=None) -> np.ndarray:
        """max(|v0|, |V|, |v1|): the speed is monotone on each ramp."""
        V, _, _, (d, D, u0, u1, t) = self.cruise_speed(q0, q1, v0, v1, t1)
        return np.maximum(np.maximum(np.abs(u0), np.abs(V)), np.abs(u1))

    def lowest_speed(self, q0, q1, v0, v1, t1, pieces=None) -> np.ndarray:
        """min(v0, V, v1) along the way."""
        V, _, _, (d, D, u0, u1, t) = self.cruise_speed(q0, q1, v0, v1, t1)
        return np.minimum(np.minimum(u0, V), u1)

    def problems(self, q0, q1, v0, v1, t1) -> ShapeProblems | None:
        if self.accel is None:
            return None
        d, D, u0, u1, t = travel_frame(q0, q1, v0, v1, t1)
        needed = _least_accel(D, u0, u1, t)
        short = self.accel < needed * (1 - 1e-12)
        if not short.any():
            return None
        return ShapeProblems(short, {"needed": needed, "distance": D, "time": t, "u0": u0, "u1": u1})

    def problem_words(self, joint: int, where: str, *, needed, distance, time, u0, u1) -> str:
        return (
            f"joint {joint + 1} cannot move {distance:.4g}°{where} in {time:.4g} s from {u0:.4g} to {u1:.4g} °/s at "
            f"{self.accel:g} °/s² with the trapezoid: it needs at least {needed:.1f} °/s². Give a larger accel, "
            "or a cruise instead."
        )


def _least_accel(D, u0, u1, t):
    """The smallest ramp acceleration with which a trapezoid covers D in t from u0 to u1: enough
    to change the speed at all, to cover D when it only speeds up and slows down (a triangle
    above both speeds), and to cover no more than D when it only slows down and speeds up."""
    s = u0 + u1
    root = np.sqrt((s * t - 2 * D) ** 2 + (t * (u0 - u1)) ** 2)
    above = ((2 * D - s * t) + root) / t**2
    below = ((s * t - 2 * D) + root) / t**2
    return np.maximum(np.maximum(above, below), np.abs(u1 - u0) / t)


def _accel_cruise(a, D, u0, u1, t):
    """The cruise speed V of ramps at |a| that cover D in t from u0 to u1: the root, among the
    four ways the ramps can go (each up or down), whose ramps go that way and fit in t."""
    s = u0 + u1
    ends = u0 * u0 + u1 * u1
    with np.errstate(invalid="ignore", divide="ignore"):
        candidates = [
            (s + a * t - np.sqrt((s + a * t) ** 2 - 2 * (ends + 2 * a * D))) / 2,  # up, then down
            (2 * a * D + u0 * u0 - u1 * u1) / (2 * a * t + 2 * (u0 - u1)),  # up, then up again to u1
            (2 * a * D + u1 * u1 - u0 * u0) / (2 * a * t + 2 * (u1 - u0)),  # down, then down again to u1
            (s - a * t + np.sqrt((s - a * t) ** 2 - 2 * (ends - 2 * a * D))) / 2,  # down, then up
        ]
    V = np.full_like(D, np.nan)
    slack = 1e-9 * (np.abs(u0) + np.abs(u1) + a * t)
    for v, (up0, up1) in zip(candidates, ((1, 1), (1, -1), (-1, 1), (-1, -1))):
        ways = (up0 * (v - u0) >= -slack) & (up1 * (v - u1) >= -slack)  # each ramp goes the way assumed
        fits = np.isfinite(v) & ways & (np.abs(v - u0) + np.abs(v - u1) <= a * t + slack) & np.isnan(V)
        V = np.where(fits, v, V)
    return np.where(np.isnan(V), (s + a * t) / 2, V)  # none fits only by rounding at a triangle's tip
