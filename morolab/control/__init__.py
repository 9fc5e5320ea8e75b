"""Beyond the paper: closed-loop tracking on the servos' angle readout, and a linear move timed
for the velocity floor. Sits above the Backend interface: it uses only a backend's primitives
(reset, send, move_to, wait, angles, now, recording) and the planner's public functions; on a relay
whose firmware tracks on board, :class:`OnBoardLoop` hands the loop to the board (track)."""

from .belief import PRIOR, MotorBelief
from .onboard import MotorModel, BoardProgram
from .onboard_loop import OnBoardLoop
from .panel import PANEL_MOVES, ControlPanel
from .tracker import ClosedLoop, Trace, floor_aware_line

__all__ = ["ClosedLoop", "ControlPanel", "MotorBelief", "MotorModel", "OnBoardLoop", "BoardProgram", "PANEL_MOVES", "PRIOR",
           "Trace", "floor_aware_line"]
