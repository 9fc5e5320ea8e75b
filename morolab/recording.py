"""What a backend hands back after playing a plan: the :class:`Recording`, its events (starts,
stops, reversals) and the :func:`metrics` that judge a run. Plain data, like the planner's
Trajectory and Schedule; it imports nothing above it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Recording", "Event", "metrics", "detect_events", "count_stops", "STILL",
    "moving_state", "stop_counts", "sample_step", "tcp_jerk", "jerk_summary", "final_errors",
]

#: Below this speed (°/s) a joint counts as standing still when events are detected.
STILL = 2.0


@dataclass(frozen=True)
class Event:
    """Something a joint did at time ``t`` (s): ``'start'``, ``'stop'`` or ``'reverse'``."""

    t: float
    joint: int
    kind: str

    def __str__(self) -> str:
        return f"{self.t:.3f} s joint {self.joint + 1} {self.kind}"


@dataclass(frozen=True, repr=False)
class Recording:
    """What a backend recorded while it played a plan.

    ``t`` (s) at the backend's sample rate; per sample and joint the commanded ``pwm``, the true
    angles ``q`` (°, what the shaft really did, where the backend knows it), the ``readout`` (whole
    degrees, what the servo reports) and the velocity ``v`` (°/s); ``tcp`` the TCP path through
    the robot's FK (None without a robot). ``events`` lists starts, stops and reversals;
    ``goal`` is the plan's final joint angles, ``line`` the (start, goal) of a linear move.
    Its repr counts ``stops`` as :func:`metrics` does: stop-and-go, a joint stopping and
    starting again.
    """

    t: np.ndarray
    pwm: np.ndarray
    q: np.ndarray
    readout: np.ndarray
    v: np.ndarray
    tcp: np.ndarray | None
    events: tuple[Event, ...]
    robot: Any = None
    goal: np.ndarray | None = None
    line: np.ndarray | None = None
    mode: str = "schedule"
    notes: tuple[str, ...] = field(default=())

    @property
    def joints(self) -> int:
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def metrics(self) -> dict:
        """See :func:`metrics`."""
        return metrics(self)

    def __repr__(self) -> str:
        rate = (len(self.t) - 1) / self.duration if self.duration > 0 else 0.0
        stops = count_stops(self.events)
        robot = f" on the {self.robot.name}" if self.robot is not None else ""
        return (
            f"Recording({self.mode}{robot}, {self.joints} joint{'' if self.joints == 1 else 's'}, {self.duration:.3g} s at "
            f"{rate:.0f} Hz, {stops} stop{'' if stops == 1 else 's'})"
        )

    def plot(self, **kwargs):
        """Joint angles and PWM against time, and the TCP path against the target; returns the Figure."""
        from .viz import plot_recording

        return plot_recording(self, **kwargs)


def moving_state(v, still: float = STILL) -> np.ndarray:
    """Whether each joint counts as moving at each sample, with a hysteresis of ``still`` °/s:
    it starts moving above ``still`` and stops below half of it (in between it keeps its state).

    ``v`` (°/s) has time on its first axis and any shape after it; so has the result (bool).
    Each sample takes the state of the latest sample at or before it that was above ``still``
    or below ``still / 2``; before any such sample a joint stands still.

    >>> moving_state(np.array([0.0, 3.0, 1.5, 0.5, 1.5])).tolist()
    [False, True, True, False, False]
    """
    speed = np.abs(np.asarray(v, dtype=float))
    above = speed > still
    last = _latest(above | (speed < still / 2))
    return np.take_along_axis(above, np.maximum(last, 0), axis=0) & (last >= 0)


def _latest(flags: np.ndarray) -> np.ndarray:
    """Per sample (axis 0), the index of the latest sample at or before it where ``flags`` is
    True, or -1 if there is none."""
    index = np.arange(len(flags)).reshape((-1,) + (1,) * (flags.ndim - 1))
    return np.maximum.accumulate(np.where(flags, index, -1), axis=0)


def _transitions(v: np.ndarray, still: float) -> dict[str, np.ndarray]:
    """Per kind ('start', 'reverse', 'stop') a bool array (time, joint) of where it happens."""
    state = moving_state(v, still)
    before = np.vstack([np.zeros((1, v.shape[1]), dtype=bool), state[:-1]])
    above = np.abs(v) > still
    # a reversal: above ``still`` against the direction of the latest sample above it
    previous = np.vstack([np.full((1, v.shape[1]), -1), _latest(above)[:-1]])
    direction = np.take_along_axis(np.sign(v), np.maximum(previous, 0), axis=0)
    reverse = above & (previous >= 0) & (np.sign(v) != direction)
    return {"start": state & ~before, "reverse": reverse, "stop": before & ~state}


def detect_events(t: np.ndarray, v: np.ndarray, still: float = STILL) -> tuple[Event, ...]:
    """Starts, stops and reversals of each joint from its velocity, with a hysteresis of
    ``still`` °/s (moving above it, stopped below half of it: :func:`moving_state`). Sorted by
    time, then joint; a start against the joint's previous direction is also a reversal."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float).reshape(len(t), -1)
    if not len(t):
        return ()
    rows = []
    for order, (kind, where) in enumerate(_transitions(v, still).items()):
        rows.extend((int(i), int(j), order, kind) for i, j in zip(*np.nonzero(where)))
    rows.sort()
    return tuple(Event(float(t[i]), j, kind) for i, j, _, kind in rows)


def stop_counts(state: np.ndarray) -> np.ndarray:
    """Stop-and-go per run from :func:`moving_state` (time first, joints last): the starts of
    each joint after its first, summed over the joints. The array form of :func:`count_stops`."""
    state = np.asarray(state, dtype=bool)
    starts = state[0].astype(int) + (state[1:] & ~state[:-1]).sum(axis=0)
    return np.maximum(starts - 1, 0).sum(axis=-1)


def sample_step(t) -> float:
    """The sampling interval (s) of times ``t``: the median step, as jerk is computed with."""
    return float(np.median(np.diff(np.asarray(t, dtype=float))))


def _derivative(f: np.ndarray, dt: float, end: np.ndarray | None) -> np.ndarray:
    """d/dt along axis 0: central differences inside, one-sided at the first sample and at each
    run's last (``end[run]`` on axis 1; None: the array's last), as ``np.gradient`` does."""
    g = np.empty_like(f)
    g[1:-1] = (f[2:] - f[:-2]) / (2.0 * dt)
    g[0] = (f[1] - f[0]) / dt
    if end is None:
        g[-1] = (f[-1] - f[-2]) / dt
    else:
        runs = np.arange(f.shape[1])
        g[end, runs] = (f[end, runs] - f[end - 1, runs]) / dt
    return g


def tcp_jerk(tcp: np.ndarray, dt, end: np.ndarray | None = None) -> np.ndarray:
    """|d³p/dt³| (mm/s³) of TCP positions ``tcp`` (time first, coordinates last; mm) sampled
    every ``dt`` s.

    For a batch, ``tcp`` is (time, run, coordinate), ``end[run]`` each run's last sample and
    ``dt`` a scalar or one step per run: runs of different lengths share one array, and values
    after a run's end mean nothing.
    """
    dt = np.asarray(dt, dtype=float)[..., None] if np.ndim(dt) else float(dt)
    a = _derivative(_derivative(tcp, dt, end), dt, end)
    return np.linalg.norm(_derivative(a, dt, end), axis=-1)


def jerk_summary(jerk: np.ndarray, v: np.ndarray, end: np.ndarray | None = None):
    """(peak, rms) of ``jerk`` (time first) while anything moves, that is while any joint's
    speed in ``v`` (time, ..., joint; °/s) is above ``STILL / 2``; over the whole run if nothing
    does. With ``end`` (a batch, time x run), each run's samples up to its own end."""
    valid = np.ones(jerk.shape, dtype=bool)
    if end is not None:
        valid = np.arange(len(jerk))[:, None] <= end[None, :]
    window = (np.abs(v) > STILL / 2).any(axis=-1) & valid
    window = np.where(window.any(axis=0), window, valid)
    peak = np.where(window, jerk, -np.inf).max(axis=0)
    rms = np.sqrt(np.where(window, jerk**2, 0.0).sum(axis=0) / window.sum(axis=0))
    return peak, rms


def final_errors(robot, q_end: np.ndarray, goal: np.ndarray, tcp_end: np.ndarray | None = None):
    """Per joint |q_end - goal| (°), and the distance (mm) between the TCP positions of the
    two (None without a robot); ``tcp_end`` is the robot's pose at ``q_end`` where it is known
    already. Any leading shape, joints (pose coordinates) last."""
    joint = np.abs(q_end - goal)
    if robot is None:
        return joint, None
    if tcp_end is None:
        with np.errstate(invalid="ignore"):
            tcp_end = robot.fk(q_end, check=False)
    pos_cols = np.array([u == "mm" for u in robot.pose_units])
    return joint, np.linalg.norm((tcp_end - robot.fk(goal))[..., pos_cols], axis=-1)


def count_stops(events) -> int:
    """Stops in the sense of the paper's stop-and-go: a joint that stopped and later started
    again. A clean move, whose joints each start once and stop once, has 0."""
    count = 0
    stopped: set[int] = set()
    for e in events:
        if e.kind == "stop":
            stopped.add(e.joint)
        elif e.kind == "start" and e.joint in stopped:
            count += 1
            stopped.discard(e.joint)
    return count


def metrics(recording: Recording) -> dict:
    """Numbers that judge a run.

    - ``final_joint_error_deg``: per joint, |final true angle - goal| (°), and its maximum
      ``max_final_joint_error_deg``;
    - ``final_tcp_error_mm``: distance of the final TCP from the goal's (mm, position only);
    - ``max_line_deviation_mm``: for a linear move, the TCP's largest distance from the line;
    - ``stops``: stop-and-go events, a joint stopping and later starting again;
    - ``peak_jerk`` and ``rms_jerk``: of the TCP position (mm/s³), while anything moves.
    """
    r = recording
    out: dict[str, Any] = {"duration_s": r.duration}
    if r.goal is not None:
        robot = r.robot if r.tcp is not None else None
        err, tcp_err = final_errors(robot, r.q[-1], r.goal, None if robot is None else r.tcp[-1])
        out["final_joint_error_deg"] = err.tolist()
        out["max_final_joint_error_deg"] = float(err.max())
        if tcp_err is not None:
            out["final_tcp_error_mm"] = float(tcp_err)
    pos_cols = None
    if r.robot is not None and r.tcp is not None:
        pos_cols = np.array([u == "mm" for u in r.robot.pose_units])
        if r.line is not None:
            a, b = (np.asarray(x)[pos_cols] for x in r.line)
            p = r.tcp[:, pos_cols]
            d = b - a
            s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
            out["max_line_deviation_mm"] = float(np.linalg.norm(p - (a + s[:, None] * d), axis=1).max())
    out["stops"] = count_stops(r.events)
    if pos_cols is not None and len(r.t) > 5:
        peak, rms = jerk_summary(tcp_jerk(r.tcp[:, pos_cols], sample_step(r.t)), r.v)
        out["peak_jerk"] = float(peak)
        out["rms_jerk"] = float(rms)
    return out
