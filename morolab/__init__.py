"""morolab: trajectory planning for the morobot miniature robots, as courseware.

The one planner behind every lesson, exercise, the simulator and the Arduino relay. It follows
Holzgethan et al. (DAAAM 2023): cubic and quintic joint profiles, synchronised under the Smart
Servos' minimum velocity, sampled into PWM commands.

>>> import morolab as ml
>>> move = ml.ptp([0, 0, 0], [53, 18, 30])          # joint angles in degrees
>>> sched = ml.schedule(move, slots=10)             # PWM per slot and joint
>>> sched.pwm.shape
(10, 3)

Units: degrees, seconds and millimetres everywhere.
"""

from .errors import (
    InvalidInputError,
    MorolabError,
    MorolabWarning,
    MotorLimitError,
    NoMotionError,
    SmallMoveWarning,
    TravelTimeError,
    UnreachableError,
)
from .motor import MOROBOT, PAPER, TABLE_1, PwmLine, Servo, servo_preset
from .planner import (
    BOUNDARY_MARGIN,
    MIN_STEP,
    LinePath,
    PlanOptions,
    line_poses,
    continuous_ptp,
    line_points,
    linear,
    ptp,
    ptp_many,
    schedule,
    t1_max,
    via_velocities,
)
from .profiles import Segment, State, cubic, cubic_coefficients, evaluate, quintic, quintic_coefficients
from .robots import ROBOTS, Delta2D, Delta3D, Palletiser, Robot, RRPScara, RRRScara, robot
from .trajectory import Schedule, Trajectory
from .move_batch import MoveBatch
from .recording import Event, Recording, Trace, metrics
from .backend import Backend
from .sim import BatchMetrics, ServoDynamics, SimBackend, servo_set, simulate_many
from .urls import default_backend, open_backend, register_backend
from .controller import Controller, OpenLoop
from .stepping import Stepping, linear_stepping
from .control import ClosedLoop, MotorBelief, OnBoardLoop, floor_aware_line
from . import grading, relay, widgets

from .version import __version__

def __getattr__(name: str):
    """``ml.question``, the lessons' checked questions, is loaded when first asked for: a graded
    exercise notebook sees a package without the grading room, and never asks."""
    if name == "question":
        from .grading.questions import question

        return question
    raise AttributeError(f"module 'morolab' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), "question"])


__all__ = [
    "BOUNDARY_MARGIN",
    "MIN_STEP",
    "MOROBOT",
    "PAPER",
    "TABLE_1",
    "InvalidInputError",
    "PwmLine",
    "LinePath",
    "PlanOptions",
    "line_poses",
    "Event",
    "open_backend",
    "Controller",
    "OpenLoop",
    "Stepping",
    "ClosedLoop",
    "OnBoardLoop",
    "Trace",
    "MotorBelief",
    "floor_aware_line",
    "register_backend",
    "MorolabError",
    "MorolabWarning",
    "MotorLimitError",
    "NoMotionError",
    "Schedule",
    "Segment",
    "Servo",
    "SmallMoveWarning",
    "State",
    "Trajectory",
    "TravelTimeError",
    "UnreachableError",
    "ROBOTS",
    "Robot",
    "RRRScara",
    "RRPScara",
    "Palletiser",
    "Delta2D",
    "Delta3D",
    "robot",
    "linear",
    "Backend",
    "Recording",
    "SimBackend",
    "ServoDynamics",
    "servo_set",
    "simulate_many",
    "BatchMetrics",
    "linear_stepping",
    "metrics",
    "default_backend",
    "continuous_ptp",
    "cubic",
    "cubic_coefficients",
    "evaluate",
    "line_points",
    "ptp",
    "ptp_many",
    "MoveBatch",
    "quintic",
    "quintic_coefficients",
    "schedule",
    "servo_preset",
    "t1_max",
    "via_velocities",
    "question",
]
