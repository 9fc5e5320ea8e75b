"""The paper's linear move by min-velocity stepping (section 4.3.3, last paragraph): a
controller above the Backend interface, since it needs the servos' angle feedback."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import as_positive
from .backend import Backend
from .controller import Controller
from .motor import PAPER, as_servos
from .planner import MIN_STEP, line_poses
from .recording import Recording

__all__ = ["Stepping", "linear_stepping"]

#: The Backend primitives stepping uses.
NEEDS = ("reset", "send", "wait", "angles", "now", "recording")


def _step_to(backend: Backend, target: np.ndarray, floor_pwm: np.ndarray, *, lead: float | None,
             poll: float, timeout: float) -> None:
    """Run every joint that has to move towards ``target`` at v_min, stopping each once its
    readout reaches its target; return early once the joint with the longest way is within
    ``lead`` degrees of its target (None: wait for every joint)."""
    here = backend.angles().astype(float)
    way = target - here
    direction = np.sign(way)
    running = np.abs(way) >= MIN_STEP
    backend.send(np.where(running, direction * floor_pwm, 0).astype(int))
    longest = int(np.argmax(np.abs(way)))
    while backend.now() < timeout:
        backend.wait(poll)
        here = backend.angles().astype(float)
        arrived = running & (direction * (target - here) <= 0)
        if arrived.any():
            running &= ~arrived
            backend.send(np.where(running, direction * floor_pwm, 0).astype(int))
        if not running.any():
            return
        if lead is not None and abs(target[longest] - here[longest]) <= lead:
            return


@dataclass(frozen=True)
class Stepping(Controller):
    """The paper's min-velocity stepping (section 4.3.3, last paragraph) as a controller.

    Towards each target every joint that must move runs at v_min (the PWM for v_min of
    ``servo``'s calibration, in its direction) and is stopped once its readout reaches its
    target; angles are read every ``poll`` seconds, and after ``timeout`` seconds the rest is
    left out (the recording's notes say so).

    - :meth:`linear`: the line from pose ``start`` to pose ``goal`` cut into points every
      ``resolution`` mm and solved by IK; when the joint with the longest way is within ``lead``
      degrees (the paper: 1 to 2°) of its point, the next point's targets are taken.
    - :meth:`run`: a planned trajectory's waypoints, one after the other, stopping at each.

    >>> import morolab as ml
    >>> rec = ml.Stepping(resolution=5).linear(ml.SimBackend("rrr-scara"), [161.37, -113.63, 0], [161.37, 10.13, 0])
    >>> rec.mode, rec.metrics()["stops"] > 0, rec.trace
    ('min-velocity stepping', True, None)
    """

    resolution: float = 5.0
    lead: float = 1.5
    poll: float = 0.01
    servo: object = None
    timeout: float = 60.0

    def __post_init__(self) -> None:
        as_positive(self.lead, "lead", unit="°")
        as_positive(self.poll, "poll")
        as_positive(self.timeout, "timeout")

    def __repr__(self) -> str:
        return (f"Stepping(at v_min to points {self.resolution:g} mm apart, next point {self.lead:g}° ahead, "
                f"readout every {self.poll * 1000:g} ms)")

    def run(self, backend, trajectory) -> Recording:
        """Step through ``trajectory``'s waypoints at v_min, stopping at each (its servos'
        calibration unless ``servo`` is given)."""
        trajectory = self.check_trajectory(trajectory)
        self.check_backend(backend, trajectory.joints, needs=NEEDS)
        servo = self.servo if self.servo is not None else (trajectory.servos or PAPER)
        line = self.line_of(trajectory)
        return self._walk(backend, trajectory.waypoints, servo, line=line, lead=None)

    def linear(self, backend, start, goal) -> Recording:
        """The paper's stepping line from pose ``start`` to pose ``goal``."""
        robot = self.robot_of(backend, "min-velocity stepping")
        self.check_backend(backend, robot.joints, needs=NEEDS)
        _, poses = line_poses(robot, start, goal, resolution=self.resolution)
        targets = robot.ik_path(poses)
        return self._walk(backend, targets, self.servo if self.servo is not None else PAPER,
                          line=np.array([poses[0], poses[-1]]), lead=self.lead)

    def _walk(self, backend, targets: np.ndarray, servo, *, line, lead: float | None) -> Recording:
        """From ``targets[0]`` to each target in turn; ``lead`` for all but the last (None: stop at each)."""
        servos = as_servos(servo, targets.shape[1])
        floor_pwm = np.array([s.to_pwm(s.v_min) for s in servos])
        backend.reset(targets[0])
        notes: list[str] = []
        for k in range(1, len(targets)):
            if backend.now() >= self.timeout:
                notes.append(f"timed out after {self.timeout:g} s before point {k} of {len(targets) - 1}: "
                             "the rest of the line was not run")
                break
            last = k == len(targets) - 1
            _step_to(backend, targets[k], floor_pwm, lead=None if last else lead, poll=self.poll, timeout=self.timeout)
        backend.send(np.zeros(targets.shape[1], dtype=int))
        backend.wait(0.3)
        mode = "min-velocity stepping" + (" (timed out)" if notes else "")
        extra = {} if line is None else {"line": line}
        return backend.recording(goal=targets[-1], mode=mode, notes=tuple(notes), **extra)


def linear_stepping(backend: Backend, start, goal, *, resolution: float = 5.0, lead: float = 1.5,
                    poll: float = 0.01, servo=None, timeout: float = 60.0) -> Recording:
    """The paper's linear move with min-velocity stepping (section 4.3.3, last paragraph):
    ``Stepping(resolution=..., lead=..., poll=..., servo=..., timeout=...).linear(backend, start, goal)``.

    The line from pose ``start`` to pose ``goal`` is cut into points every ``resolution`` mm and
    solved by IK. Towards each point every joint runs at v_min (the servo's PWM for v_min, in its
    direction) and is stopped once its readout reaches its target; when the joint with the
    longest way is within ``lead`` degrees (the paper: 1 to 2°) of its target, the next point's
    targets are taken. Angles are read every ``poll`` seconds; after ``timeout`` seconds the
    rest of the line is left out and the recording's notes say so. Needs a backend with a robot.

    >>> import morolab as ml
    >>> rec = ml.linear_stepping(ml.SimBackend("rrr-scara"), [161.37, -113.63, 0], [161.37, 10.13, 0])
    >>> rec.mode, rec.metrics()["stops"] > 0
    ('min-velocity stepping', True)
    """
    stepping = Stepping(resolution=resolution, lead=lead, poll=poll, servo=servo, timeout=timeout)
    return stepping.linear(backend, start, goal)
