"""What the closed loops follow: the reference of a move (angles and velocities at each
instant), a plan slowed to what a coasting motor can follow, and the floor-aware line's time law
(a straight line timed so that the joints run at or above their floors; beyond the paper)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_float_array, as_positive
from ..errors import InvalidInputError

__all__ = ["Reference", "LineTiming", "stretched", "floor_aware_line"]


# ---- references: what the joints should do at each instant ---------------------------------
@dataclass(frozen=True, repr=False)
class Reference:
    """What the joints should do at each instant of a move: angles ``q`` (°) and velocities
    ``v`` (°/s), shape (samples, joints), every ``dt`` seconds; :meth:`at` interpolates.

    >>> import morolab as ml
    >>> move = ml.ptp([0, 0, 0], [20, -10, 5])
    >>> ref, k = stretched(move, decel_limit=270.0, top_speed=240.0)
    >>> round(k, 2), ref.duration == move.duration * k, [round(float(x), 3) for x in ref.at(ref.duration)[0]]
    (3.24, True, [20.0, -10.0, 5.0])
    >>> ref
    Reference(3 joints, 0.586 s every 1.99 ms)
    """

    dt: float
    q: np.ndarray  # (n, J) °
    v: np.ndarray  # (n, J) °/s

    @property
    def duration(self) -> float:
        return (len(self.q) - 1) * self.dt

    def __repr__(self) -> str:
        return f"Reference({self.q.shape[1]} joints, {self.duration:.3g} s every {self.dt * 1000:.3g} ms)"

    @property
    def times(self) -> np.ndarray:
        """The instants of the samples (s)."""
        return np.arange(len(self.q)) * self.dt

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Angles and velocities at ``t`` (s, clamped to the move), interpolated linearly."""
        x = min(max(t / self.dt, 0.0), len(self.q) - 1.0)
        i = min(int(x), len(self.q) - 2)
        f = x - i
        return self.q[i] + f * (self.q[i + 1] - self.q[i]), self.v[i] + f * (self.v[i + 1] - self.v[i])

    def monotone_from(self, goal: np.ndarray) -> np.ndarray:
        """Per joint, the time from which the reference only heads for (or rests at) ``goal``."""
        gap = goal - self.q
        toward = self.v * np.where(np.abs(gap) > 1e-6, np.sign(gap), 0.0)
        away = toward < -1e-6
        last = np.array([np.flatnonzero(away[:, j]).max() + 1 if away[:, j].any() else 0 for j in range(away.shape[1])])
        return last * self.dt


def stretched(trajectory, decel_limit: float, top_speed: float, dt: float = 0.002) -> tuple[Reference, float]:
    """The trajectory, slowed evenly (factor k >= 1) so that no joint must slow down harder than
    ``decel_limit`` °/s² (a coasting motor cannot shed more) or run faster than ``top_speed``."""
    probe = trajectory.sample(400)
    slowing = probe.a * probe.v < 0
    need = float(np.abs(probe.a)[slowing].max()) if slowing.any() else 0.0
    k = max(1.0, math.sqrt(need / decel_limit), float(np.abs(probe.v).max()) / top_speed)
    n = int(math.ceil(k * trajectory.duration / dt)) + 1
    t = np.linspace(0.0, trajectory.duration, n)
    state = trajectory.at(t)
    return Reference(k * trajectory.duration / (n - 1), state.q, state.v / k), k


@dataclass(frozen=True)
class LineTiming:
    """The floor-aware line's time law (:func:`floor_aware_line`), with why these values:

    - ``margin``: each joint runs 5 % above its floor where its share of the motion allows;
    - ``speed_max`` (mm/s): the TCP at most 90 mm/s;
    - ``accel`` (mm/s²): the TCP speeds up from rest (and slows down to it) at most 600 mm/s²;
    - ``joint_accel`` (°/s²): no joint speeds up harder than 270 (a coasting motor sheds at most
      about 400 °/s², 300 if its coasting is 25 % weaker); a closed loop sets its ``decel_limit``;
    - ``joint_decel`` (°/s²): no joint slows down harder than 160, so it reaches its floor before
      the goal and is cut near the floor (with 270, a few lines in a hundred overshoot at the end
      by half a degree);
    - ``smooth`` (s): the speed is averaged over 0.12 s of travel;
    - ``dt`` (s): the reference is sampled every 2 ms.

    >>> LineTiming(speed_max=60)
    LineTiming(margin=1.05, speed_max=60, accel=600.0, joint_accel=270.0, joint_decel=160.0, smooth=0.12, dt=0.002)
    """

    margin: float = 1.05
    speed_max: float = 90.0
    accel: float = 600.0
    joint_accel: float = 270.0
    joint_decel: float = 160.0
    smooth: float = 0.12
    dt: float = 0.002

    def __post_init__(self) -> None:
        units = {"margin": "", "speed_max": "mm/s", "accel": "mm/s²", "joint_accel": "°/s²", "joint_decel": "°/s²",
                 "smooth": "s", "dt": "s"}
        for name, unit in units.items():
            as_positive(getattr(self, name), f"LineTiming.{name}", unit=unit)


def floor_aware_line(robot, start, goal, floor, *, top=None, timing: LineTiming | None = None):
    """A time law for the straight line from pose ``start`` to pose ``goal`` under a velocity floor.

    Along the line (arc length s, mm) every joint's rate is ``dq/ds`` (°/mm). The TCP speed
    ``ds/dt`` (mm/s) is chosen, point by point, as the largest of ``margin * floor_j / |dq_j/ds|``
    over the joints that move, so each runs at or above its floor ``floor_j`` (°/s) wherever its
    share of the motion allows; capped at ``speed_max`` (mm/s) and at what keeps every joint under
    ``top`` (°/s). Where a joint's share is too small (near its reversal) it runs below its floor
    and the controller pulses it. The speed is smoothed over ``smooth`` seconds and limited to
    ``accel`` mm/s² from rest at both ends, and wherever a joint would need more than
    ``joint_accel`` °/s² to speed up (``joint_decel`` to slow down) to follow it. The numbers
    are ``timing``'s (a :class:`LineTiming`; default its defaults).

    Returns ``(t, s, q, v)``: times (s), arc length (mm), joint angles (°) and velocities (°/s),
    sampled every ``timing.dt`` seconds.

    >>> import morolab as ml
    >>> t, s, q, v = floor_aware_line(ml.robot("rrr-scara"), [161.37, -113.63, 0], [161.37, 10.13, 0], [27.6] * 3)
    >>> round(float(s[-1]), 2), bool(t[-1] < 3.0)
    (123.76, True)
    """
    timing = LineTiming() if timing is None else timing
    if not isinstance(timing, LineTiming):
        raise InvalidInputError(f"timing must be a LineTiming (morolab.control.LineTiming(...)), got {timing!r}.")
    p0, p1, length = _line_ends(robot, start, goal)
    floor = as_float_array(floor, "floor", unit="°/s").reshape(-1)
    m = max(200, int(length / 0.25))
    u = np.linspace(0.0, 1.0, m + 1)
    s = u * length
    q = robot.ik_path(p0 + u[:, None] * (p1 - p0))
    rate = np.gradient(q, s, axis=0)  # °/mm
    moving = np.abs(q[-1] - q[0]) + np.ptp(q, axis=0) > 1.0
    with np.errstate(divide="ignore"):
        need = np.where(moving, timing.margin * floor / np.abs(rate), 0.0)
    sdot = np.minimum(need.max(axis=1), timing.speed_max)
    if top is not None:
        with np.errstate(divide="ignore"):
            cap = np.min(np.asarray(top, dtype=float) / np.maximum(np.abs(rate), 1e-9), axis=1)
        sdot = np.minimum(sdot, cap)
    sdot = _smoothed(sdot, s, timing.smooth)
    _joints_can_follow(sdot, s, rate, timing)
    mean = 0.5 * (sdot[1:] + sdot[:-1])
    t_of_s = np.concatenate([[0.0], np.cumsum((s[1] - s[0]) / np.maximum(mean, 1e-6))])
    t = np.arange(0.0, t_of_s[-1] + timing.dt, timing.dt)
    s_t = np.interp(t, t_of_s, s)
    q_t = np.column_stack([np.interp(s_t, s, q[:, j]) for j in range(q.shape[1])])
    v_t = np.column_stack([np.interp(s_t, s, rate[:, j] * sdot) for j in range(q.shape[1])])
    return t, s_t, q_t, v_t


def _line_ends(robot, start, goal):
    """The line's two poses, checked, and its length (mm)."""
    p0 = as_float_array(start, "start", unit="mm").reshape(-1)
    p1 = as_float_array(goal, "goal", unit="mm").reshape(-1)
    names = len(robot.pose_names)
    if p0.size != names or p1.size != names:
        raise InvalidInputError(f"a {robot.name} pose has {names} coordinates ({', '.join(robot.pose_names)}), "
                                f"got {p0.size} and {p1.size}.")
    metric = np.array([u == "mm" for u in robot.pose_units])
    length = float(np.linalg.norm((p1 - p0)[metric]))
    if length < 1.0:
        raise InvalidInputError(f"the line is {length:.3g} mm long: a floor-aware line needs at least 1 mm.")
    return p0, p1, length


def _smoothed(sdot: np.ndarray, s: np.ndarray, smooth: float) -> np.ndarray:
    """The speed along the path averaged over about ``smooth`` seconds of travel, and 0 at both ends."""
    width = max(1, int(round(smooth * float(np.median(sdot)) / (s[1] - s[0]))))
    kernel = np.ones(width) / width
    padded = np.concatenate([np.full(width, sdot[0]), sdot, np.full(width, sdot[-1])])
    sdot = np.convolve(padded, kernel, mode="same")[width:-width]
    sdot[0] = sdot[-1] = 0.0
    return sdot


def _joints_can_follow(sdot: np.ndarray, s: np.ndarray, rate: np.ndarray, timing: LineTiming) -> None:
    """Lower the speed (in place) until every joint can follow it.

    The TCP's acceleration is limited so that no joint speeds up or slows down harder than
    ``timing.joint_accel`` (°/s²; a coasting motor sheds at most ~400 °/s²): a joint's acceleration is
    q'' sdot² + q' s'' (the path's bend and the TCP's own acceleration), so the speed is lowered
    wherever the bend alone asks too much, and again until every joint can follow.
    """
    ds = s[1] - s[0]
    limit = np.minimum(timing.accel, timing.joint_accel / np.maximum(np.abs(rate), 1e-9).max(axis=1))
    bend = np.gradient(rate, s, axis=0)
    for _ in range(40):
        _limit_acceleration(sdot, limit, ds, timing.joint_decel / timing.joint_accel)
        joint = bend * sdot[:, None] ** 2 + rate * np.gradient(0.5 * sdot**2, s)[:, None]
        over = np.abs(joint).max(axis=1) > timing.joint_accel * 1.02
        if not over.any():
            break
        near = np.convolve(over.astype(float), np.ones(9), mode="same") > 0
        sdot[near] *= 0.95


def _limit_acceleration(sdot: np.ndarray, limit: np.ndarray, ds: float, slowing: float = 1.0) -> None:
    """Lower ``sdot`` (in place) so that it rises by at most ``limit`` (mm/s²) and falls by at
    most ``slowing * limit`` along the path (points ``ds`` mm apart)."""
    for i in range(1, len(sdot)):
        sdot[i] = min(sdot[i], math.sqrt(sdot[i - 1] ** 2 + 2 * limit[i] * ds))
    for i in range(len(sdot) - 2, -1, -1):
        sdot[i] = min(sdot[i], math.sqrt(sdot[i + 1] ** 2 + 2 * slowing * limit[i] * ds))
