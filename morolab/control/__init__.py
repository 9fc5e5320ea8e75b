"""Beyond the paper: closed-loop tracking on the servos' angle readout, and a linear move timed
for the velocity floor. Sits above the Backend interface and the controller interface
(:class:`~morolab.controller.Controller`): it uses only a backend's primitives (reset, send,
move_to, wait, angles, now, recording) and the planner's public functions; on a relay whose
firmware tracks on board, :class:`OnBoardLoop` hands the loop to the board (track).

One concern per module:

- :mod:`~morolab.control.belief`: the particle filter (:class:`MotorBelief`) over the
  simulator's servo model;
- :mod:`~morolab.control.calibration`: self-calibration, the PWM patterns that teach it;
- :mod:`~morolab.control.reference`: what a loop follows (a plan slowed to what a coasting motor
  can follow, the floor-aware line's time law :func:`floor_aware_line`);
- :mod:`~morolab.control.feedback`: the settings both loops share (:class:`FeedbackLoop`);
- :mod:`~morolab.control.closed_loop`: the host-side loop, :class:`ClosedLoop`;
- :mod:`~morolab.control.onboard`: the relay's on-board tracker, mirrored from the firmware, and
  :mod:`~morolab.control.onboard_loop`: :class:`OnBoardLoop`, which runs it on the board or in
  Python.
"""

from ..recording import Trace
from .belief import PRIOR, MotorBelief
from .closed_loop import ClosedLoop
from .feedback import FeedbackLoop
from .onboard import BoardProgram, MotorModel
from .onboard_loop import OnBoardLoop
from .reference import LineTiming, floor_aware_line

__all__ = ["ClosedLoop", "OnBoardLoop", "FeedbackLoop", "MotorBelief", "PRIOR", "MotorModel", "BoardProgram",
           "LineTiming", "floor_aware_line", "Trace"]
