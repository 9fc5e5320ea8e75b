"""What a backend hands back after playing a plan: the :class:`Recording`, its events (starts,
stops, reversals) and the :func:`metrics` that judge a run. Plain data, like the planner's
Trajectory and Schedule; it imports nothing above it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Recording", "Event", "metrics", "detect_events", "count_stops", "STILL"]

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


def detect_events(t: np.ndarray, v: np.ndarray, still: float = STILL) -> tuple[Event, ...]:
    """Starts, stops and reversals of each joint from its velocity, with a hysteresis of
    ``still`` °/s (moving above it, stopped below half of it)."""
    events: list[Event] = []
    for j in range(v.shape[1]):
        moving = False
        direction = 0.0
        for i in range(len(t)):
            speed = v[i, j]
            if not moving and abs(speed) > still:
                moving = True
                events.append(Event(float(t[i]), j, "start"))
                if direction and np.sign(speed) != direction:
                    events.append(Event(float(t[i]), j, "reverse"))
                direction = float(np.sign(speed))
            elif moving and abs(speed) < still / 2:
                moving = False
                events.append(Event(float(t[i]), j, "stop"))
            elif moving and np.sign(speed) != direction and abs(speed) > still:
                events.append(Event(float(t[i]), j, "reverse"))
                direction = float(np.sign(speed))
    events.sort(key=lambda e: (e.t, e.joint))
    return tuple(events)


def _jerk(tcp: np.ndarray, t: np.ndarray) -> np.ndarray:
    dt = float(np.median(np.diff(t)))
    a = np.gradient(np.gradient(tcp, dt, axis=0), dt, axis=0)
    return np.linalg.norm(np.gradient(a, dt, axis=0), axis=1)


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
        err = np.abs(r.q[-1] - r.goal)
        out["final_joint_error_deg"] = err.tolist()
        out["max_final_joint_error_deg"] = float(err.max())
    pos_cols = None
    if r.robot is not None and r.tcp is not None:
        pos_cols = np.array([u == "mm" for u in r.robot.pose_units])
        if r.goal is not None:
            goal_tcp = r.robot.fk(r.goal)
            out["final_tcp_error_mm"] = float(np.linalg.norm((r.tcp[-1] - goal_tcp)[pos_cols]))
        if r.line is not None:
            a, b = (np.asarray(x)[pos_cols] for x in r.line)
            p = r.tcp[:, pos_cols]
            d = b - a
            s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
            out["max_line_deviation_mm"] = float(np.linalg.norm(p - (a + s[:, None] * d), axis=1).max())
    out["stops"] = count_stops(r.events)
    if pos_cols is not None and len(r.t) > 5:
        moving = (np.abs(r.v) > STILL / 2).any(axis=1)
        jerk = _jerk(r.tcp[:, pos_cols], r.t)
        window = jerk[moving] if moving.any() else jerk
        out["peak_jerk"] = float(window.max())
        out["rms_jerk"] = float(np.sqrt(np.mean(window**2)))
    return out


