"""What plays a plan on a robot: the Backend interface, the Recording it returns, metrics, and the
paper's min-velocity stepping line, which needs angle feedback and so runs against a Backend.

Two backends share this interface: the simulated robot (:class:`morolab.sim.SimBackend`, the
default) and the serial relay to a real Arduino Mega. A lesson written against one runs on the
other.

Backends offer a few primitives (``reset``, ``send``, ``move_to``, ``wait``, ``angles``,
``recording``); :meth:`Backend.run` plays a whole :class:`~morolab.trajectory.Schedule` with them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import as_positive, as_scalar
from .errors import InvalidInputError

__all__ = ["Backend", "Recording", "Event", "metrics", "linear_stepping", "default_backend", "STILL"]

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
        stops = sum(1 for e in self.events if e.kind == "stop")
        robot = f" on the {self.robot.name}" if self.robot is not None else ""
        return (
            f"Recording({self.mode}{robot}, {self.joints} joint{'' if self.joints == 1 else 's'}, {self.duration:.3g} s at "
            f"{rate:.0f} Hz, {stops} stops)"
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
    starts_after_stop = 0
    stopped = [False] * r.joints
    for e in r.events:
        if e.kind == "stop":
            stopped[e.joint] = True
        elif e.kind == "start" and stopped[e.joint]:
            starts_after_stop += 1
            stopped[e.joint] = False
    out["stops"] = starts_after_stop
    if pos_cols is not None and len(r.t) > 5:
        moving = (np.abs(r.v) > STILL / 2).any(axis=1)
        jerk = _jerk(r.tcp[:, pos_cols], r.t)
        window = jerk[moving] if moving.any() else jerk
        out["peak_jerk"] = float(window.max())
        out["rms_jerk"] = float(np.sqrt(np.mean(window**2)))
    return out


class Backend:
    """The interface a robot (simulated or real) offers to morolab.

    Subclasses implement the primitives; :meth:`run` plays a Schedule with them.
    """

    robot: Any = None
    joints: int = 0

    # ---- primitives (subclasses implement) ---------------------------------------------------
    def reset(self, q) -> None:  # pragma: no cover - abstract
        """Start a new recording with the joints at ``q`` (°)."""
        raise NotImplementedError

    def send(self, pwm) -> None:  # pragma: no cover - abstract
        """Command a PWM per joint now (group B); it holds until the next command."""
        raise NotImplementedError

    def move_to(self, q, speed_rpm: float = 25.0) -> None:  # pragma: no cover - abstract
        """Send every joint to an angle with the servo's own speed regulation (group A)."""
        raise NotImplementedError

    def wait(self, seconds: float) -> None:  # pragma: no cover - abstract
        """Let ``seconds`` pass while the servos do what they were told."""
        raise NotImplementedError

    def angles(self) -> np.ndarray:  # pragma: no cover - abstract
        """The servos' angle readout (whole degrees)."""
        raise NotImplementedError

    def now(self) -> float:  # pragma: no cover - abstract
        """Seconds since the last reset."""
        raise NotImplementedError

    def recording(self, **extra) -> Recording:  # pragma: no cover - abstract
        """Everything since the last reset."""
        raise NotImplementedError

    # ---- built on the primitives -----------------------------------------------------------
    def run(self, schedule, *, settle: float = 0.5, final_stop: bool = True) -> Recording:
        """Play ``schedule`` from its start angles and record it, then ``settle`` seconds more.

        ``final_stop=False`` leaves out the closing PWM 0, as the published morobot library did:
        the last command keeps running.
        """
        from .trajectory import Schedule

        if not isinstance(schedule, Schedule):
            raise InvalidInputError(f"run() plays a Schedule (from trajectory.schedule()), got {type(schedule).__name__}.")
        if schedule.joints != self.joints:
            raise InvalidInputError(f"the schedule drives {schedule.joints} joints, this backend has {self.joints}.")
        settle = as_scalar(settle, "settle", unit="s")
        if settle < 0:
            raise InvalidInputError(f"settle must be 0 s or more, got {settle}.")
        self.reset(schedule.start if schedule.start is not None else np.zeros(self.joints))
        commands = list(schedule.commands())
        if not final_stop:
            commands = commands[:-1]
        for t, pwm in commands:
            self.wait(max(0.0, t - self.now()))
            self.send(pwm)
        self.wait(max(0.0, schedule.duration - self.now()) + settle)
        return self.recording(goal=schedule.goal, mode="schedule" if final_stop else "schedule, no final stop")

    def run_group_a(self, start, goal, *, speed_rpm: float = 25.0, timeout: float = 20.0) -> Recording:
        """Move from ``start`` to ``goal`` (°) with group A commands (paper Fig. 2): every servo
        gets its target angle at once and regulates its own speed, stopping when it arrives."""
        timeout = as_positive(timeout, "timeout")
        self.reset(start)
        self.move_to(goal, speed_rpm)
        step = 0.05
        while self.now() < timeout:
            self.wait(step)
            if self._all_still():
                break
        self.wait(0.2)
        return self.recording(goal=np.asarray(goal, dtype=float), mode=f"group A at {speed_rpm:g} rpm")

    def _all_still(self) -> bool:  # pragma: no cover - backends override
        return False


def linear_stepping(
    backend: Backend,
    start,
    goal,
    *,
    resolution: float = 5.0,
    lead: float = 1.5,
    poll: float = 0.01,
    servo=None,
    timeout: float = 60.0,
) -> Recording:
    """The paper's linear move with min-velocity stepping (section 4.3.3, last paragraph).

    The line from pose ``start`` to pose ``goal`` is cut into points every ``resolution`` mm and
    solved by IK. Towards each point every joint runs at v_min (the servo's PWM for v_min, in its
    direction) and is stopped once its readout reaches its target; when the joint with the
    longest way is within ``lead`` degrees (the paper: 1 to 2°) of its target, the next point's
    targets are taken. Angles are read every ``poll`` seconds. Needs a backend with a robot.
    """
    from .motor import PAPER, as_servos
    from .planner import MIN_STEP, line_poses

    robot = backend.robot
    if robot is None:
        raise InvalidInputError("linear_stepping needs a backend with a robot (its IK makes the line's joint targets).")
    lead = as_positive(lead, "lead", unit="°")
    poll = as_positive(poll, "poll")
    timeout = as_positive(timeout, "timeout")
    servos = as_servos(servo if servo is not None else PAPER, robot.joints)
    _, poses = line_poses(robot, start, goal, resolution=resolution)
    p0, p1 = poses[0], poses[-1]
    targets = robot.ik_path(poses)
    floor_pwm = np.array([s.to_pwm(s.v_min) for s in servos])

    backend.reset(targets[0])
    notes: list[str] = []
    running = np.zeros(robot.joints, dtype=bool)
    direction = np.zeros(robot.joints)
    for k in range(1, len(targets)):
        if backend.now() >= timeout:
            notes.append(f"timed out after {timeout:g} s before point {k} of {len(targets) - 1}: the rest of the line was not run")
            break
        target = targets[k]
        here = backend.angles().astype(float)
        way = target - here
        direction = np.sign(way)
        running = np.abs(way) >= MIN_STEP
        backend.send(np.where(running, direction * floor_pwm, 0).astype(int))
        longest = int(np.argmax(np.abs(way)))
        last = k == len(targets) - 1
        while backend.now() < timeout:
            backend.wait(poll)
            here = backend.angles().astype(float)
            arrived = running & (direction * (target - here) <= 0)
            if arrived.any():
                running &= ~arrived
                backend.send(np.where(running, direction * floor_pwm, 0).astype(int))
            if not running.any():
                break
            if not last and abs(target[longest] - here[longest]) <= lead:
                break
    backend.send(np.zeros(robot.joints, dtype=int))
    backend.wait(0.3)
    mode = "min-velocity stepping" + (" (timed out)" if notes else "")
    return backend.recording(goal=targets[-1], line=np.array([p0, p1]), mode=mode, notes=tuple(notes))


def default_backend(robot="rrr-scara", backend: str | None = None, *, seed: int | None = 0) -> Backend:
    """The backend a lesson should use: ``backend`` or, when None, the environment variable
    ``MOROLAB_BACKEND`` (``sim``, the default; ``serial``; or ``serial:PORT``).

    While the test suite runs (``MOROLAB_TEST`` set) a real robot is never touched: ``serial``
    raises :class:`~morolab.relay.RelayError` saying so.

    >>> default_backend("rrr-scara", "sim")
    SimBackend(rrr-scara, dt = 1 ms, t = 0.000 s)
    """
    import os

    choice = backend if backend is not None else os.environ.get("MOROLAB_BACKEND", "sim")
    if choice == "sim":
        from .sim import SimBackend

        return SimBackend(robot, seed=seed)
    if choice == "serial" or choice.startswith("serial:"):
        from .relay import RelayBackend

        return RelayBackend(choice.partition(":")[2] or None, robot=robot)
    raise InvalidInputError(f"unknown backend {choice!r}: use sim, serial or serial:PORT (MOROLAB_BACKEND).")
