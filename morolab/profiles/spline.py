"""The spline profile: a cubic per segment, as the paper's, but with via velocities that make the
move C2 (acceleration continuous) through the via points, instead of eq 18-19's heuristic.

Where a joint keeps its direction through a run of via points, their velocities m_k solve the
tridiagonal system of a clamped cubic spline (equal acceleration on both sides of each via
point)::

    m_{k-1} / h_{k-1} + 2 m_k (1 / h_{k-1} + 1 / h_k) + m_{k+1} / h_k = 3 (d_{k-1} / h_{k-1} + d_k / h_k)

with the segments' times h and slopes d = Δq / h, the run clamped at the speed it starts and
stops at. Where a joint turns back, or rests on either side of a via point, it passes there at
the rest speed, as eq 18-19 have it: the floor cannot command a turn inside a segment. A point
to point move is the cubic's.

>>> import numpy as np, morolab as ml
>>> move = ml.continuous_ptp([[0, 0], [40, 10], [50, 40], [90, 50]], profile="spline")
>>> [s.v1.round(2).tolist() for s in move.segments[:-1]]       # eq 18-19 say [68.97, 55.18] at both
[[77.77, 61.22], [77.77, 61.22]]
>>> ends = np.array([s.at(s.t1).a for s in move.segments[:-1]])
>>> starts = np.array([s.at(0.0).a for s in move.segments[1:]])
>>> bool(np.allclose(ends, starts))                             # the acceleration is continuous
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cubic import Cubic
from .registry import register_profile

__all__ = ["Spline", "clamped_velocities"]


def clamped_velocities(slopes: np.ndarray, times: np.ndarray, first: float, last: float) -> np.ndarray:
    """The velocities (°/s) at the knots of one joint's clamped cubic spline: ``slopes`` and
    ``times`` of its n segments, the speeds ``first`` and ``last`` at its two ends; n + 1 knots."""
    n = len(slopes)
    m = np.empty(n + 1)
    m[0], m[-1] = first, last
    if n > 1:
        inv = 1.0 / times
        diag = 2 * (inv[:-1] + inv[1:])
        rhs = 3 * (slopes[:-1] * inv[:-1] + slopes[1:] * inv[1:])
        rhs[0] -= inv[0] * first
        rhs[-1] -= inv[-1] * last
        system = np.diag(diag) + np.diag(inv[1:-1], 1) + np.diag(inv[1:-1], -1)
        m[1:-1] = np.linalg.solve(system, rhs)
    return m


@register_profile
@dataclass(frozen=True)
class Spline(Cubic):
    """A C2 cubic spline through the via points (a cubic per segment, the via velocities of a
    clamped spline where a joint keeps its direction). No parameters."""

    name = "spline"

    def via_velocities(self, slopes, times, rest):
        v_start, v_end = rest.astype(float), rest.astype(float)
        direction = np.sign(slopes)
        for j in range(slopes.shape[1]):
            way = direction[:, j]
            cut = np.flatnonzero((way[1:] != way[:-1]) | (way[1:] == 0)) + 1  # a run ends where the way changes
            for run in np.split(np.arange(len(way)), cut):
                if way[run[0]] == 0 or len(run) < 2:
                    continue
                m = clamped_velocities(slopes[run, j], times[run], rest[run[0], j], rest[run[-1], j])
                v_start[run, j], v_end[run, j] = m[:-1], m[1:]
        return v_start, v_end
