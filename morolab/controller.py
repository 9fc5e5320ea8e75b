"""The controller interface: one shape for playing a move on a robot, whatever closes the loop.

A controller plays a planned Trajectory (:meth:`Controller.run`) or the straight line between two
poses (:meth:`Controller.linear`) on a Backend and hands back the Recording. Four meet it:

- :class:`OpenLoop`: the paper's way, the plan's PWM schedule played by the backend's clock;
- :class:`~morolab.stepping.Stepping`: the paper's min-velocity stepping (section 4.3.3);
- :class:`~morolab.ClosedLoop`: tracking on the angle readout, on the host (beyond the paper);
- :class:`~morolab.OnBoardLoop`: the same idea with the loop closed on the relay board.

The closed loops' recordings carry their own view of the run (``recording.trace``, a
:class:`~morolab.recording.Trace`); the open-loop ones have None.

>>> import morolab as ml
>>> sim = ml.SimBackend("rrr-scara", seed=0)
>>> move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara")
>>> for controller in (ml.OpenLoop(), ml.Stepping(), ml.ClosedLoop(calibrate=False), ml.OnBoardLoop(calibrate=False)):
...     rec = controller.run(sim, move)
...     print(f"{rec.mode:21}  final {rec.metrics()['final_tcp_error_mm']:.2f} mm  trace: {rec.trace is not None}")
schedule               final 3.78 mm  trace: False
min-velocity stepping  final 0.26 mm  trace: False
closed loop            final 0.11 mm  trace: True
on-board closed loop   final 0.09 mm  trace: True
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from ._checks import as_choice, as_count, as_positive, as_scalar
from .errors import InvalidInputError
from .planner import SAMPLINGS, PlanOptions, linear as plan_line, schedule
from .recording import Recording
from .trajectory import Trajectory

__all__ = ["Controller", "OpenLoop"]

#: The Backend primitives a controller closing the loop command by command uses.
PRIMITIVES = ("reset", "send", "wait", "angles", "now", "recording")


class Controller(ABC):
    """What plays moves on a robot: ``run(backend, trajectory, **options)`` plays a planned
    :class:`~morolab.Trajectory` (ml.ptp, ml.continuous_ptp, ml.linear), ``linear(backend, start,
    goal, **options)`` moves the TCP along the straight line between two poses in the
    controller's own way; both return the :class:`~morolab.Recording`. A subclass implements
    both (the class cannot be made otherwise); the checks below give every controller the same
    errors."""

    @abstractmethod
    def run(self, backend, trajectory, **options) -> Recording:
        """Play ``trajectory`` on ``backend``; the Recording."""

    @abstractmethod
    def linear(self, backend, start, goal, **options) -> Recording:
        """Move the TCP from pose ``start`` to pose ``goal`` along the straight line; the Recording."""

    @staticmethod
    def check_trajectory(trajectory) -> Trajectory:
        """``trajectory``, refused unless it is a Trajectory."""
        if not isinstance(trajectory, Trajectory):
            raise InvalidInputError(f"run() plays a Trajectory (from ml.ptp, ml.continuous_ptp, ml.linear), got "
                                    f"{type(trajectory).__name__}; a Schedule plays with backend.run(schedule).")
        return trajectory

    @staticmethod
    def check_backend(backend, joints: int, needs=PRIMITIVES) -> None:
        """A controller's backend: the methods it uses (``needs``), and as many joints as the plan."""
        for name in needs:
            if not callable(getattr(backend, name, None)):
                raise InvalidInputError(f"the controller needs a Backend (ml.SimBackend, ml.relay.RelayBackend); "
                                        f"{backend!r} has no {name}().")
        if backend.joints != joints:
            raise InvalidInputError(f"the plan drives {joints} joints, the backend has {backend.joints}.")

    @staticmethod
    def robot_of(backend, what: str = "a linear move"):
        """The backend's robot, which a line needs (its IK turns poses into joint angles)."""
        robot = getattr(backend, "robot", None)
        if robot is None:
            raise InvalidInputError(f"{what} needs a backend with a robot (its IK turns the line into joint angles): "
                                    f"give ml.SimBackend a robot, e.g. ml.SimBackend('rrr-scara').")
        return robot

    @staticmethod
    def line_of(trajectory: Trajectory) -> np.ndarray | None:
        """A planned line's (start pose, goal pose), or None for a joint-space move."""
        if trajectory.path is None or trajectory.poses is None:
            return None
        return np.array([trajectory.poses[0], trajectory.poses[-1]], dtype=float)


@dataclass(frozen=True)
class OpenLoop(Controller):
    """The paper's way to play a move: the plan sampled into ``slots`` PWM commands per segment
    (its k, with the velocity floor and eq 17: :func:`~morolab.schedule`) and played by the
    backend's clock, without looking at the angles (:meth:`Backend.run <morolab.Backend.run>`).

    ``sampling`` and ``servo`` go to :func:`~morolab.schedule` (``servo`` overrides the
    calibration the plan was made with); ``settle`` (s) is recorded after the last command,
    ``final_stop=False`` leaves out the closing PWM 0 as the published library did.
    :meth:`linear` plans the paper's synchronised line (Fig. 10) every ``resolution`` mm with
    ``options`` (a :class:`~morolab.PlanOptions`) and plays it.

    >>> import morolab as ml
    >>> sim = ml.SimBackend("rrr-scara", seed=0)
    >>> rec = ml.OpenLoop(slots=10).linear(sim, [161.37, -113.63, 0], [161.37, 10.13, 0])
    >>> rec.mode, round(rec.metrics()["max_line_deviation_mm"], 1), rec.trace
    ('schedule', 13.1, None)
    """

    slots: int = 10
    sampling: str = "midpoint"
    servo: object = None
    resolution: float = 5.0
    options: PlanOptions | None = None
    settle: float = 0.5
    final_stop: bool = True

    def __post_init__(self) -> None:
        as_count(self.slots, "OpenLoop.slots")
        as_choice(self.sampling, "OpenLoop.sampling", SAMPLINGS)
        as_positive(self.resolution, "OpenLoop.resolution", unit="mm")
        if as_scalar(self.settle, "OpenLoop.settle", unit="s") < 0:
            raise InvalidInputError(f"OpenLoop.settle must be 0 s or more, got {self.settle!r}.")
        if self.options is not None and not isinstance(self.options, PlanOptions):
            raise InvalidInputError(f"OpenLoop.options must be a PlanOptions (ml.PlanOptions(...)), "
                                    f"got {self.options!r}.")

    def __repr__(self) -> str:
        return f"OpenLoop({self.slots} slots per segment at the {self.sampling}s, {self.resolution:g} mm line points)"

    def run(self, backend, trajectory) -> Recording:
        """Schedule ``trajectory`` and play it with ``backend.run``; a planned line's recording
        knows its line."""
        trajectory = self.check_trajectory(trajectory)
        self.check_backend(backend, trajectory.joints, needs=("run",))
        sched = schedule(trajectory, self.slots, sampling=self.sampling, servo=self.servo)
        rec = backend.run(sched, settle=self.settle, final_stop=self.final_stop)
        line = self.line_of(trajectory)
        return rec if line is None else replace(rec, line=line)

    def linear(self, backend, start, goal) -> Recording:
        """The paper's synchronised line from pose ``start`` to pose ``goal`` (ml.linear), played."""
        robot = self.robot_of(backend)
        return self.run(backend, plan_line(start, goal, robot=robot, resolution=self.resolution, options=self.options))
