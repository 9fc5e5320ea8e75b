"""Beyond the paper: closed-loop tracking on the servos' angle readout, and a linear move timed
for the velocity floor. Sits above the Backend interface: it uses only a backend's primitives
(reset, send, move_to, wait, angles, now, recording) and the planner's public functions."""

from .belief import PRIOR, MotorBelief
from .panel import PANEL_MOVES, ControlPanel
from .tracker import ClosedLoop, Trace, floor_aware_line

__all__ = ["ClosedLoop", "ControlPanel", "MotorBelief", "PANEL_MOVES", "PRIOR", "Trace", "floor_aware_line"]
