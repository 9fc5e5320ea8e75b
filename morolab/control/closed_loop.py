"""The closed loop on the servos' angle readout, run on the host: a move as smooth as its plan and
as accurate as the servo's own regulator (beyond the paper).

:class:`ClosedLoop` is the controller a student uses; one run is a :class:`_Run`, which keeps each
joint's state in a :class:`JointLoop` and decides the PWMs of the next two half periods at
every readout: tracking (:meth:`_Run.track`), the cut near the goal (:meth:`_Run.cut`), coasting
and top-up pulses (:meth:`_Run.coast_and_pulse`, :meth:`_Run.top_up`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_float_array
from ..errors import InvalidInputError
from ..recording import Recording, Trace
from .belief import MotorBelief
from .calibration import prior_belief
from .feedback import FeedbackLoop, quiet_collector
from .reference import Reference

__all__ = ["ClosedLoop", "JointLoop"]

#: What a joint does in the loop: follows the plan, coasts to rest after the cut, pulses at the
#: floor for a top-up, is done, or never moves in this plan.
STATES = ("track", "settle", "pulse", "done", "idle")
#: Top-up pulse lengths tried, in half periods.
PULSE_COUNTS = (1, 2, 3, 4, 6, 8)


@dataclass
class JointLoop:
    """One joint's state in the closed loop: ``state`` (one of :data:`STATES`), the top-ups it
    had, the half periods of top-up pulse still to send, and the sigma-delta accumulator that
    makes a speed between two PWM levels.

    >>> joint = JointLoop("pulse", pulse_left=3)
    >>> joint.pulse(9, 2), joint.pulse(9, 2), joint
    ([9, 9], [9, 2], JointLoop(state='settle', topups=0, pulse_left=-1, acc=0.0))
    """

    state: str
    topups: int = 0
    pulse_left: int = 0
    acc: float = 0.0

    def level(self, speed: float, sign: float, ladder: np.ndarray, pwm_min: int, coast_pwm: int) -> int:
        """A PWM for ``speed`` (°/s, direction ``sign``) on this joint's ``ladder`` of believed
        speeds: the level at or below it, or the next one up, by the sigma-delta accumulator so
        that the mean over time is ``speed``; below the floor, the floor or the coasting PWM."""
        floor = ladder[pwm_min]
        if speed < floor:
            low, high, frac = coast_pwm, pwm_min, speed / floor
        else:
            k = int(np.searchsorted(ladder, speed, side="right") - 1)
            k = min(max(k, pwm_min), len(ladder) - 2)
            span = ladder[k + 1] - ladder[k]
            low, high, frac = k, k + 1, 0.0 if span <= 0 else min(1.0, (speed - ladder[k]) / span)
        self.acc += frac
        if self.acc >= 0.5:
            self.acc -= 1.0
            return int(sign * high)
        return int(sign * low)

    def pulse(self, pwm: int, coast_pwm: int) -> list[int]:
        """The next two half periods of a top-up pulse at ``pwm`` (coasting once it is over)."""
        out = []
        for _ in range(2):
            out.append(pwm if self.pulse_left > 0 else coast_pwm)
            self.pulse_left -= 1
        if self.pulse_left <= 0:
            self.state = "settle"
        return out


@dataclass(frozen=True)
class _Move:
    """What a run follows: the reference and the goal (°), how much the plan was slowed, the
    line's (start, goal) poses for a linear move (else None), and the recording's mode."""

    ref: Reference
    goal: np.ndarray
    stretch: float
    line: np.ndarray | None
    mode: str


@dataclass(frozen=True)
class _Now:
    """What the loop knows at one readout: the estimate (angle ``x`` °, speed ``v`` °/s per
    joint), the plan's clock ``t_ref`` (s) and its ``rate``, the PWM in force, and each joint's
    direction to its goal (+1 or -1)."""

    x: np.ndarray
    v: np.ndarray
    t_ref: float
    rate: float
    current: np.ndarray
    direction: np.ndarray


class _Run:
    """One closed-loop run: the settings (a :class:`ClosedLoop`), the belief, the reference, the
    goal, each joint's :class:`JointLoop`, and the log the Trace is made of."""

    def __init__(self, loop: "ClosedLoop", belief: MotorBelief, ref: Reference, goal: np.ndarray):
        self.loop, self.belief, self.ref, self.goal = loop, belief, ref, goal
        self.h = loop.period / 2
        start = ref.q[0]
        active = (np.ptp(ref.q, axis=0) > 0.05) | (np.abs(goal - start) > 0.05)
        self.mono = ref.monotone_from(goal)
        self.joints = [JointLoop("track" if a else "idle") for a in active]
        self.log: dict[str, list] = {k: [] for k in ("t", "t_ref", "q_ref", "q_hat", "spread", "readout", "pwm")}

    def finished(self) -> bool:
        return all(j.state in ("done", "idle") for j in self.joints)

    def play(self, backend, timeout: float) -> list[str]:
        """Run the loop on ``backend`` until every joint is done (or ``timeout`` s); the notes."""
        h, ref, belief = self.h, self.ref, self.belief
        J = len(self.joints)
        current = np.zeros(J, dtype=int)
        queue: dict[int, np.ndarray] = {}
        t_ref, rate, tick = 0.0, 1.0, 0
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
                self._log(t=t_tick, t_ref=t_ref, q_ref=q_now, q_hat=x, spread=belief.spread(), readout=readout,
                          pwm=current.copy())
                if self.finished() and t_ref >= ref.duration:
                    return []
                if t_tick > timeout:
                    return [f"timed out after {timeout:.3g} s with joints still {[j.state for j in self.joints]}"]
                tracking = np.array([j.state == "track" for j in self.joints])
                lag = np.where(tracking, np.sign(v_now) * (q_now - x), 0.0)
                rate = float(np.clip(1.0 - (lag.max(initial=0.0) - self.loop.lag_band) / self.loop.lag_span, 0.1, 1.0))
                direction = np.sign(self.goal - x)
                direction[direction == 0] = 1.0
                queue[tick + 1], queue[tick + 2] = self.decide(_Now(x, v, t_ref, rate, current, direction))
            belief.step(current, h)
            t_ref = min(ref.duration, t_ref + h * rate)
            tick += 1

    def _log(self, **values) -> None:
        """One readout's line of the Trace."""
        for key, value in values.items():
            self.log[key].append(value)

    def trace(self, stretch: float) -> Trace:
        arr = {k: np.array(v) for k, v in self.log.items()}
        return Trace(**arr, stretch=stretch, topups=tuple(j.topups for j in self.joints))

    # ---- one decision: the PWM for the next two half periods (h and 2h from now), per joint ----
    def decide(self, now: _Now) -> list[np.ndarray]:
        J = len(self.joints)
        out = [np.zeros(J, dtype=int), np.zeros(J, dtype=int)]
        speeds, db = self.track(now, out)
        self.cut(now, speeds, db, out)
        self.coast_and_pulse((now.direction * db).astype(int), out)
        if now.t_ref >= self.ref.duration:  # the plan's clock has run out: joints coast to rest, then top-ups
            self.top_up(now, db, out)
        return out

    def track(self, now: _Now, out) -> tuple[np.ndarray, np.ndarray]:
        """Tracking joints: the commanded speed per half period (the plan's, ahead by the lead,
        plus the position correction), made by a sigma-delta between neighbouring PWM levels;
        the believed speed ladders and dead bands."""
        loop, ref, h = self.loop, self.ref, self.h
        wanted = np.zeros((2, len(self.joints)))
        for slot in range(2):
            ahead = (slot + 1) * h
            q_r, _ = ref.at(now.t_ref + ahead * now.rate)
            _, v_r = ref.at(now.t_ref + (ahead + loop.lead) * now.rate)
            wanted[slot] = v_r * now.rate + loop.kp * (q_r - (now.x + now.v * ahead))
        sign = np.where(wanted[0] != 0, np.sign(wanted[0]), now.direction)
        _, speeds = self.belief.ladder(sign)
        db = self.belief.pwm_min()
        for j, joint in enumerate(self.joints):
            if joint.state == "track":
                for slot in range(2):
                    w = wanted[slot, j]
                    out[slot][j] = joint.level(abs(w), np.sign(w) or now.direction[j], speeds[j], db[j], loop.coast_pwm)
        return speeds, db

    def cut(self, now: _Now, speeds: np.ndarray, db: np.ndarray, out) -> None:
        """The cut: a joint near its goal coasts from the half period whose predicted rest is
        nearest the goal."""
        loop, goal, x, v = self.loop, self.goal, now.x, now.v
        near = np.array([
            joint.state == "track" and now.t_ref >= self.mono[j]
            and abs(goal[j] - x[j]) < abs(v[j]) * 0.08 + v[j] ** 2 / 500.0 + 0.6  # a generous coast
            for j, joint in enumerate(self.joints)])
        if not near.any():
            return
        coast = np.full(len(self.joints), loop.coast_pwm)
        rest_a = self.belief.rest_if([(now.current, self.h)])
        rest_b = self.belief.rest_if([(now.current, self.h), (np.where(near, out[0], coast), self.h)])
        floor = speeds[np.arange(len(self.joints)), db]
        for j in np.flatnonzero(near):
            d = now.direction[j]
            short_a, short_b = d * (goal[j] - rest_a[j]), d * (goal[j] - rest_b[j])
            if abs(v[j]) > loop.cut_speed * floor[j] and short_b > -loop.cut_band:
                continue  # still fast: a long coast is hard to predict; the plan slows it first
            if short_a <= loop.cut_band or (short_b <= loop.cut_band and abs(short_a) <= abs(short_b)):
                self.joints[j].state = "settle"
                out[0][j] = out[1][j] = loop.coast_pwm
            elif short_b <= loop.cut_band:
                self.joints[j].state = "settle"
                out[1][j] = loop.coast_pwm

    def coast_and_pulse(self, floor_pwm: np.ndarray, out) -> None:
        """Joints that pulse at the floor for their top-up, and joints that coast to rest."""
        coast_pwm = self.loop.coast_pwm
        for j, joint in enumerate(self.joints):
            if joint.state == "pulse":
                out[0][j], out[1][j] = joint.pulse(floor_pwm[j], coast_pwm)
            elif joint.state in ("settle", "done"):
                out[0][j] = out[1][j] = coast_pwm

    def top_up(self, now: _Now, db: np.ndarray, out) -> None:
        """A joint at rest short of its goal gets the floor pulse whose predicted rest is nearest."""
        loop, goal, belief = self.loop, self.goal, self.belief
        fastest = belief.fastest()
        for j, joint in enumerate(self.joints):
            if joint.state != "settle" or abs(now.v[j]) > 0.3 or fastest[j] > 1.0:
                continue
            error = goal[j] - now.x[j]
            if abs(error) <= loop.topup_band or joint.topups >= loop.max_topups:
                joint.state = "done"
                continue
            sign_j = int(np.sign(error))
            pulse = np.where(np.arange(len(self.joints)) == j, sign_j * db, loop.coast_pwm).astype(int)
            rests = belief.rests_after([(now.current, self.h)], pulse, self.h, PULSE_COUNTS)[:, j]
            best_n, best = 0, abs(error)
            for n, rest in zip(PULSE_COUNTS, rests):
                miss = abs(goal[j] - rest)
                if miss < best - 1e-3:
                    best_n, best = n, miss
                if sign_j * (goal[j] - rest) < 0:
                    break
            if best_n == 0:
                joint.state = "done"
                continue
            joint.topups += 1
            joint.state, joint.pulse_left = "pulse", best_n
            out[0][j], out[1][j] = joint.pulse(sign_j * db[j], loop.coast_pwm)


@dataclass(frozen=True, kw_only=True)
class ClosedLoop(FeedbackLoop):
    """A controller that plays a plan with feedback from the whole-degree angle readout.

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

    Parameters (units, and why these values), with those it shares with :class:`OnBoardLoop`
    (``decel_limit``, ``top_speed``, the ``line_*`` time law, ``calibrate``, ``servo``) as
    :class:`~morolab.control.feedback.FeedbackLoop` lists them:

    - ``period`` (s): readout period, 0.01; polling every 20 ms roughly doubles the worst error.
    - ``kp`` (1/s): position-error gain, 8: corrects a 1° error in ~0.12 s without making the
      PWM chatter on the estimate's noise.
    - ``lead`` (s): feedforward look-ahead, 0.03: the driver and rotor lags (8 + 25 ms).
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
    - ``particles``: per joint for a run, 300.

    >>> import morolab as ml
    >>> ctl = ml.ClosedLoop()                      # self-calibrates on its first run on a backend
    >>> sim = ml.SimBackend("rrr-scara", seed=0)
    >>> rec = ctl.run(sim, ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara"))
    >>> rec.metrics()["final_tcp_error_mm"] < 1.0, rec.trace is ctl.trace
    (True, True)
    """

    period: float = 0.010
    kp: float = 8.0
    lead: float = 0.03
    coast_pwm: int = 2
    cut_band: float = 0.03
    cut_speed: float = 1.5
    topup_band: float = 0.08
    max_topups: int = 4
    lag_band: float = 0.4
    lag_span: float = 1.5
    particles: int = 300

    POSITIVE = FeedbackLoop.POSITIVE + ("period", "kp", "lead", "coast_pwm", "cut_band", "cut_speed", "topup_band",
                                        "max_topups", "lag_band", "lag_span", "particles")
    WHOLE = FeedbackLoop.WHOLE + ("max_topups", "particles", "coast_pwm")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.coast_pwm >= self.servo.pwm_min * 0.75:
            raise InvalidInputError(f"coast_pwm = {self.coast_pwm} must lie well inside the dead band "
                                    f"(|PWM| < {self.servo.pwm_min}).")
        if not 0.002 <= self.period <= 0.1:
            raise InvalidInputError(f"period = {self.period} s: use 0.002 to 0.1 s (the readout period).")

    def __repr__(self) -> str:
        return (f"ClosedLoop(readout every {self.period * 1000:g} ms, kp {self.kp:g} 1/s, "
                f"lead {self.lead * 1000:g} ms, "
                f"decel <= {self.decel_limit:g} °/s², top-ups <= {self.max_topups} within {self.topup_band:g}°, "
                f"{'self-calibrating' if self.calibrate else 'no calibration'})")

    # ---- public moves --------------------------------------------------------------------------
    def run(self, backend, trajectory, *, settle: float = 0.3) -> Recording:
        """Play ``trajectory`` (a :class:`~morolab.Trajectory`: PTP, via points or a planned line)
        on ``backend`` in closed loop; returns the :class:`~morolab.Recording` (with its ``trace``)."""
        trajectory = self.check_trajectory(trajectory)
        self.check_backend(backend, trajectory.joints)
        ref, k = self.reference(trajectory)
        move = _Move(ref, np.asarray(trajectory.waypoints[-1], dtype=float), k, self.line_of(trajectory), "closed loop")
        with quiet_collector(backend):
            return self._track(backend, move, settle)

    def linear(self, backend, start, goal, *, settle: float = 0.3) -> Recording:
        """The floor-aware linear move from pose ``start`` to pose ``goal``: the time law of
        :func:`floor_aware_line` for the believed floors, tracked in closed loop."""
        robot = self.robot_of(backend)
        self.check_backend(backend, robot.joints)
        p0 = as_float_array(start, "start", unit="mm").reshape(-1)
        belief = self.learn(backend, robot.ik_path(p0[None, :])[0]) if self.calibrate else None
        if belief is not None:
            at_pwm_min = (np.arange(robot.joints), belief.pwm_min())
            floor = np.maximum(belief.ladder(np.ones(robot.joints))[1][at_pwm_min],
                               belief.ladder(-np.ones(robot.joints))[1][at_pwm_min])
        else:
            floor = np.full(robot.joints, self.servo.v_min * 1.3)
        ref = self.line_reference(robot, start, goal, floor)
        line = np.array([p0, as_float_array(goal, "goal", unit="mm").reshape(-1)])
        move = _Move(ref, ref.q[-1], 1.0, line, "closed loop, floor-aware line")
        with quiet_collector(backend):
            return self._track(backend, move, settle)

    # ---- the machinery --------------------------------------------------------------------------
    def _track(self, backend, move: _Move, settle: float) -> Recording:
        """Play ``move`` from the start of its reference: self-calibrate first (once per
        backend), start the belief at the first readout, run the loop, and record."""
        start = move.ref.q[0]
        calibrated = self.learn(backend, start) if self.calibrate else None
        backend.reset(start)
        first = backend.angles()
        belief = (calibrated.reseed(first, self.particles) if calibrated is not None
                  else prior_belief(self.servo, first, self.particles, self.seed, getattr(backend, "readout_model", None)))
        run = _Run(self, belief, move.ref, move.goal)
        timeout = 3.0 * move.ref.duration + 4.0
        notes = run.play(backend, timeout)
        backend.send(np.zeros(backend.joints, dtype=int))
        backend.wait(settle)
        trace = run.trace(move.stretch)
        self._remember(trace)
        if move.stretch > 1.0:
            notes.insert(0, f"plan slowed x{move.stretch:.2f} so no joint slows down harder than "
                            f"{self.decel_limit:g} °/s² or runs faster than {self.top_speed:g} °/s")
        extra = {"line": move.line} if move.line is not None else {}
        return backend.recording(goal=move.goal, mode=move.mode, notes=tuple(notes), trace=trace, **extra)
