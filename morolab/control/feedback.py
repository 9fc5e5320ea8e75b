"""What the two loops closed on the angle readout share (beyond the paper): the host-side
:class:`~morolab.ClosedLoop` and the on-board :class:`~morolab.OnBoardLoop` slow a plan the same
way, time a floor-aware line with the same settings, self-calibrate the same way and keep their
last run's trace; :class:`FeedbackLoop` holds those settings for both."""

from __future__ import annotations

import contextlib
import gc
import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from ..controller import Controller
from ..errors import InvalidInputError
from ..motor import PAPER, Servo
from ..recording import Trace
from .belief import MotorBelief
from .calibration import self_calibrate
from .reference import LineTiming, Reference, floor_aware_line, stretched

__all__ = ["FeedbackLoop", "quiet_collector"]


@contextlib.contextmanager
def quiet_collector(backend):
    """No cyclic garbage collection while a loop runs on a remote backend: a long collection
    would silence the host for longer than the relay's watchdog period."""
    collecting = gc.isenabled()
    if getattr(backend, "remote", False):
        gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()


def _finite(value) -> bool:
    """A real number (not a bool), finite."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


@dataclass(frozen=True, kw_only=True)
class FeedbackLoop(Controller):
    """The settings a loop on the angle readout has, whichever side closes it (a base class:
    use :class:`~morolab.ClosedLoop` or :class:`~morolab.OnBoardLoop`).

    - ``decel_limit`` (°/s²): plans and lines that ask a joint to speed up or slow down harder
      are slowed evenly, 270: a motor coasting on a dead-band PWM sheds at most ~400 °/s² (300
      if its coasting is 25 % weaker), and PWM 0 would brake at 1500 °/s² with a jerk; at 350
      the weakest motors overshoot the end of a line by up to a degree.
    - ``top_speed`` (°/s): nor faster than 240, 80 % of the Smart Servo's 300 °/s (50 rpm), to
      leave room for corrections.
    - ``line_margin``, ``line_speed`` (mm/s), ``line_accel`` (mm/s²), ``line_smooth`` (s),
      ``line_decel`` (°/s²): the floor-aware line's time law (:class:`LineTiming`, whose
      ``joint_accel`` is ``decel_limit``): 5 % above the floor, at most 90 mm/s, 600 mm/s² from
      rest, smoothed over 0.12 s, joints slowing down at most 160 °/s².
    - ``calibrate``: before its first move on a backend the loop runs each joint through a
      short PWM pattern (about 3 s, out and back) to learn its motor
      (:mod:`morolab.control.calibration`, with ``calibration_particles`` per joint: 1500 for
      ClosedLoop, which goes on learning during its moves, 5000 for OnBoardLoop, which does not);
      without it the loop starts from the prior (±25-30 % around the nominal motor).
    - ``servo``: the planner's calibration (v_min and the PWM line of eq 17); ``seed`` for the
      belief's draws.

    >>> import morolab as ml
    >>> ml.OnBoardLoop(line_speed=60, decel_limit=200).line_timing
    LineTiming(margin=1.05, speed_max=60, accel=600.0, joint_accel=200, joint_decel=160.0, smooth=0.12, dt=0.002)
    >>> ml.ClosedLoop(top_speed=0)
    Traceback (most recent call last):
      ...
    morolab.errors.InvalidInputError: ClosedLoop.top_speed must be a positive number, got 0.
    """

    decel_limit: float = LineTiming.joint_accel
    top_speed: float = 240.0
    line_margin: float = LineTiming.margin
    line_speed: float = LineTiming.speed_max
    line_accel: float = LineTiming.accel
    line_smooth: float = LineTiming.smooth
    line_decel: float = LineTiming.joint_decel
    calibrate: bool = True
    calibration_particles: int = 1500
    servo: Servo = PAPER
    seed: int = 0
    _memory: dict = field(default_factory=dict, repr=False, compare=False)

    #: Numeric settings that must be positive, and those that must be whole numbers.
    POSITIVE = ("decel_limit", "top_speed", "line_margin", "line_speed", "line_accel", "line_smooth", "line_decel",
                "calibration_particles")
    WHOLE = ("calibration_particles",)

    def __post_init__(self) -> None:
        name = type(self).__name__
        for key in self.POSITIVE:
            value = getattr(self, key)
            if not _finite(value) or value <= 0:
                raise InvalidInputError(f"{name}.{key} must be a positive number, got {value!r}.")
        for key in (*self.WHOLE, "seed"):
            value = getattr(self, key)
            if not _finite(value) or value != int(value) or value < 0:
                raise InvalidInputError(f"{name}.{key} must be a whole number, got {value!r}.")
        if not isinstance(self.calibrate, bool):
            raise InvalidInputError(f"{name}.calibrate must be True or False, got {self.calibrate!r}.")
        if not isinstance(self.servo, Servo):
            raise InvalidInputError(f"servo must be a morolab Servo (ml.PAPER, ml.servo_preset(...)), "
                                    f"got {self.servo!r}.")

    # ---- what the loop follows -------------------------------------------------------------------
    @property
    def line_timing(self) -> LineTiming:
        """The floor-aware line's time law these settings make."""
        return LineTiming(margin=self.line_margin, speed_max=self.line_speed, accel=self.line_accel,
                          joint_accel=self.decel_limit, joint_decel=self.line_decel, smooth=self.line_smooth)

    def reference(self, trajectory) -> tuple[Reference, float]:
        """``trajectory`` as the loop follows it, slowed evenly where it asks more than
        ``decel_limit`` or ``top_speed``; and the factor it was slowed by."""
        return stretched(trajectory, self.decel_limit, self.top_speed)

    def line_reference(self, robot, start, goal, floor) -> Reference:
        """The floor-aware line from pose ``start`` to pose ``goal`` for the joints' floors
        ``floor`` (°/s), under ``top_speed``."""
        t, _, q, v = floor_aware_line(robot, start, goal, floor, top=np.full(robot.joints, self.top_speed),
                                      timing=self.line_timing)
        return Reference(float(t[1] - t[0]), q, v)

    # ---- self-calibration ------------------------------------------------------------------------
    def learn(self, backend, q0) -> MotorBelief:
        """Self-calibrate on ``backend`` from joint angles ``q0`` (about 3 s of PWM patterns,
        out and back), or return what an earlier run there learnt."""
        known = self._calibrations()
        if backend not in known:
            known[backend] = self_calibrate(self, backend, q0)
        return known[backend]

    def calibration(self, backend) -> MotorBelief | None:
        """What self-calibration learnt about ``backend``'s motors (None before it ran)."""
        return self._calibrations().get(backend)

    def _calibrations(self) -> "weakref.WeakKeyDictionary":
        return self._memory.setdefault("calibrations", weakref.WeakKeyDictionary())

    # ---- the last run ----------------------------------------------------------------------------
    @property
    def trace(self) -> Trace | None:
        """The loop's view of its last run (a :class:`~morolab.recording.Trace`, as its
        Recording's ``trace``), or None before any (and after a run on the board: the relay's
        own estimates are then in its ``estimates``)."""
        return self._memory.get("trace")

    def _remember(self, trace: Trace | None) -> None:
        self._memory["trace"] = trace

    def plot(self, joint: int | None = None):
        """Reference, estimate, readout and PWM of the last run; returns a :class:`~morolab.viz.Plot`."""
        if self.trace is None:
            raise InvalidInputError(f"nothing to plot yet: run a move with this {type(self).__name__} on a backend "
                                    "first (a run on the board leaves its estimates in relay.estimates).")
        return self.trace.plot(joint)
