"""What a backend hands back after playing a plan: the :class:`Recording`, its events (starts,
stops, reversals) and the :func:`metrics` that judge a run. Plain data, like the planner's
Trajectory and Schedule; it imports nothing above it.

The metrics are array functions, so that one run and a batch of thousands share them:
:func:`final_errors`, :func:`moving_state` (the hysteresis behind events and stop-and-go) and
:class:`MotionStats` (stop-and-go and TCP jerk, fed samples block by block), which
:func:`metrics` and :func:`morolab.simulate_many` both use.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Recording", "Event", "Trace", "metrics", "detect_events", "count_stops", "STILL",
    "moving_state", "sample_step", "MotionStats", "final_errors", "via_point_errors",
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
class Trace:
    """A closed loop's view of one run, at each readout: time ``t`` (s), the reference clock
    ``t_ref`` (s of the plan), the reference ``q_ref`` (°), the estimate ``q_hat`` (°) and its
    ``spread`` (°), the ``readout`` (°) and the ``pwm`` in force; ``stretch``, how much the plan
    was slowed (1: not at all), and ``topups``, the top-up pulses per joint. A closed loop's
    :class:`Recording` carries it (``recording.trace``); an open-loop one has None.

    >>> import morolab as ml
    >>> rec = ml.ClosedLoop(calibrate=False).run(ml.SimBackend("rrr-scara"), ml.ptp([0, 0, 0], [20, -10, 5]))
    >>> rec.trace
    Trace(93 readouts over 0.92 s, plan slowed x3.24, top-ups per joint [0, 0, 1])
    >>> rec.trace.q_hat.shape, ml.OpenLoop().run(ml.SimBackend("rrr-scara"), ml.ptp([0, 0, 0], [20, -10, 5])).trace
    ((93, 3), None)
    """

    t: np.ndarray
    t_ref: np.ndarray
    q_ref: np.ndarray
    q_hat: np.ndarray
    spread: np.ndarray
    readout: np.ndarray
    pwm: np.ndarray
    stretch: float = 1.0
    topups: tuple[int, ...] = ()

    def __repr__(self) -> str:
        return (f"Trace({len(self.t)} readouts over {self.t[-1]:.3g} s, plan slowed x{self.stretch:.2f}, "
                f"top-ups per joint {list(self.topups)})")

    def plot(self, joint: int | None = None):
        """Reference, estimate and readout per joint (or only ``joint``, 0-based), and the PWM;
        returns a :class:`~morolab.viz.Plot`."""
        from .viz import plot_trace

        return plot_trace(self, joint)

    def to_dict(self) -> dict:
        """Plain lists for JSON, one row per readout."""
        arrays = {name: getattr(self, name).tolist() for name in ("t", "t_ref", "q_ref", "q_hat", "spread", "readout", "pwm")}
        return {**arrays, "stretch": float(self.stretch), "topups": [int(n) for n in self.topups]}


@dataclass(frozen=True, repr=False)
class Recording:
    """What a backend recorded while it played a plan.

    ``t`` (s) at the backend's sample rate; per sample and joint the commanded ``pwm``, the true
    angles ``q`` (°, what the shaft really did, where the backend knows it), the ``readout`` (whole
    degrees, what the servo reports) and the velocity ``v`` (°/s); ``tcp`` the TCP path through
    the robot's FK (None without a robot). ``events`` lists starts, stops and reversals;
    ``goal`` is the plan's final joint angles, ``line`` the (start, goal) of a linear move;
    ``trace`` is a closed loop's own view of the run (:class:`Trace`), None for open loop.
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
    trace: Trace | None = None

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

    def via_point_errors(self, move) -> list[dict]:
        """See :func:`via_point_errors`."""
        return via_point_errors(self, move)

    def plot(self, **kwargs):
        """Joint angles and PWM against time, and the TCP path against the target; returns a
        :class:`~morolab.viz.Plot`."""
        from .viz import plot_recording

        return plot_recording(self, **kwargs)

    def to_dict(self) -> dict:
        """Plain lists for JSON: the samples, the events, the metrics and the trace (None for an
        open-loop run).

        >>> import json, morolab as ml
        >>> rec = ml.SimBackend("rrr-scara", seed=0).run(ml.schedule(ml.ptp([0, 0, 0], [20, -10, 5]), 10))
        >>> d = rec.to_dict()
        >>> d["mode"], d["robot"], len(d["t"]) == len(d["q"]), d["trace"]
        ('schedule', 'rrr-scara', True, None)
        >>> len(json.dumps(d)) > 1000
        True
        """
        def plain(a):
            return None if a is None else np.asarray(a).tolist()

        samples = {name: plain(getattr(self, name)) for name in ("t", "pwm", "q", "readout", "v", "tcp")}
        return {
            "mode": self.mode,
            "robot": None if self.robot is None else self.robot.name,
            **samples,
            "events": [{"t": float(e.t), "joint": int(e.joint), "kind": e.kind} for e in self.events],
            "goal": plain(self.goal),
            "line": plain(self.line),
            "notes": list(self.notes),
            "metrics": {k: plain(v) if isinstance(v, np.ndarray) else v for k, v in self.metrics().items()},
            "trace": None if self.trace is None else self.trace.to_dict(),
        }


def moving_state(v, still: float = STILL, before=None) -> np.ndarray:
    """Whether each joint counts as moving at each sample, with a hysteresis of ``still`` °/s:
    it starts moving above ``still`` and stops below half of it (in between it keeps its state).

    ``v`` (°/s) has time on its first axis and any shape after it; so has the result (bool).
    Each sample takes the state of the latest sample at or before it that was above ``still``
    or below ``still / 2``; before any such sample, the state ``before`` (default: still).

    >>> moving_state(np.array([0.0, 3.0, 1.5, 0.5, 1.5])).tolist()
    [False, True, True, False, False]
    """
    speed = np.abs(np.asarray(v, dtype=float))
    above = speed > still
    # per sample 2 * index + (above?) where it decides, -1 where not: the running maximum is the
    # latest decision, and its lowest bit what that decision was
    code = np.arange(0, 2 * len(speed), 2, dtype=np.int32 if len(speed) < 2**30 else np.int64)
    code = code.reshape((-1,) + (1,) * (speed.ndim - 1)) + above
    latest = np.maximum.accumulate(np.where(above | (speed < still / 2), code, -1), axis=0)
    return np.where(latest >= 0, (latest & 1).astype(bool), False if before is None else before)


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


def _any_joint(flags: np.ndarray) -> np.ndarray:
    """``flags.any(axis=-1)`` for a few joints on the last axis, one column at a time: numpy's
    reduction over a short last axis is several times slower."""
    out = flags[..., 0].copy()
    for j in range(1, flags.shape[-1]):
        out |= flags[..., j]
    return out


def sample_step(t) -> float:
    """The sampling interval (s) of times ``t``: the median step, as jerk is computed with."""
    return float(np.median(np.diff(np.asarray(t, dtype=float))))


def _derivative(f: np.ndarray, dt: np.ndarray, end: np.ndarray) -> np.ndarray:
    """d/dt along axis 0 of ``f`` (time, run, coordinate), as ``np.gradient`` takes it: central
    differences inside, one-sided at the first and last sample and at each run's ``end``."""
    g = np.empty_like(f)
    g[1:-1] = (f[2:] - f[:-2]) / (2.0 * dt)
    g[0] = (f[1] - f[0]) / dt
    g[-1] = (f[-1] - f[-2]) / dt
    runs = np.flatnonzero((end >= 1) & (end < len(f)))
    e = end[runs]
    g[e, runs] = (f[e, runs] - f[e - 1, runs]) / dt[runs]
    return g


class MotionStats:
    """Stop-and-go and the TCP's jerk of runs whose samples arrive in time order, block by block.

    The one implementation behind :func:`metrics` (one run, fed in one block) and the batch
    simulator (many runs of different lengths stepped together, fed a few dozen steps at a
    time, so that no history is kept). ``end[run]`` is each run's last sample index, ``dt``
    the sample step (s; one, or one per run), ``joints`` how many joints each run has.

    Per run: ``stops`` (the starts of each joint after its first, summed over the joints, as
    :func:`count_stops` counts them), and ``peak`` and ``rms`` of |d³p/dt³| (mm/s³) of TCP
    positions p, the derivatives taken as ``np.gradient`` takes them three times, over the
    samples where any joint is faster than ``STILL / 2`` (over the whole run if none is).
    """

    #: Samples kept from one block to the next: the jerk stencil reaches 3 each side.
    CARRY = 6

    def __init__(self, end, dt, joints: int):
        self.end = np.asarray(end, dtype=np.int64).reshape(-1)
        runs = len(self.end)
        self.dt = np.array(np.broadcast_to(np.asarray(dt, dtype=float), (runs,)))
        self.samples = 0  # how many samples have been fed
        self.state = np.zeros((runs, joints), dtype=bool)
        self.starts = np.zeros((runs, joints), dtype=np.int64)
        self.carry: tuple[np.ndarray, np.ndarray] | None = None  # the last samples' TCP and moving flags
        self.done = np.zeros(runs, dtype=np.int64)  # jerk accumulated for samples < done
        self.moving = [np.full(runs, -np.inf), np.zeros(runs), np.zeros(runs, dtype=np.int64)]
        self.overall = [np.full(runs, -np.inf), np.zeros(runs), np.zeros(runs, dtype=np.int64)]

    def feed(self, v: np.ndarray, tcp: np.ndarray | None = None) -> None:
        """The next samples: velocities ``v`` (time, run, joint; °/s) and, for the jerk, TCP
        positions ``tcp`` (time, run, coordinate; mm)."""
        index = self.samples + np.arange(len(v))
        state = moving_state(v, STILL, self.state)
        rises = state & ~np.concatenate([self.state[None], state[:-1]])
        rises &= (index[:, None] <= self.end[None, :])[..., None]
        self.starts += rises.sum(axis=0)
        self.state = state[-1]
        window = _any_joint(np.abs(v) > STILL / 2)
        if tcp is not None:
            self._jerk(tcp, window)
        self.samples += len(v)

    def _jerk(self, tcp: np.ndarray, window: np.ndarray) -> None:
        first = self.samples  # the sample index of tcp[0]
        if self.carry is not None:
            first -= len(self.carry[0])
            tcp = np.concatenate([self.carry[0], tcp])
            window = np.concatenate([self.carry[1], window])
        self.carry = tcp[-self.CARRY:], window[-self.CARRY:]
        last = first + len(tcp) - 1
        if len(tcp) < 2:
            return
        end, dt = self.end - first, self.dt[:, None]
        g = _derivative(_derivative(_derivative(tcp, dt, end), dt, end), dt, end)
        jerk = np.linalg.norm(g, axis=-1)
        # each run's samples whose stencil lies in what has arrived (all of it, up to its end)
        upto = np.where(self.end <= last, self.end, last - 3)
        local = np.arange(len(tcp))[:, None]
        take = (local >= self.done - first) & (local <= upto - first)
        self._add(self.moving, jerk, take & window)
        # the whole run counts only for a run that never moves: skip the runs that have
        unmoved = np.flatnonzero(self.moving[2] == 0)
        if len(unmoved):
            self._add(self.overall, jerk, take, unmoved)
        self.done = np.maximum(self.done, upto + 1)

    @staticmethod
    def _add(part: list, jerk: np.ndarray, take: np.ndarray, runs=slice(None)) -> None:
        jerk, take = jerk[:, runs], take[:, runs]
        part[0][runs] = np.maximum(part[0][runs], np.where(take, jerk, -np.inf).max(axis=0))
        part[1][runs] = part[1][runs] + np.where(take, jerk * jerk, 0.0).sum(axis=0)
        part[2][runs] = part[2][runs] + take.sum(axis=0)

    def finish_at_rest(self) -> None:
        """Every run stands still from the last ``CARRY`` samples on, for good: the samples up
        to each run's end have jerk 0 and nothing moving, and need not be fed."""
        left = np.maximum(self.end + 1 - self.done, 0)
        self.overall[0] = np.where(left > 0, np.maximum(self.overall[0], 0.0), self.overall[0])
        self.overall[2] = self.overall[2] + left  # (a run that moved never uses these)
        self.done = np.maximum(self.done, self.end + 1)
        self.samples = max(self.samples, int(self.end.max()) + 1)

    def drop(self, count: int) -> None:
        """Forget the first ``count`` runs (finished ones): the others are then runs 0, 1, ..."""
        for name in ("end", "dt", "state", "starts", "done"):
            setattr(self, name, getattr(self, name)[count:].copy())
        for part in (self.moving, self.overall):
            part[:] = [x[count:].copy() for x in part]
        if self.carry is not None:
            self.carry = tuple(x[:, count:].copy() for x in self.carry)

    @property
    def stops(self) -> np.ndarray:
        """Stop-and-go per run: the starts of each joint after its first, summed over the joints."""
        return np.maximum(self.starts - 1, 0).sum(axis=-1)

    def jerk(self) -> tuple[np.ndarray, np.ndarray]:
        """(peak, rms) of the jerk per run (mm/s³)."""
        use = self.moving[2] > 0
        peak = np.where(use, self.moving[0], self.overall[0])
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(np.where(use, self.moving[1], self.overall[1]) / np.where(use, self.moving[2], self.overall[2]))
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
    known = np.isfinite(goal).all(axis=-1)  # a batch's move without a goal has NaN errors
    goal_tcp = np.full(np.shape(tcp_end), np.nan)
    goal_tcp[known] = robot.fk(np.asarray(goal)[known])
    return joint, np.linalg.norm((tcp_end - goal_tcp)[..., pos_cols], axis=-1)


def via_point_errors(recording: Recording, move) -> list[dict]:
    """How far each joint was off at each via point of ``move`` (a plan through via points: its
    ``waypoints`` and the times of them, ``breaks``) in ``recording``, one row per via point and
    joint: ``via`` (1 for the first via point), ``joint`` (from 1), ``kind`` ("pass-through"
    where the joint keeps its direction, "reversal" where it turns back), ``at_time`` (°, the
    angle when the plan passes the via point, minus the via angle) and, for a reversal,
    ``turned`` (°, how far past (+) or short of (-) the via angle the joint really turned: its
    extreme angle between the neighbouring points; None for a pass-through point).

    >>> import morolab as ml
    >>> move = ml.continuous_ptp([[0, 0, 0], [40, 20, 10], [20, 40, 30]])    # joint 1 turns back at the via point
    >>> rec = ml.SimBackend("rrr-scara", seed=0).run(ml.schedule(move, 10))
    >>> [(r["joint"], r["kind"]) for r in rec.via_point_errors(move)]
    [(1, 'reversal'), (2, 'pass-through'), (3, 'pass-through')]
    """
    wp, breaks = np.asarray(move.waypoints, float), np.asarray(move.breaks, float)
    r = recording
    direction = np.sign(np.diff(wp, axis=0))
    rows = []
    for i in range(1, len(wp) - 1):
        near = (r.t >= breaks[i - 1]) & (r.t <= breaks[i + 1])
        for j in range(wp.shape[1]):
            d = direction[i - 1, j]
            kind = "pass-through" if d == direction[i, j] else "reversal"
            extreme = r.q[near, j].max() if d > 0 else r.q[near, j].min()
            rows.append({"via": i, "joint": j + 1, "kind": kind,
                         "at_time": float(np.interp(breaks[i], r.t, r.q[:, j]) - wp[i, j]),
                         "turned": float(d * (extreme - wp[i, j])) if kind == "reversal" else None})
    return rows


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
        stats = MotionStats([len(r.t) - 1], sample_step(r.t), r.joints)
        stats.feed(r.v[:, None], r.tcp[:, None][..., pos_cols])
        peak, rms = stats.jerk()
        out["peak_jerk"] = float(peak[0])
        out["rms_jerk"] = float(rms[0])
    return out
