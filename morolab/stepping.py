"""The paper's linear move by min-velocity stepping (section 4.3.3, last paragraph): a
controller above the Backend interface, since it needs the servos' angle feedback."""

from __future__ import annotations

import numpy as np

from ._checks import as_positive
from .backend import Backend
from .errors import InvalidInputError
from .motor import PAPER, as_servos
from .planner import MIN_STEP, line_poses
from .recording import Recording

__all__ = ["linear_stepping"]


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


def linear_stepping(backend: Backend, start, goal, *, resolution: float = 5.0, lead: float = 1.5,
                    poll: float = 0.01, servo=None, timeout: float = 60.0) -> Recording:
    """The paper's linear move with min-velocity stepping (section 4.3.3, last paragraph).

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
    robot = backend.robot
    if robot is None:
        raise InvalidInputError("linear_stepping needs a backend with a robot (its IK makes the line's joint targets).")
    lead = as_positive(lead, "lead", unit="°")
    poll = as_positive(poll, "poll")
    timeout = as_positive(timeout, "timeout")
    servos = as_servos(servo if servo is not None else PAPER, robot.joints)
    _, poses = line_poses(robot, start, goal, resolution=resolution)
    targets = robot.ik_path(poses)
    floor_pwm = np.array([s.to_pwm(s.v_min) for s in servos])
    backend.reset(targets[0])
    notes: list[str] = []
    for k in range(1, len(targets)):
        if backend.now() >= timeout:
            notes.append(f"timed out after {timeout:g} s before point {k} of {len(targets) - 1}: the rest of the line was not run")
            break
        last = k == len(targets) - 1
        _step_to(backend, targets[k], floor_pwm, lead=None if last else lead, poll=poll, timeout=timeout)
    backend.send(np.zeros(robot.joints, dtype=int))
    backend.wait(0.3)
    mode = "min-velocity stepping" + (" (timed out)" if notes else "")
    return backend.recording(goal=targets[-1], line=np.array([poses[0], poses[-1]]), mode=mode, notes=tuple(notes))
