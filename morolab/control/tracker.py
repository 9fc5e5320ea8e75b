"""Closed-loop tracking on the servos' angle readout: a move as smooth as its plan and as
accurate as the servo's own regulator (beyond the paper)."""

from __future__ import annotations

import contextlib
import gc
import math
import weakref
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .._checks import as_float_array, as_positive
from ..errors import InvalidInputError
from ..motor import PAPER, Servo
from ..trajectory import Schedule
from .belief import ROUGHEN_MOVING, MotorBelief

__all__ = ["ClosedLoop", "Trace", "floor_aware_line"]


# ---- references: what the joints should do at each instant ---------------------------------
@dataclass(frozen=True)
class _Reference:
    dt: float
    q: np.ndarray  # (n, J) °
    v: np.ndarray  # (n, J) °/s

    @property
    def duration(self) -> float:
        return (len(self.q) - 1) * self.dt

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        x = min(max(t / self.dt, 0.0), len(self.q) - 1.0)
        i = min(int(x), len(self.q) - 2)
        f = x - i
        return self.q[i] + f * (self.q[i + 1] - self.q[i]), self.v[i] + f * (self.v[i + 1] - self.v[i])

    def monotone_from(self, goal: np.ndarray) -> np.ndarray:
        """Per joint, the time from which the reference only heads for (or rests at) ``goal``."""
        gap = goal - self.q
        toward = self.v * np.where(np.abs(gap) > 1e-6, np.sign(gap), 0.0)
        away = toward < -1e-6
        last = np.array([np.flatnonzero(away[:, j]).max() + 1 if away[:, j].any() else 0 for j in range(away.shape[1])])
        return last * self.dt


def _stretched(trajectory, decel_limit: float, top_speed: float, dt: float = 0.002) -> tuple[_Reference, float]:
    """The trajectory, slowed evenly (factor k >= 1) so that no joint must slow down harder than
    ``decel_limit`` °/s² (a coasting motor cannot shed more) or run faster than ``top_speed``."""
    probe = trajectory.sample(400)
    slowing = probe.a * probe.v < 0
    need = float(np.abs(probe.a)[slowing].max()) if slowing.any() else 0.0
    k = max(1.0, math.sqrt(need / decel_limit), float(np.abs(probe.v).max()) / top_speed)
    n = int(math.ceil(k * trajectory.duration / dt)) + 1
    t = np.linspace(0.0, trajectory.duration, n)
    state = trajectory.at(t)
    return _Reference(k * trajectory.duration / (n - 1), state.q, state.v / k), k


def floor_aware_line(robot, start, goal, floor, *, top=None, margin: float = 1.05, speed_max: float = 90.0,
                     accel: float = 600.0, joint_accel: float = 270.0, joint_decel: float = 160.0, smooth: float = 0.12,
                     dt: float = 0.002):
    """A time law for the straight line from pose ``start`` to pose ``goal`` under a velocity floor.

    Along the line (arc length s, mm) every joint's rate is ``dq/ds`` (°/mm). The TCP speed
    ``ds/dt`` (mm/s) is chosen, point by point, as the largest of ``margin * floor_j / |dq_j/ds|``
    over the joints that move, so each runs at or above its floor ``floor_j`` (°/s) wherever its
    share of the motion allows; capped at ``speed_max`` (mm/s) and at what keeps every joint under
    ``top`` (°/s). Where a joint's share is too small (near its reversal) it runs below its floor
    and the controller pulses it. The speed is smoothed over ``smooth`` seconds and limited to
    ``accel`` mm/s² from rest at both ends, and wherever a joint would need more than
    ``joint_accel`` °/s² to speed up (``joint_decel`` to slow down) to follow it.

    Returns ``(t, s, q, v)``: times (s), arc length (mm), joint angles (°) and velocities (°/s),
    sampled every ``dt`` seconds.

    >>> import morolab as ml
    >>> t, s, q, v = floor_aware_line(ml.robot("rrr-scara"), [161.37, -113.63, 0], [161.37, 10.13, 0], [27.6] * 3)
    >>> round(float(s[-1]), 2), bool(t[-1] < 3.0)
    (123.76, True)
    """
    p0, p1, length = _line_ends(robot, start, goal)
    floor = as_float_array(floor, "floor", unit="°/s").reshape(-1)
    for name, value in (("margin", margin), ("speed_max", speed_max), ("accel", accel), ("smooth", smooth),
                        ("joint_accel", joint_accel), ("joint_decel", joint_decel)):
        as_positive(value, name, unit="")
    m = max(200, int(length / 0.25))
    u = np.linspace(0.0, 1.0, m + 1)
    s = u * length
    q = robot.ik_path(p0 + u[:, None] * (p1 - p0))
    rate = np.gradient(q, s, axis=0)  # °/mm
    moving = np.abs(q[-1] - q[0]) + np.ptp(q, axis=0) > 1.0
    with np.errstate(divide="ignore"):
        need = np.where(moving, margin * floor / np.abs(rate), 0.0)
    sdot = np.minimum(need.max(axis=1), speed_max)
    if top is not None:
        with np.errstate(divide="ignore"):
            cap = np.min(np.asarray(top, dtype=float) / np.maximum(np.abs(rate), 1e-9), axis=1)
        sdot = np.minimum(sdot, cap)
    sdot = _smoothed(sdot, s, smooth)
    _joints_can_follow(sdot, s, rate, accel, joint_accel, joint_decel)
    mean = 0.5 * (sdot[1:] + sdot[:-1])
    t_of_s = np.concatenate([[0.0], np.cumsum((s[1] - s[0]) / np.maximum(mean, 1e-6))])
    t = np.arange(0.0, t_of_s[-1] + dt, dt)
    s_t = np.interp(t, t_of_s, s)
    q_t = np.column_stack([np.interp(s_t, s, q[:, j]) for j in range(q.shape[1])])
    v_t = np.column_stack([np.interp(s_t, s, rate[:, j] * sdot) for j in range(q.shape[1])])
    return t, s_t, q_t, v_t


def _line_ends(robot, start, goal):
    """The line's two poses, checked, and its length (mm)."""
    p0 = as_float_array(start, "start", unit="mm").reshape(-1)
    p1 = as_float_array(goal, "goal", unit="mm").reshape(-1)
    names = len(robot.pose_names)
    if p0.size != names or p1.size != names:
        raise InvalidInputError(f"a {robot.name} pose has {names} coordinates ({', '.join(robot.pose_names)}), got {p0.size} and {p1.size}.")
    metric = np.array([u == "mm" for u in robot.pose_units])
    length = float(np.linalg.norm((p1 - p0)[metric]))
    if length < 1.0:
        raise InvalidInputError(f"the line is {length:.3g} mm long: a floor-aware line needs at least 1 mm.")
    return p0, p1, length


def _smoothed(sdot: np.ndarray, s: np.ndarray, smooth: float) -> np.ndarray:
    """The speed along the path averaged over about ``smooth`` seconds of travel, and 0 at both ends."""
    width = max(1, int(round(smooth * float(np.median(sdot)) / (s[1] - s[0]))))
    kernel = np.ones(width) / width
    padded = np.concatenate([np.full(width, sdot[0]), sdot, np.full(width, sdot[-1])])
    sdot = np.convolve(padded, kernel, mode="same")[width:-width]
    sdot[0] = sdot[-1] = 0.0
    return sdot


def _joints_can_follow(sdot: np.ndarray, s: np.ndarray, rate: np.ndarray, accel: float, joint_accel: float,
                       joint_decel: float) -> None:
    """Lower the speed (in place) until every joint can follow it.

    The TCP's acceleration is limited so that no joint speeds up or slows down harder than
    joint_accel (°/s²; a coasting motor sheds at most ~400 °/s²): a joint's acceleration is
    q'' sdot² + q' s'' (the path's bend and the TCP's own acceleration), so the speed is lowered
    wherever the bend alone asks too much, and again until every joint can follow.
    """
    ds = s[1] - s[0]
    limit = np.minimum(accel, joint_accel / np.maximum(np.abs(rate), 1e-9).max(axis=1))
    bend = np.gradient(rate, s, axis=0)
    for _ in range(40):
        _limit_acceleration(sdot, limit, ds, joint_decel / joint_accel)
        joint = bend * sdot[:, None] ** 2 + rate * np.gradient(0.5 * sdot**2, s)[:, None]
        over = np.abs(joint).max(axis=1) > joint_accel * 1.02
        if not over.any():
            break
        near = np.convolve(over.astype(float), np.ones(9), mode="same") > 0
        sdot[near] *= 0.95


def _limit_acceleration(sdot: np.ndarray, limit: np.ndarray, ds: float, slowing: float = 1.0) -> None:
    """Lower ``sdot`` (in place) so that it rises by at most ``limit`` (mm/s²) and falls by at
    most ``slowing * limit`` along the path (points ``ds`` mm apart)."""
    for i in range(1, len(sdot)):
        sdot[i] = min(sdot[i], math.sqrt(sdot[i - 1] ** 2 + 2 * limit[i] * ds))
    for i in range(len(sdot) - 2, -1, -1):
        sdot[i] = min(sdot[i], math.sqrt(sdot[i + 1] ** 2 + 2 * slowing * limit[i] * ds))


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


def check_backend(backend, joints: int) -> None:
    """A controller's backend: the primitives it uses, and as many joints as the plan."""
    for name in ("reset", "send", "wait", "angles", "now", "recording"):
        if not callable(getattr(backend, name, None)):
            raise InvalidInputError(f"the controller needs a Backend (ml.SimBackend, ml.relay.RelayBackend); {backend!r} has no {name}().")
    if backend.joints != joints:
        raise InvalidInputError(f"the plan drives {joints} joints, the backend has {backend.joints}.")


# ---- what a run leaves behind for plots ---------------------------------------------------------
@dataclass(frozen=True, repr=False)
class Trace:
    """The controller's view of one run, at each readout: time ``t`` (s), the reference clock
    ``t_ref`` (s of the plan), the reference ``q_ref`` (°), the estimate ``q_hat`` (°) and its
    spread (°), the readout (°) and the PWM in force."""

    t: np.ndarray
    t_ref: np.ndarray
    q_ref: np.ndarray
    q_hat: np.ndarray
    spread: np.ndarray
    readout: np.ndarray
    pwm: np.ndarray
    stretch: float
    topups: tuple[int, ...]

    def __repr__(self) -> str:
        return (f"Trace({len(self.t)} readouts over {self.t[-1]:.3g} s, plan slowed x{self.stretch:.2f}, "
                f"top-ups per joint {list(self.topups)})")

    def plot(self, joint: int | None = None):
        """Reference, estimate and readout per joint, and the PWM; returns the Figure."""
        import matplotlib.pyplot as plt

        joints = range(self.q_ref.shape[1]) if joint is None else [joint]
        fig, axes = plt.subplots(2, len(joints), figsize=(min(8.0, 3.5 * len(joints)), 5), squeeze=False, sharex=True)
        for col, j in enumerate(joints):
            ax = axes[0, col]
            ax.plot(self.t, self.q_ref[:, j], label="reference")
            ax.plot(self.t, self.q_hat[:, j], label="estimate")
            ax.step(self.t, self.readout[:, j], where="post", lw=0.8, label="readout")
            ax.set_title(f"joint {j + 1}")
            ax.set_ylabel("q [°]")
            axes[1, col].step(self.t, self.pwm[:, j], where="post")
            axes[1, col].set_ylabel("PWM")
            axes[1, col].set_xlabel("t [s]")
        axes[0, 0].legend(fontsize=8)
        fig.tight_layout()
        return fig


# ---- the controller -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoop:
    """A tracking controller that plays a plan with feedback from the whole-degree angle readout.

    Every ``period`` the readout is taken and a particle filter (:class:`MotorBelief`) turns it
    into a sub-degree angle and speed estimate per joint. The commanded speed of each joint is
    the plan's velocity ``lead`` seconds ahead (feedforward) plus ``kp`` times the position
    error against the plan at that instant; it becomes a PWM through the believed motor curve.
    A speed below the floor, or between two PWM levels, is made by alternating the neighbouring
    levels (a coasting dead-band PWM and the floor, or PWM n and n + 1) every half period, with a
    sigma-delta accumulator. The plan's clock slows when a joint lags behind it, so the joints
    stay together. Near the goal the drive is cut at the half period whose predicted coast
    comes to rest nearest the goal; a joint that stops short by more than ``topup_band`` gets a
    short floor-speed top-up, at most ``max_topups`` times.

    What it assumes about the backend: the readout (``angles()``) is whole degrees and is taken
    every ``period`` seconds (10 ms: three servos' angle frames on the bus); a command acts half
    a period after the readout it was computed from, and a joint's PWM changes at most every
    half period (about 1.5 ms per bus frame); the start is known only to its readout cell. On
    the simulator these hold exactly; over the USB relay the host's pace adds to them.

    Parameters (units, and why these values):

    - ``period`` (s): readout period, 0.01; polling every 20 ms roughly doubles the worst error.
    - ``kp`` (1/s): position-error gain, 8: corrects a 1° error in ~0.12 s without making the
      PWM chatter on the estimate's noise.
    - ``lead`` (s): feedforward look-ahead, 0.03: the driver and rotor lags (8 + 25 ms).
    - ``decel_limit`` (°/s²): plans (and lines) that ask a joint to speed up or slow down harder
      are slowed evenly, 270: a motor coasting on a dead-band PWM sheds at most ~400 °/s² (300
      if its coasting is 25 % weaker), and PWM 0 would brake at 1500 °/s² with a jerk; at 350
      the weakest motors overshoot the end of a line by up to a degree.
    - ``top_speed`` (°/s): nor faster than 240, 80 % of the Smart Servo's 300 °/s (50 rpm), to
      leave room for corrections.
    - ``coast_pwm``: the dead-band PWM used instead of 0 to let a joint coast, 2 (any |PWM| below
      the dead band; 0 brakes).
    - ``cut_band`` (°): a predicted rest this far short of the goal is good enough to cut, 0.03.
    - ``cut_speed``: the drive is cut only below 1.5 x the floor speed (unless the joint would
      overshoot anyway): a coast from 70 °/s runs ~7° and a 10 % error in the believed
      coasting deceleration would miss by most of a degree; from the floor it runs ~1.5°.
    - ``topup_band`` (°) and ``max_topups``: a joint at rest further than 0.08° (0.2 mm at the
      rrr-scara's TCP for joint 1) from its goal gets a top-up; at most 4, so no run can loop.
    - ``lag_band``, ``lag_span`` (°): the plan's clock runs at full rate while every joint is
      within 0.4° of it and slows to a tenth as the worst lag grows by a further 1.5°.
    - ``line_margin``, ``line_speed`` (mm/s), ``line_accel`` (mm/s²), ``line_smooth`` (s): the
      floor-aware line's time law (:func:`floor_aware_line`): 5 % above the floor, at most
      90 mm/s, 600 mm/s² from rest, smoothed over 0.12 s; ``line_decel`` (°/s²): a joint on a
      line slows down at most 160 °/s², so it reaches its floor before the goal and is cut
      near the floor (with 270, a few lines in a hundred overshoot at the end by half a degree).
    - ``particles``: per joint for a run, 300; ``calibration_particles`` for the self-calibration,
      1500; ``calibrate``: before its first move on a backend the controller runs each joint
      through a short PWM pattern (about 2 s, out and back) to learn its motor; without it the
      belief starts from the prior (±25-30 % around the nominal motor).
    - ``servo``: the planner's calibration (v_min and the PWM line of eq 17).

    >>> import morolab as ml
    >>> ctl = ml.ClosedLoop(calibrate=False)
    >>> sim = ml.SimBackend("rrr-scara", seed=0)
    >>> rec = ctl.run(sim, ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara"))
    >>> rec.metrics()["final_tcp_error_mm"] < 1.0
    True
    """

    period: float = 0.010
    kp: float = 8.0
    lead: float = 0.03
    decel_limit: float = 270.0
    top_speed: float = 240.0
    coast_pwm: int = 2
    cut_band: float = 0.03
    cut_speed: float = 1.5
    topup_band: float = 0.08
    max_topups: int = 4
    lag_band: float = 0.4
    lag_span: float = 1.5
    line_margin: float = 1.05
    line_speed: float = 90.0
    line_accel: float = 600.0
    line_smooth: float = 0.12
    line_decel: float = 160.0
    particles: int = 300
    calibration_particles: int = 1500
    calibrate: bool = True
    servo: Servo = PAPER
    seed: int = 0
    _memory: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("servo", "_memory", "calibrate"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidInputError(f"ClosedLoop.{f.name} must be a number, got {value!r}.")
            if f.name != "seed" and value <= 0:
                raise InvalidInputError(f"ClosedLoop.{f.name} must be positive, got {value!r}.")
        if not isinstance(self.servo, Servo):
            raise InvalidInputError(f"servo must be a morolab Servo (ml.PAPER, ml.servo_preset(...)), got {self.servo!r}.")
        if self.coast_pwm >= self.servo.pwm_min * 0.75:
            raise InvalidInputError(f"coast_pwm = {self.coast_pwm} must lie well inside the dead band (|PWM| < {self.servo.pwm_min}).")
        if not 0.002 <= self.period <= 0.1:
            raise InvalidInputError(f"period = {self.period} s: use 0.002 to 0.1 s (the readout period).")
        for name in ("max_topups", "particles", "calibration_particles", "coast_pwm"):
            if int(getattr(self, name)) != getattr(self, name):
                raise InvalidInputError(f"ClosedLoop.{name} must be a whole number, got {getattr(self, name)!r}.")

    def __repr__(self) -> str:
        return (f"ClosedLoop(readout every {self.period * 1000:g} ms, kp {self.kp:g} 1/s, lead {self.lead * 1000:g} ms, "
                f"decel <= {self.decel_limit:g} °/s², top-ups <= {self.max_topups} within {self.topup_band:g}°, "
                f"{'self-calibrating' if self.calibrate else 'no calibration'})")

    # ---- public moves --------------------------------------------------------------------------
    def run(self, backend, trajectory, *, settle: float = 0.3):
        """Play ``trajectory`` (a :class:`~morolab.Trajectory`: PTP, via points or a planned line)
        on ``backend`` in closed loop; returns the :class:`~morolab.Recording`."""
        from ..trajectory import Trajectory

        if not isinstance(trajectory, Trajectory):
            raise InvalidInputError(f"run() plays a Trajectory (from ml.ptp, ml.continuous_ptp, ml.linear), got {type(trajectory).__name__}.")
        check_backend(backend, trajectory.joints)
        ref, k = _stretched(trajectory, self.decel_limit, self.top_speed)
        goal = trajectory.waypoints[-1]
        line = None
        if trajectory.path is not None and trajectory.poses is not None:
            line = np.array([trajectory.poses[0], trajectory.poses[-1]])
        with quiet_collector(backend):
            return self._track(backend, ref, goal, k, line=line, settle=settle, mode="closed loop")

    def linear(self, backend, start, goal, *, settle: float = 0.3):
        """The floor-aware linear move from pose ``start`` to pose ``goal``: the time law of
        :func:`floor_aware_line` for the believed floors, tracked in closed loop."""
        robot = backend.robot
        if robot is None:
            raise InvalidInputError("a linear move needs a backend with a robot (its IK turns the line into joint angles).")
        check_backend(backend, robot.joints)
        p0 = as_float_array(start, "start", unit="mm").reshape(-1)
        q0 = robot.ik_path(p0[None, :])[0]
        belief = self._calibration(backend, q0)
        if belief is not None:
            at_pwm_min = (np.arange(robot.joints), belief.pwm_min())
            floor = np.maximum(belief.ladder(np.ones(robot.joints))[1][at_pwm_min],
                               belief.ladder(-np.ones(robot.joints))[1][at_pwm_min])
        else:
            floor = np.full(robot.joints, self.servo.v_min * 1.3)
        t, s, q, v = floor_aware_line(robot, start, goal, floor, top=np.full(robot.joints, self.top_speed),
                                      margin=self.line_margin, speed_max=self.line_speed, accel=self.line_accel,
                                      joint_accel=self.decel_limit, joint_decel=self.line_decel,
                                      smooth=self.line_smooth)
        ref = _Reference(float(t[1] - t[0]), q, v)
        line = np.array([p0, as_float_array(goal, "goal", unit="mm").reshape(-1)])
        with quiet_collector(backend):
            return self._track(backend, ref, q[-1], 1.0, line=line, settle=settle, mode="closed loop, floor-aware line")

    @property
    def trace(self) -> Trace | None:
        """The controller's view of its last run (see :class:`Trace`), or None before any."""
        return self._memory.get("trace")

    def plot(self, joint: int | None = None):
        """Reference, estimate, readout and PWM of the last run; returns the Figure."""
        if self.trace is None:
            raise InvalidInputError("nothing to plot yet: run a move with this controller first.")
        return self.trace.plot(joint)

    def calibration(self, backend) -> MotorBelief | None:
        """What self-calibration learnt about ``backend``'s motors (None before it ran)."""
        return self._calibrations().get(backend)

    def _calibrations(self) -> "weakref.WeakKeyDictionary":
        return self._memory.setdefault("calibrations", weakref.WeakKeyDictionary())

    # ---- the machinery --------------------------------------------------------------------------

    def _new_belief(self, readout, particles: int) -> MotorBelief:
        s = self.servo
        return MotorBelief.start(readout, v_min=s.v_min, slope=s.forward.slope, intercept=s.forward.intercept,
                                 particles=particles, seed=self.seed)

    def _calibration(self, backend, q0) -> MotorBelief | None:
        return self.learn(backend, q0) if self.calibrate else None

    def learn(self, backend, q0) -> MotorBelief:
        """Self-calibrate on ``backend`` from joint angles ``q0`` (about 3 s of PWM patterns,
        out and back), or return what an earlier run there learnt."""
        known = self._calibrations()
        if backend not in known:
            known[backend] = self._self_calibrate(backend, q0)
        return known[backend]

    def _self_calibrate(self, backend, q0) -> MotorBelief:
        """Run every joint out and back through a PWM pattern, learning its motor on the way:
        live, command by command; on a remote backend (the relay) each part of the pattern is
        played as a schedule by the board's clock and learnt from its stamped telemetry."""
        J = backend.joints
        backend.reset(q0)
        belief = self._new_belief(backend.angles(), self.calibration_particles)
        robot = backend.robot
        if robot is not None:
            middle = robot.limits.mean(axis=1)
            direction = np.where(np.asarray(q0) <= middle, 1.0, -1.0)
        else:
            direction = np.ones(J)
        # out, then back: a staircase through the possible dead bands (which one starts the
        # motor), then what the moves use: runs at the floor and coasts, short floor pulses, and a
        # faster run and its coast. Levels after the staircase count from the dead band learnt.
        staircase = [(6, 0.06), (7, 0.06), (8, 0.06), (9, 0.06), (10, 0.08), (None, 0.25)]
        uses = [(0, 0.12), (None, 0.2)] * 2 + [(0, 0.01), (None, 0.08), (0, 0.02), (None, 0.1)] * 2 + [(8, 0.08), (None, 0.3)]
        belief.roughen = 0.03  # explore the parameters while learning them
        clock = {"start": backend.now(), "tick": 0, "stepped": 0}
        for sign in (1.0, -1.0):
            for part, relative in ((staircase, False), (uses, True)):
                base = belief.pwm_min() if relative else np.zeros(J, dtype=int)
                pattern = [((direction * sign * (self.coast_pwm if level is None else base + level)).astype(int), seconds)
                           for level, seconds in part]
                if getattr(backend, "remote", False):
                    self._learn_from_run(backend, belief, pattern)
                else:
                    self._learn_live(backend, belief, pattern, clock)
        belief.roughen = ROUGHEN_MOVING
        backend.send(np.zeros(J, dtype=int))
        if hasattr(backend, "move_to"):  # a real robot is brought back; the simulator is reset anyway
            backend.move_to(q0)
            backend.wait(0.8)
        return belief

    def _learn_live(self, backend, belief, pattern, clock) -> None:
        """Send each (PWM, seconds) of ``pattern`` and learn from the readout every period, on a
        schedule of half periods; the belief is stepped by the milliseconds that really passed."""
        h = self.period / 2
        for pwm, seconds in pattern:
            backend.send(pwm)
            for _ in range(max(1, int(round(seconds / h)))):
                if clock["tick"] % 2 == 0:
                    belief.update(backend.angles())
                clock["tick"] += 1
                backend.wait(max(0.0, clock["start"] + clock["tick"] * h - backend.now()))
                passed = int(round((backend.now() - clock["start"]) * 1000))
                belief.step(pwm, (passed - clock["stepped"]) / 1000)
                clock["stepped"] = passed

    def _learn_from_run(self, backend, belief, pattern, settle: float = 0.25) -> None:
        """Play ``pattern`` as a schedule (the board times every PWM), then step the belief along
        it and update it with each stamped readout of the recording."""
        J = backend.joints
        edges = np.concatenate([[0.0], np.cumsum([seconds for _, seconds in pattern])])
        rows = np.array([pwm for pwm, _ in pattern], dtype=int)
        zeros = np.zeros((len(rows), J))
        sched = Schedule(t=edges[:-1], sample_t=edges[:-1], planned=zeros, velocity=zeros, pwm=rows,
                         raised=zeros.astype(bool), segment=np.zeros(len(rows), dtype=int), duration=float(edges[-1]),
                         slots=len(rows), sampling="calibration pattern", servos=(self.servo,) * J)
        rec = backend.run(sched, settle=settle)
        changes = [(int(round(t * 1000)), pwm) for t, pwm in sched.commands()]
        stepped, k = 0, 0
        for t, readout in zip(rec.t - backend.schedule_start, rec.readout):
            if t < 0:
                continue  # read before the pattern began: the robot stood still
            ms = int(round(t * 1000))
            while stepped < ms:
                while k + 1 < len(changes) and changes[k + 1][0] <= stepped:
                    k += 1
                until = changes[k + 1][0] if k + 1 < len(changes) else ms
                n = max(1, min(ms, until) - stepped)
                belief.step(changes[k][1], n / 1000)
                stepped += n
            belief.update(readout)

    def _track(self, backend, ref: _Reference, goal, stretch: float, *, line, settle: float, mode: str):
        J = backend.joints
        goal = np.asarray(goal, dtype=float)
        start = ref.q[0]
        calibrated = self._calibration(backend, start)
        backend.reset(start)
        first = backend.angles()
        belief = calibrated.reseed(first, self.particles) if calibrated is not None else self._new_belief(first, self.particles)
        h = self.period / 2
        active = (np.ptp(ref.q, axis=0) > 0.05) | (np.abs(goal - start) > 0.05)
        mono = ref.monotone_from(goal)
        state = ["track" if a else "idle" for a in active]
        topups = [0] * J
        pulse_left = [0] * J
        acc = np.zeros(J)
        current = np.zeros(J, dtype=int)
        queue: dict[int, np.ndarray] = {}
        t_ref = 0.0
        rate = 1.0
        timeout = 3.0 * ref.duration + 4.0
        log: dict[str, list] = {k: [] for k in ("t", "t_ref", "q_ref", "q_hat", "spread", "readout", "pwm")}
        tick = 0
        while True:
            t_tick = tick * h
            backend.wait(max(0.0, t_tick - backend.now()))
            if tick in queue:
                cmd = queue.pop(tick)
                if (cmd != current).any():
                    backend.send(cmd)
                current = cmd
            if tick % 2 == 0:
                readout = backend.angles()
                belief.update(readout)
                x, v = belief.angle(), belief.speed()
                q_now, v_now = ref.at(t_ref)
                log["t"].append(t_tick), log["t_ref"].append(t_ref), log["q_ref"].append(q_now)
                log["q_hat"].append(x), log["spread"].append(belief.spread()), log["readout"].append(readout)
                log["pwm"].append(current.copy())
                if all(s in ("done", "idle") for s in state) and t_ref >= ref.duration:
                    break
                if t_tick > timeout:
                    break
                tracking = np.array([s == "track" for s in state])
                lag = np.where(tracking, np.sign(v_now) * (q_now - x), 0.0)
                rate = float(np.clip(1.0 - (lag.max(initial=0.0) - self.lag_band) / self.lag_span, 0.1, 1.0))
                plans = self._plan(belief, ref, goal, state, topups, pulse_left, acc, current, x, v, t_ref, rate, mono, h)
                queue[tick + 1], queue[tick + 2] = plans
            belief.step(current, h)
            t_ref = min(ref.duration, t_ref + h * rate)
            tick += 1
        backend.send(np.zeros(J, dtype=int))
        backend.wait(settle)
        arr = {k: np.array(val) for k, val in log.items()}
        self._memory["trace"] = Trace(arr["t"], arr["t_ref"], arr["q_ref"], arr["q_hat"], arr["spread"], arr["readout"],
                                      arr["pwm"], stretch, tuple(topups))
        notes = [f"plan slowed x{stretch:.2f} so no joint slows down harder than {self.decel_limit:g} °/s² or runs faster than {self.top_speed:g} °/s"] if stretch > 1.0 else []
        if t_tick > timeout:
            notes.append(f"timed out after {timeout:.3g} s with joints still {state}")
        extra = {"line": line} if line is not None else {}
        return backend.recording(goal=goal, mode=mode, notes=tuple(notes), **extra)

    def _plan(self, belief, ref, goal, state, topups, pulse_left, acc, current, x, v, t_ref, rate, mono, h):
        """The PWM for the next two half periods (starting h and 2h from now), per joint."""
        J = len(state)
        out = [np.zeros(J, dtype=int), np.zeros(J, dtype=int)]
        direction = np.sign(goal - x)
        direction[direction == 0] = 1.0
        speeds, db = self._tracking_levels(belief, ref, state, acc, x, v, t_ref, rate, h, direction, out)
        self._cut(belief, goal, state, current, x, v, t_ref, mono, h, direction, speeds, db, out)
        self._coast_and_pulse(state, pulse_left, (direction * db).astype(int), out)
        if t_ref >= ref.duration:  # the plan's clock has run out: joints coast to rest, then top-ups
            self._top_up(belief, goal, state, topups, pulse_left, current, x, v, h, db, out)
        return out

    def _tracking_levels(self, belief, ref, state, acc, x, v, t_ref, rate, h, direction, out):
        """Tracking joints: the commanded speed per half period (the plan's, ahead by the lead,
        plus the position correction), made by a sigma-delta between neighbouring PWM levels."""
        J = len(state)
        wanted = np.zeros((2, J))
        for slot in range(2):
            ahead = (slot + 1) * h
            q_r, _ = ref.at(t_ref + ahead * rate)
            _, v_r = ref.at(t_ref + (ahead + self.lead) * rate)
            wanted[slot] = v_r * rate + self.kp * (q_r - (x + v * ahead))
        sign = np.where(wanted[0] != 0, np.sign(wanted[0]), direction)
        _, speeds = belief.ladder(sign)
        db = belief.pwm_min()
        for slot in range(2):
            for j in range(J):
                if state[j] == "track":
                    out[slot][j] = self._level(abs(wanted[slot, j]), np.sign(wanted[slot, j]) or direction[j],
                                               speeds[j], db[j], acc, j)
        return speeds, db

    def _cut(self, belief, goal, state, current, x, v, t_ref, mono, h, direction, speeds, db, out) -> None:
        """The cut: a joint near its goal coasts from the half period whose predicted rest is
        nearest the goal."""
        J = len(state)
        near = np.array([
            state[j] == "track" and t_ref >= mono[j]
            and abs(goal[j] - x[j]) < abs(v[j]) * 0.08 + v[j] ** 2 / 500.0 + 0.6 for j in range(J)])  # a generous coast
        if not near.any():
            return
        coast = np.full(J, self.coast_pwm)
        rest_a = belief.rest_if([(current, h)])
        rest_b = belief.rest_if([(current, h), (np.where(near, out[0], coast), h)])
        floor = speeds[np.arange(J), db]
        for j in np.flatnonzero(near):
            d = direction[j]
            short_a, short_b = d * (goal[j] - rest_a[j]), d * (goal[j] - rest_b[j])
            if abs(v[j]) > self.cut_speed * floor[j] and short_b > -self.cut_band:
                continue  # still fast: a long coast is hard to predict; the plan slows it first
            if short_a <= self.cut_band or (short_b <= self.cut_band and abs(short_a) <= abs(short_b)):
                state[j] = "settle"
                out[0][j] = out[1][j] = self.coast_pwm
            elif short_b <= self.cut_band:
                state[j] = "settle"
                out[1][j] = self.coast_pwm

    def _coast_and_pulse(self, state, pulse_left, floor_pwm, out) -> None:
        """Joints that pulse at the floor for their top-up, and joints that coast to rest."""
        for j in range(len(state)):
            if state[j] == "pulse":
                for slot in range(2):
                    out[slot][j] = floor_pwm[j] if pulse_left[j] > 0 else self.coast_pwm
                    pulse_left[j] -= 1
                if pulse_left[j] <= 0:
                    state[j] = "settle"
            elif state[j] in ("settle", "done"):
                out[0][j] = out[1][j] = self.coast_pwm

    def _top_up(self, belief, goal, state, topups, pulse_left, current, x, v, h, db, out) -> None:
        """A joint at rest short of its goal gets the floor pulse whose predicted rest is nearest."""
        J = len(state)
        for j in range(J):
            if state[j] != "settle" or abs(v[j]) > 0.3 or abs(belief.cloud.v[j]).max() > 1.0:
                continue
            error = goal[j] - x[j]
            if abs(error) <= self.topup_band or topups[j] >= self.max_topups:
                state[j] = "done"
                continue
            best_n, best = 0, abs(error)
            sign_j = int(np.sign(error))
            counts = (1, 2, 3, 4, 6, 8)
            pulse = np.where(np.arange(J) == j, sign_j * db, self.coast_pwm).astype(int)
            rests = belief.rests_after([(current, h)], pulse, h, counts)[:, j]
            for n, rest in zip(counts, rests):
                miss = abs(goal[j] - rest)
                if miss < best - 1e-3:
                    best_n, best = n, miss
                if sign_j * (goal[j] - rest) < 0:
                    break
            if best_n == 0:
                state[j] = "done"
                continue
            topups[j] += 1
            state[j] = "pulse"
            pulse_left[j] = best_n
            for slot in range(2):
                out[slot][j] = sign_j * db[j] if pulse_left[j] > 0 else self.coast_pwm
                pulse_left[j] -= 1
            if pulse_left[j] <= 0:
                state[j] = "settle"

    def _level(self, speed: float, sign: float, ladder: np.ndarray, db: int, acc: np.ndarray, j: int) -> int:
        """A PWM for ``speed`` (°/s): the level at or below it, or the next one up, by a
        sigma-delta accumulator so that the mean over time is ``speed``."""
        floor = ladder[db]
        if speed < floor:
            low, high, frac = self.coast_pwm, db, speed / floor
        else:
            k = int(np.searchsorted(ladder, speed, side="right") - 1)
            k = min(max(k, db), len(ladder) - 2)
            span = ladder[k + 1] - ladder[k]
            low, high, frac = k, k + 1, 0.0 if span <= 0 else min(1.0, (speed - ladder[k]) / span)
        acc[j] += frac
        if acc[j] >= 0.5:
            acc[j] -= 1.0
            return int(sign * high)
        return int(sign * low)
