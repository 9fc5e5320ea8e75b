"""The Backend interface: what plays a plan on a robot, simulated or real.

Every backend (the simulated robot :class:`morolab.sim.SimBackend`, the default, and the serial
relay :class:`morolab.relay.RelayBackend` to a real Arduino Mega) implements the same primitives
(``reset``, ``send``, ``move_to``, ``wait``, ``angles``, ``now``, ``is_still``, ``recording``,
``close``); :meth:`Backend.run` and :meth:`Backend.run_group_a` are built on them, so a lesson
written against one runs on the other. Build one from a URL with :func:`morolab.open_backend`.

>>> import morolab as ml
>>> with ml.open_backend("sim:rrr-scara?seed=0") as robot:
...     rec = robot.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
>>> rec.metrics()["stops"]
0
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from ._checks import as_positive, as_scalar
from .errors import InvalidInputError
from .readout import ReadoutModel
from .recording import Recording
from .trajectory import Schedule

__all__ = ["Backend"]


class Backend(ABC):
    """The interface a robot (simulated or real) offers to morolab.

    Subclasses implement the primitives; :meth:`run` plays a Schedule with them and
    :meth:`run_group_a` moves with the servos' own regulators. A backend is a context manager:
    ``with`` closes it (PWM 0 to every servo, the port released) however the block ends.

    ``max_hold`` (s) is how long a command given by :meth:`send` is promised to keep running
    while the program says nothing to the backend: forever on the simulator; on the relay its
    watchdog period (its own :meth:`wait` and :meth:`angles` keep a command running longer).

    ``remote`` is True where commands and readouts cross a link with its own latency (the relay's
    USB): a controller then plays a timed pattern with :meth:`run`, by the board's clock, rather
    than command by command; ``schedule_start`` is where on the recording's time axis the last
    :meth:`run` started (0 where a run starts its recording).

    ``readout_model`` (a :class:`~morolab.ReadoutModel`) is what the backend says its angle
    readout is like (noise, age, outliers), which a closed loop's estimate expects: the
    simulator's is the one it draws from; elsewhere the Smart Servo's assumed one.
    """

    robot: Any = None
    joints: int = 0
    max_hold: float = math.inf
    remote: bool = False
    readout_model: ReadoutModel = ReadoutModel()

    @property
    def schedule_start(self) -> float:
        return 0.0

    @property
    def pwm_delay(self) -> np.ndarray:
        """How much later than its time (s, per joint) a :meth:`run`'s PWM change reaches each
        servo, on the time axis of this backend's recordings: none where commands act at once."""
        return np.zeros(self.joints)

    # ---- primitives (subclasses implement) ---------------------------------------------------
    @abstractmethod
    def reset(self, q) -> None:
        """Start a new recording with the joints at ``q`` (°)."""

    @abstractmethod
    def send(self, pwm) -> None:
        """Command a PWM per joint now (group B); it holds until the next command, for at most
        :attr:`max_hold` seconds."""

    @abstractmethod
    def move_to(self, q, speed_rpm: float = 25.0) -> None:
        """Send every joint to an angle with the servo's own speed regulation (group A)."""

    @abstractmethod
    def wait(self, seconds: float) -> None:
        """Let ``seconds`` pass while the servos do what they were told."""

    @abstractmethod
    def angles(self) -> np.ndarray:
        """The servos' angle readout (whole degrees)."""

    @abstractmethod
    def now(self) -> float:
        """Seconds since the last reset."""

    @abstractmethod
    def is_still(self) -> bool:
        """True when every joint has come to rest and no command is driving it."""

    @abstractmethod
    def recording(self, **extra) -> Recording:
        """Everything since the last reset."""

    @abstractmethod
    def close(self) -> None:
        """Stop every servo and release what the backend holds; calling it again does nothing."""

    def __enter__(self) -> "Backend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- built on the primitives -----------------------------------------------------------
    def run(self, schedule, *, settle: float = 0.5, final_stop: bool = True) -> Recording:
        """Play ``schedule`` from its start angles and record it, then ``settle`` seconds more.

        ``final_stop=False`` leaves out the closing PWM 0, as the published morobot library did:
        the last command keeps running.
        """
        settle = self.check_schedule(schedule, settle)
        self.reset(schedule.start if schedule.start is not None else np.zeros(self.joints))
        commands = list(schedule.commands())
        if not final_stop:
            commands = commands[:-1]
        for t, pwm in commands:
            self.wait(max(0.0, t - self.now()))
            self.send(pwm)
        self.wait(max(0.0, schedule.duration - self.now()) + settle)
        return self.recording(goal=schedule.goal, mode="schedule" if final_stop else "schedule, no final stop")

    def check_schedule(self, schedule, settle: float) -> float:
        """Refuse what this backend cannot play; returns ``settle`` (s) checked."""
        if not isinstance(schedule, Schedule):
            raise InvalidInputError(
                f"run() plays a Schedule (from ml.schedule(trajectory, slots)), got {type(schedule).__name__}."
            )
        if schedule.joints != self.joints:
            raise InvalidInputError(f"the schedule drives {schedule.joints} joints, this backend has {self.joints}.")
        settle = as_scalar(settle, "settle", unit="s")
        if settle < 0:
            raise InvalidInputError(f"settle must be 0 s or more, got {settle}.")
        return settle

    def run_group_a(self, start, goal, *, speed_rpm: float = 25.0, timeout: float = 20.0) -> Recording:
        """Move from ``start`` to ``goal`` (°) with group A commands (paper Fig. 2): every servo
        gets its target angle at once and regulates its own speed, stopping when it arrives.
        Waits until every joint is still (:meth:`is_still`), at most ``timeout`` seconds."""
        timeout = as_positive(timeout, "timeout")
        self.reset(start)
        self.move_to(goal, speed_rpm)
        step = 0.05
        while self.now() < timeout:
            self.wait(step)
            if self.is_still():
                break
        self.wait(0.2)
        return self.recording(goal=np.asarray(goal, dtype=float), mode=f"group A at {speed_rpm:g} rpm")
