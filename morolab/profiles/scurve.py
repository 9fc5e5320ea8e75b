"""The S-curve profile: jerk-limited, seven phases per joint. Each joint changes its speed from
v0 to a cruise speed V in a ramp of three phases (jerk +j, then constant acceleration ±accel,
then jerk -j; without the middle phase where the change is too small to reach the
acceleration limit), cruises, and ramps to v1 the same way. Acceleration is 0 at both ends and
continuous throughout; the jerk is at most ``jerk``, the acceleration at most ``accel``.

The ramps use the limits, so the cruise is as long, and V as low, as they allow: V is the one
speed with which the seven phases cover Δq in exactly t1 (the distance grows with V, so it is
found by bisection, to the last bits). A ramp from u to V takes ``|V - u| / accel + accel /
jerk`` where ``|V - u| >= accel² / jerk`` and ``2 sqrt(|V - u| / jerk)`` below, and covers
``(u + V) / 2`` times its duration.

>>> import morolab as ml
>>> move = ml.ptp([0, 0], [60, 20], profile="scurve")
>>> move.peak_velocity().round(1)        # the cubic's are 111.7 and 28.9 °/s
array([89.1, 27.6])
>>> float(abs(move.at(move.duration * 0.3).jerk).max()) <= 50000.0
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .registry import Pieces, Profile, ShapeProblems, parameter, register_profile
from .trapezoid import phase_pieces, travel_frame

__all__ = ["SCurve", "ramp_time"]

#: Halvings of a speed interval in each bisection: from thousands of °/s to the last bits.
BISECTIONS = 64


def ramp_time(change, accel: float, jerk: float):
    """How long a jerk-limited ramp takes to change the speed by ``change`` (°/s, >= 0) from and
    to zero acceleration."""
    full = change >= accel * accel / jerk
    return np.where(full, change / accel + accel / jerk, 2 * np.sqrt(np.where(full, 0.0, change) / jerk))


def _bisect(f, lo, hi):
    """The point in [lo, hi] where the increasing ``f`` crosses 0, elementwise, by halving."""
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        below = f(mid) < 0
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


@register_profile
@dataclass(frozen=True)
class SCurve(Profile):
    """Jerk-limited, seven phases: ramps at most ``accel`` (°/s²) and ``jerk`` (°/s³), a cruise
    between them. The speed limit is the servo's top speed, as for every profile."""

    name = "scurve"
    degree = 3
    pieces_per_joint = 7

    accel: float = 2000.0
    jerk: float = 50000.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "accel", parameter(self.accel, "accel", self.name, unit="°/s²"))
        object.__setattr__(self, "jerk", parameter(self.jerk, "jerk", self.name, unit="°/s³"))

    def _ramp(self, change):
        return ramp_time(change, self.accel, self.jerk)

    def _distance(self, V, u0, u1, t):
        """How far the seven phases go in t with cruise speed V (a cruise of negative length where
        the ramps do not fit: the distance goes on smoothly)."""
        return V * t + (u0 - V) * self._ramp(np.abs(V - u0)) / 2 + (u1 - V) * self._ramp(np.abs(V - u1)) / 2

    def _bounds(self, u0, u1, t):
        """The slowest and fastest cruise speeds whose ramps fit in t (the ramps' time grows away
        from the boundary speeds), and whether any between fit: the slowest ramps together take
        longest half way between u0 and u1."""
        spare = lambda V: self._ramp(np.abs(V - u0)) + self._ramp(np.abs(V - u1)) - t  # noqa: E731
        low, high = np.minimum(u0, u1), np.maximum(u0, u1)
        reach = self.accel * t
        fastest = _bisect(spare, high, high + reach)
        slowest = -_bisect(lambda W: spare(-W), -low, -low + reach)
        return slowest, fastest, 2 * self._ramp(np.abs(u1 - u0) / 2) <= t * (1 + 1e-12)

    def cruise_speed(self, q0, q1, v0, v1, t1):
        """Each joint's cruise speed V in the travel frame, with the frame and where the limits
        cannot make the move: ``(V, (d, D, u0, u1, t), problems)``; problems is a kind per joint
        (0 none; 1 the speeds differ too much to change between them in t; 2 even the fastest
        cruise covers too little; 3 even the slowest covers too much) and the distance the limits
        reach (the shortest or longest possible)."""
        frame = d, D, u0, u1, t = travel_frame(q0, q1, v0, v1, t1)
        slowest, fastest, changes = self._bounds(u0, u1, t)
        short, far = self._distance(fastest, u0, u1, t), self._distance(slowest, u0, u1, t)
        V = _bisect(lambda W: self._distance(W, u0, u1, t) - D, slowest, fastest)
        kind = np.where(short < D * (1 - 1e-12), 2, np.where(far > D * (1 + 1e-12) + 1e-12, 3, 0))
        kind = np.where(~changes, 1, kind)
        return V, frame, (kind, np.where(kind == 2, short, far))

    def pieces(self, q0, q1, v0, v1, t1) -> Pieces:
        V, frame, _ = self.cruise_speed(q0, q1, v0, v1, t1)
        d, D, u0, u1, t = frame
        phases = self._ramp_phases(u0, V) + [(t - self._ramp(np.abs(V - u0)) - self._ramp(np.abs(V - u1)), None, 0 * t)]
        phases += self._ramp_phases(V, u1)
        phases[3] = (np.maximum(phases[3][0], 0.0),) + phases[3][1:]
        return phase_pieces(q0, frame, phases, self.degree)

    def _ramp_phases(self, u, w) -> list:
        """The three phases (duration, None, jerk) of a ramp from speed u to w."""
        change = np.abs(w - u)
        full = change >= self.accel**2 / self.jerk
        edge = np.where(full, self.accel / self.jerk, np.sqrt(np.where(full, 0.0, change) / self.jerk))
        middle = np.where(full, change / self.accel - self.accel / self.jerk, 0.0)
        j = np.sign(w - u) * self.jerk
        return [(edge, None, j), (middle, None, 0 * j), (edge, None, -j)]

    def peak_speed(self, q0, q1, v0, v1, t1, pieces=None) -> np.ndarray:
        """max(|v0|, |V|, |v1|): the speed is monotone on each ramp."""
        V, (d, D, u0, u1, t), _ = self.cruise_speed(q0, q1, v0, v1, t1)
        return np.maximum(np.maximum(np.abs(u0), np.abs(V)), np.abs(u1))

    def lowest_speed(self, q0, q1, v0, v1, t1, pieces=None) -> np.ndarray:
        """min(v0, V, v1) along the way."""
        V, (d, D, u0, u1, t), _ = self.cruise_speed(q0, q1, v0, v1, t1)
        return np.minimum(np.minimum(u0, V), u1)

    def problems(self, q0, q1, v0, v1, t1) -> ShapeProblems | None:
        V, (d, D, u0, u1, t), (kind, reach) = self.cruise_speed(q0, q1, v0, v1, t1)
        if not kind.any():
            return None
        return ShapeProblems(kind != 0, {"kind": kind, "reach": reach, "distance": D, "time": t, "u0": u0, "u1": u1})

    def problem_words(self, joint: int, where: str, *, kind, reach, distance, time, u0, u1) -> str:
        move = (f"joint {joint + 1} cannot move {distance:.4g}°{where} in {time:.4g} s from {u0:.4g} to {u1:.4g} °/s "
                f"with the S-curve's accel {self.accel:g} °/s² and jerk {self.jerk:g} °/s³")
        why = {1: "it cannot even change between those speeds in that time", 2: f"it covers at most {reach:.4g}°",
               3: f"it covers at least {reach:.4g}° at those end speeds"}[int(kind)]
        return f"{move}: {why}. Give larger limits (accel=..., jerk=...), or another profile."
