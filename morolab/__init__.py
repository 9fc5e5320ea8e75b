"""morolab: trajectory planning for the morobot miniature robots, as courseware.

The one planner behind every lesson, exercise, the simulator and the Arduino relay. It follows
Holzgethan et al. (DAAAM 2023): cubic and quintic joint profiles, synchronised under the Smart
Servos' minimum velocity, sampled into PWM commands; beyond the paper, a trapezoid, a
jerk-limited S-curve and a spline through via points under the same rules (``ml.profiles``).

>>> import morolab as ml
>>> move = ml.ptp([0, 0, 0], [53, 18, 30])          # joint angles in degrees
>>> sched = ml.schedule(move, slots=10)             # PWM per slot and joint
>>> sched.pwm.shape
(10, 3)

Units: degrees, seconds and millimetres everywhere.
"""

from .errors import (
    CalibrationError,
    FloorWarning,
    InvalidInputError,
    MorolabError,
    MorolabWarning,
    MotorLimitError,
    NoMotionError,
    ProfileLimitError,
    SmallMoveWarning,
    TravelTimeError,
    UnreachableError,
)
from .motor import MOROBOT, PAPER, TABLE_1, PwmLine, Servo, servo_preset
from .readout import ReadoutModel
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
from .profiles import (Profile, Segment, State, cubic_coefficients, evaluate, profile, quintic_coefficients,
                       register_profile)
from .profiles.cubic import cubic
from .profiles.quintic import quintic
from .robots import ROBOTS, Delta2D, Delta3D, Palletiser, Robot, RRPScara, RRRScara, robot
from .trajectory import Schedule, Trajectory
from .move_batch import MoveBatch
from .recording import Event, Recording, Trace, metrics
from .backend import Backend
from .sim import BatchMetrics, ServoDynamics, SimBackend, servo_set, simulate_many
from .urls import default_backend, open_backend, register_backend
from .controller import Controller, OpenLoop
from .stepping import Stepping, linear_stepping
from .comparison import ProfileComparison, compare_profiles
from .control import ClosedLoop, MotorBelief, OnBoardLoop, floor_aware_line
from . import grading, peers, relay, widgets

from .version import __version__

#: The lessons' names loaded when first asked for: ``ml.question`` (a checked question) and
#: ``ml.check_quotes`` (a lesson's check of the numbers its text quotes).
_LESSON_NAMES = ("question", "check_quotes")


def __getattr__(name: str):
    """The lessons' checked questions are loaded when first asked for: a graded exercise notebook
    sees a package without the grading room, and never asks."""
    if name in _LESSON_NAMES:
        from .grading import questions

        return getattr(questions, name)
    raise AttributeError(f"module 'morolab' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LESSON_NAMES])


__all__ = [
    # plan a move: joint or task-space waypoints in, a Trajectory out, a Schedule of PWM from it
    "ptp",
    "continuous_ptp",
    "linear",
    "schedule",
    "ptp_many",
    "PlanOptions",
    "t1_max",
    "via_velocities",
    "line_points",
    "line_poses",
    "LinePath",
    "BOUNDARY_MARGIN",
    "MIN_STEP",
    # the profiles: the paper's polynomials (eq 1-15), and any registered profile by name
    "cubic",
    "quintic",
    "cubic_coefficients",
    "quintic_coefficients",
    "evaluate",
    "Segment",
    "State",
    "profile",
    "Profile",
    "register_profile",
    # the motors: the planner's calibration of a Smart Servo (Table 1, eq 17)
    "Servo",
    "PwmLine",
    "PAPER",
    "MOROBOT",
    "TABLE_1",
    "servo_preset",
    # what a servo's angle readout says: noise, age and outliers
    "ReadoutModel",
    # the robots
    "robot",
    "ROBOTS",
    "Robot",
    "RRRScara",
    "RRPScara",
    "Palletiser",
    "Delta2D",
    "Delta3D",
    # the results
    "Trajectory",
    "Schedule",
    "Recording",
    "Trace",
    "Event",
    "metrics",
    "MoveBatch",
    # play it: a backend (the simulated robot, or the relay by URL) and a controller
    "SimBackend",
    "ServoDynamics",
    "servo_set",
    "open_backend",
    "default_backend",
    "register_backend",
    "Backend",
    "Controller",
    "OpenLoop",
    "Stepping",
    "linear_stepping",
    "ClosedLoop",
    "OnBoardLoop",
    "MotorBelief",
    "floor_aware_line",
    # many moves at once on the simulator, and profiles compared on many motor sets
    "simulate_many",
    "BatchMetrics",
    "compare_profiles",
    "ProfileComparison",
    # errors and warnings
    "MorolabError",
    "InvalidInputError",
    "TravelTimeError",
    "MotorLimitError",
    "ProfileLimitError",
    "NoMotionError",
    "UnreachableError",
    "CalibrationError",
    "MorolabWarning",
    "SmallMoveWarning",
    "FloorWarning",
    # the lessons' checked questions and checked quotes (loaded when first asked for)
    "question",
    "check_quotes",
]
