"""The simulated morobot: Smart Servo dynamics stepped at 1 kHz (or finer), and the robot's FK."""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_float_array, as_positive
from ..backend import Backend
from ..recording import Recording, detect_events
from ..robots import robot as get_robot
from ..errors import InvalidInputError
from .servo import ServoArray, ServoDynamics, servo_set
from .stepper import ServoStepper, check_dt

__all__ = ["SimBackend"]


class SimBackend(Backend):
    """A morobot in software: the default backend, no hardware needed.

    ``robot`` is a Robot or its name (or None for bare servos, then give ``joints``);
    ``servos`` one :class:`ServoDynamics` per joint (default :func:`servo_set` with ``seed``);
    ``dt`` the integration step in s (1 ms: 1 kHz recordings).

    Whatever PWM a servo got last keeps running until a new one arrives, as on the real bus.

    >>> import morolab as ml
    >>> sim = ml.SimBackend("rrr-scara", seed=1)
    >>> rec = sim.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
    >>> rec
    Recording(schedule on the rrr-scara, 3 joints, 1.15 s at 1000 Hz, 0 stops)
    """

    def __init__(self, robot="rrr-scara", *, servos=None, seed: int | None = 0, dt: float = 0.001, joints: int | None = None):
        self.robot = None if robot is None else get_robot(robot)
        if self.robot is None and joints is None:
            raise InvalidInputError("give a robot, or joints=N for bare servos without kinematics.")
        self.joints = self.robot.joints if self.robot is not None else int(joints)
        if joints is not None and self.robot is not None and joints != self.robot.joints:
            raise InvalidInputError(f"the {self.robot.name} has {self.robot.joints} joints, not {joints}.")
        self.servos = tuple(servos) if servos is not None else servo_set(self.joints, seed=seed)
        if len(self.servos) != self.joints or not all(isinstance(s, ServoDynamics) for s in self.servos):
            raise InvalidInputError(f"servos must be {self.joints} ServoDynamics, one per joint.")
        self.dt = check_dt(as_positive(dt, "dt"))
        self._stepper = ServoStepper(ServoArray([self.servos]), self.dt)
        self._counts_per_rev = np.array([x.counts_per_rev for x in self.servos], dtype=float)
        self.reset(np.zeros(self.joints))

    def __repr__(self) -> str:
        what = self.robot.name if self.robot is not None else f"{self.joints} bare servos"
        return f"SimBackend({what}, dt = {self.dt * 1000:g} ms, t = {self._t:.3f} s)"

    # ---- primitives ------------------------------------------------------------------------
    def reset(self, q) -> None:
        q = as_float_array(q, "q", unit="°").reshape(-1)
        if q.size != self.joints:
            raise InvalidInputError(f"reset needs {self.joints} joint angles, got {q.size}.")
        self._t = 0.0
        self._step = 0
        self._stepper.reset(q[None, :])
        self._log_pwm = [self._stepper.pwm[0].copy()]
        self._log_q = [self._stepper.pos[0].copy()]
        self._log_v = [self._stepper.vel[0].copy()]

    def send(self, pwm) -> None:
        p = as_float_array(pwm, "pwm").reshape(-1)
        if p.size != self.joints:
            raise InvalidInputError(f"send needs one PWM per joint ({self.joints}), got {p.size}.")
        if (np.abs(p) > 255).any() or (p != np.round(p)).any():
            raise InvalidInputError(f"PWM values must be whole numbers in -255..255, got {p.tolist()}.")
        for j, value in enumerate(p.astype(int).tolist()):
            self.send_joint(j, value)

    def send_joint(self, j: int, pwm: int) -> None:
        """Command one joint's PWM (0-based joint index), as one bus frame does."""
        self._stepper.send_one((0, j), int(pwm))

    def move_to(self, q, speed_rpm: float = 25.0) -> None:
        q = as_float_array(q, "q", unit="°").reshape(-1)
        if q.size != self.joints:
            raise InvalidInputError(f"move_to needs {self.joints} joint angles, got {q.size}.")
        rpm = as_positive(speed_rpm, "speed_rpm", unit="rpm")
        for j in range(self.joints):
            self.move_joint(j, float(q[j]), rpm)

    def move_joint(self, j: int, angle: float, speed_rpm: float) -> None:
        """Group A for one joint: regulate to ``angle`` (°) at ``speed_rpm``, then brake."""
        self._stepper.move((0, j), angle, float(speed_rpm) * 6.0)

    def now(self) -> float:
        return self._t

    def angles(self) -> np.ndarray:
        """Whole degrees, as the servo library reports them (from 4096 counts per revolution)."""
        return _readout(self._stepper.pos[0], self._counts_per_rev)

    def counts(self) -> np.ndarray:
        """The encoder counts (4096 per revolution) of each joint."""
        return np.rint(self._stepper.pos[0] / 360.0 * self._counts_per_rev).astype(int)

    def is_still(self) -> bool:
        """True when every joint is at rest and nothing drives it (PWM 0, or arrived)."""
        return bool(self._stepper.is_still()[0])

    def close(self) -> None:
        """Stop every servo (PWM 0). The simulator holds nothing else; it may be used again."""
        for j in range(self.joints):
            self.send_joint(j, 0)

    def wait(self, seconds: float) -> None:
        if seconds < 0 or not math.isfinite(seconds):
            raise InvalidInputError(f"wait needs a time of 0 s or more, got {seconds}.")
        stepper = self._stepper
        log_pwm, log_q, log_v = self._log_pwm, self._log_q, self._log_v
        pwm = stepper.pwm[0].copy()
        for _ in range(int(round(seconds / self.dt))):
            stepper.step()
            log_pwm.append(pwm)
            log_q.append(stepper.pos[0].copy())
            log_v.append(stepper.vel[0].copy())
        self._step += int(round(seconds / self.dt))
        self._t = self._step * self.dt

    def recording(self, **extra) -> Recording:
        t = np.arange(len(self._log_q)) * self.dt
        q = np.array(self._log_q)
        v = np.array(self._log_v)
        pwm = np.array(self._log_pwm, dtype=int)
        readout = _readout(q, self._counts_per_rev)
        with np.errstate(invalid="ignore"):  # a linkage driven apart gives NaN, not an error
            tcp = self.robot.fk(q, check=False) if self.robot is not None else None
        return Recording(t, pwm, q, readout, v, tcp, detect_events(t, v), robot=self.robot, **extra)


def _readout(q: np.ndarray, counts_per_rev: np.ndarray) -> np.ndarray:
    """Whole degrees from the encoder's counts, as the servo library reports an angle."""
    return np.rint(np.rint(q / 360.0 * counts_per_rev) * 360.0 / counts_per_rev).astype(int)
