"""The on-board controller as a student uses it: :class:`OnBoardLoop` plans what the relay gets
(motor models and segment coefficients) and runs it, on the Mega through a relay whose firmware
tracks on board, or step for step in Python against any other Backend."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_float_array
from ..errors import InvalidInputError
from ..profiles import cubic_coefficients
from ..recording import Recording, Trace
from . import onboard as ob
from .feedback import FeedbackLoop, quiet_collector
from .reference import Reference

__all__ = ["OnBoardLoop", "HostTracker"]

#: In the mirror: the readout is taken this long after each tick (the firmware's three angle
#: reads take about 5 ms; the middle one is read about 2-3 ms in); the PWMs decided from it go
#: out onboard.COMMAND_DELAY_MS later.
READ_DELAY_MS = 2
#: Knots of a line's segments, s apart (a cubic between knots follows the floor-aware time law
#: within a few thousandths of a degree).
LINE_KNOTS_S = 0.1


@dataclass(frozen=True, kw_only=True)
class OnBoardLoop(FeedbackLoop):
    """Closed-loop tracking with the loop closed on the relay board (beyond the paper).

    ``run(backend, trajectory)`` and ``linear(backend, start, goal)`` as :class:`ClosedLoop`.
    On a :class:`~morolab.relay.RelayBackend` the relay gets each joint's motor model and the
    plan's segments, and tracks on board every 10 ms from its own servo-bus readings (USB
    latency and the host's pace do not reach the loop); on any other backend the same
    algorithm (:mod:`morolab.control.onboard`) runs in Python, step for step.

    With ``where="host"`` the Python version runs on a relay too (through its USB link, at the
    host's pace): the two implementations on the same robot.

    With ``calibrate`` the motors are first learnt by the same self-calibration as
    :class:`ClosedLoop`'s (about 3 s, once per backend) and the relay tracks with that model;
    without it, with the nominal model of ``servo``. The plan is slowed and a line timed as
    ClosedLoop does it, with the settings the two share
    (:class:`~morolab.control.feedback.FeedbackLoop`: ``decel_limit``, ``top_speed``, the
    ``line_*`` time law). The gains and bands are the firmware's (``relay_config.h``, listed in
    :data:`onboard.TRACK_CONSTANTS`).

    >>> import morolab as ml
    >>> sim = ml.SimBackend("rrr-scara", seed=0)
    >>> rec = ml.OnBoardLoop(calibrate=False).run(sim, ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara"))
    >>> rec.metrics()["final_tcp_error_mm"] < 1.0, rec.trace is not None
    (True, True)
    """

    where: str = "board"
    #: The relay tracks with the calibrated model as it is (the host-side loop goes on learning
    #: during its moves), so its calibration needs a sharper belief. benchmarks/bench_calibration.py
    #: (24 calibrations, each its own seed and start timing, on perturbed motors): with 1500
    #: guesses per joint the worst speed error was 22 % and the mirror's PTP final error 0.33 mm
    #: at the 90th percentile; with 5000, 12 % and 0.25 mm, for 1.8 s of the host's CPU, not 1.0.
    calibration_particles: int = 5000

    #: The readout period (s) and the coasting PWM: the firmware's (self-calibration uses them).
    period = ob.PERIOD_MS / 1000
    coast_pwm = ob.COAST_PWM

    def __post_init__(self) -> None:
        if self.where not in ("board", "host"):
            raise InvalidInputError(f"OnBoardLoop.where must be 'board' (on the relay, when it is one) or 'host' "
                                    f"(in Python), got {self.where!r}.")
        super().__post_init__()

    def __repr__(self) -> str:
        return (f"OnBoardLoop(readout every {ob.PERIOD_MS} ms on board, kp {ob.KP:g} 1/s, lead {ob.LEAD_MS} ms, "
                f"{'self-calibrating' if self.calibrate else 'nominal motor model'})")

    # ---- public moves ---------------------------------------------------------------------------
    def run(self, backend, trajectory, *, settle: float = 0.3, models=None) -> Recording:
        """Track ``trajectory`` (from ml.ptp, ml.continuous_ptp, ml.linear); the Recording.
        ``models``: one :class:`MotorModel` per joint (default: learnt or nominal, see
        :meth:`models`)."""
        trajectory = self.check_trajectory(trajectory)
        self.check_backend(backend, trajectory.joints)
        models = self._models(backend, trajectory.waypoints[0], models)
        program = self.program(trajectory, models)
        return self._play(backend, program, line=self.line_of(trajectory), settle=settle, mode="on-board closed loop")

    def linear(self, backend, start, goal, *, settle: float = 0.3, models=None) -> Recording:
        """The floor-aware straight line from pose ``start`` to pose ``goal``, tracked on board
        (``models`` as for :meth:`run`)."""
        robot = self.robot_of(backend)
        self.check_backend(backend, robot.joints)
        p0 = as_float_array(start, "start", unit="mm").reshape(-1)
        models = self._models(backend, robot.ik_path(p0[None, :])[0], models)
        program = self.line_program(robot, start, goal, models)
        line = np.array([p0, as_float_array(goal, "goal", unit="mm").reshape(-1)])
        return self._play(backend, program, line=line, settle=settle, mode="on-board closed loop, floor-aware line")

    # ---- what the relay gets ---------------------------------------------------------------------
    def models(self, backend, q0) -> tuple[ob.MotorModel, ...]:
        """Each joint's motor model: self-calibrated on ``backend`` (from ``q0``), or nominal."""
        if not self.calibrate:
            return tuple(ob.MotorModel.nominal(self.servo) for _ in range(backend.joints))
        return tuple(ob.MotorModel.from_belief(self.learn(backend, q0)))

    def _models(self, backend, q0, given) -> tuple[ob.MotorModel, ...]:
        if given is None:
            return self.models(backend, q0)
        given = tuple(given)
        if len(given) != backend.joints or not all(isinstance(m, ob.MotorModel) for m in given):
            raise InvalidInputError(f"models needs one MotorModel per joint ({backend.joints}), got {given!r}.")
        return given

    def program(self, trajectory, models) -> ob.BoardProgram:
        """The segments of ``trajectory``, slowed as needed, as the relay takes them: a segment
        of a piecewise profile (a trapezoid, an S-curve) goes as several, cut where any joint's
        piece begins."""
        ref, k = self.reference(trajectory)
        rows = [row for seg in trajectory.segments for row in _piece_rows(seg, k)]
        return _program(rows, models, ref, trajectory.waypoints[-1])

    def line_program(self, robot, start, goal, models) -> ob.BoardProgram:
        """The floor-aware line (the time law of :func:`floor_aware_line` for the models' floors)
        as cubic segments between knots LINE_KNOTS_S apart."""
        floor = np.array([max(m.v_min, abs(m.steady(-m.pwm_min))) for m in models])
        ref = self.line_reference(robot, start, goal, floor)
        q, v, t = ref.q, ref.v, ref.times
        step = max(1, int(round(LINE_KNOTS_S / ref.dt)))
        knots = np.unique(np.concatenate([np.arange(0, len(t), step), [len(t) - 1]]))
        rows = []
        for a, b in zip(knots[:-1], knots[1:]):
            T = float(t[b] - t[a])
            rows.append((cubic_coefficients(q[a], q[b], v[a], v[b], T), T, T))
        return _program(rows, models, ref, q[-1])

    # ---- playing ---------------------------------------------------------------------------------
    def _play(self, backend, program: ob.BoardProgram, *, line, settle: float, mode: str) -> Recording:
        track = getattr(backend, "track", None) if self.where == "board" else None
        start = program.at(0.0)[0]
        if callable(track):  # the relay's firmware tracks on board
            self._remember(None)
            return track(program, start=start, settle=settle, mode=mode, line=line)
        backend.reset(start)
        tracker = HostTracker(program, backend)
        notes = tracker.run()
        trace = tracker.trace()
        self._remember(trace)
        backend.send(np.zeros(program.joints, dtype=int))
        backend.wait(settle)
        extra = {"line": line} if line is not None else {}
        return backend.recording(goal=program.goal, mode=mode, notes=tuple(notes), trace=trace, **extra)


def _piece_rows(seg, k: float) -> list[tuple[np.ndarray, float, float]]:
    """One segment as rows of (every joint's coefficients in seconds, their time s, the time
    they are played in s, ``k`` times longer): one row per interval between the joints' breaks,
    which fall on whole milliseconds of the played time (breaks within one merge)."""
    breaks = np.unique(seg.pieces.breaks)
    ms, first = np.unique(np.rint(breaks * k * 1000.0), return_index=True)
    times = breaks[first]
    times[-1] = seg.t1  # the end is the segment's own, even where a break rounds onto its millisecond
    c = seg.pieces.between(times)
    return [(c[i], float(times[i + 1] - times[i]), (ms[i + 1] - ms[i]) / 1000.0) for i in range(len(times) - 1)]


def _program(rows, models, ref: Reference, goal) -> ob.BoardProgram:
    """Segments (coefficients in seconds, their travel time t1 s, the duration s they are
    played in) as whole-millidegree normalised coefficients, each segment starting where the
    last one ends and ending on its own end."""
    durations, coefficients = [], []
    end = None
    for c, T, played in rows:
        ms = max(1, int(round(played * 1000)))
        b = ob.normalised(c, T)
        top = np.where(b.any(axis=0))[0].max(initial=1)
        target = np.rint(_end_of(c, T) * 1000.0)
        if end is not None:
            b[:, 0] = end
        b[:, top] += target - b.sum(axis=1)  # the end lands exactly on the segment's end
        durations.append(ms)
        coefficients.append(b)
        end = target
    mono = ref.monotone_from(np.asarray(goal, dtype=float))
    scale = sum(durations) / 1000.0 / max(ref.duration, 1e-9)
    mono_ms = tuple(int(round(m * scale * 1000)) for m in mono)
    return ob.BoardProgram(tuple(models), tuple(durations), np.array(coefficients), mono_ms)


def _end_of(c: np.ndarray, T: float) -> np.ndarray:
    return (c * (T ** np.arange(c.shape[-1]))).sum(axis=-1)


class HostTracker:
    """The firmware's tracker (:class:`onboard.TrackCore`) run in Python against a Backend:
    the readout at each tick + READ_DELAY_MS, the PWMs out onboard.COMMAND_DELAY_MS later, timed writes
    to the millisecond; the ticks PERIOD_MS apart, or ``ticks_ms`` (cycled), as the board's bus spaces
    them."""

    def __init__(self, program: ob.BoardProgram, backend, *, ticks_ms=(ob.PERIOD_MS,)):
        ticks = tuple(int(t) for t in ticks_ms)
        if not ticks or any(t < ob.PERIOD_MS or t > 3 * ob.PERIOD_MS for t in ticks):
            raise InvalidInputError(f"ticks_ms must be tick spacings of {ob.PERIOD_MS}..{3 * ob.PERIOD_MS} ms (the "
                                    f"firmware never ticks faster than its period), got {ticks_ms!r}.")
        #: the spacing of the ticks (ms), cycled: the firmware's is PERIOD_MS where the bus keeps up
        #: (three reads and three PWM writes fill it for about 13 ms a tick)
        self.ticks_ms = ticks
        self.backend = backend
        self.first = backend.angles()
        self.core = ob.TrackCore(program, self.first)
        #: how old a reading is when it arrives (ms), as the backend's readout model states it: the
        #: firmware knows its own bus's timing; here the backend says (its mean age)
        model = getattr(backend, "readout_model", None)
        self.age_ms = 0 if model is None else int(round((model.age + model.jitter / 2) * 1000))
        self.sent = [0] * program.joints
        #: per tick: (now ms, readout, PWM changes the model took in (joint, ms, pwm), the
        #: decision's PWMs and timed writes, or None when the move was finished)
        self.log: list[tuple] = []
        #: per tick: (now ms, plan clock ms, estimate °, interval half-width °) for the Trace
        self.views: list[tuple] = []

    def run(self) -> list[str]:
        """Track until every joint is done (or the plan's time x 3 + 4 s); the notes."""
        with quiet_collector(self.backend):
            return self._run()

    def _run(self) -> list[str]:
        core = self.core
        timeout = 3 * core.total + 4000
        tick = 0
        now = READ_DELAY_MS
        timed: list[tuple[int, int, int]] = []  # (ms, joint, pwm)
        while True:
            timed = self._flush(timed, now)
            self._wait_until(now)
            readout = self.backend.angles()
            applied = core.advance(now)
            for j in range(len(core.joints)):
                core.observe(j, int(readout[j]), self.age_ms)
            self.views.append((now, core.t_ref, [tj.x for tj in core.joints],
                               [(tj.hi - tj.lo) / 2 / ob.ANGLE_UNIT for tj in core.joints]))
            if core.finished():
                self.log.append((now, readout.tolist(), applied, None, None))
                return core.short_of_goal()
            if now > timeout:
                return [f"timed out after {timeout / 1000:.3g} s with joints still {[tj.state for tj in core.joints]}"]
            out, writes = core.decide(now)
            self.log.append((now, readout.tolist(), applied, list(out), dict(writes)))
            at = now + ob.COMMAND_DELAY_MS
            timed = self._flush(timed, at)
            self._wait_until(at)
            self._send(dict(enumerate(out)), at)
            timed = sorted(timed + [(at + ms, j, p) for j, (ms, p) in writes.items()])
            now += self.ticks_ms[tick % len(self.ticks_ms)]
            tick += 1

    def trace(self) -> Trace:
        """The run as a :class:`~morolab.control.Trace`: readout, estimate and its interval, the
        plan, the PWMs decided, at every tick."""
        views, log = self.views, self.log
        t = np.array([v[0] for v in views]) / 1000.0
        t_ref = np.array([v[1] for v in views]) / 1000.0
        q_ref = np.array([self.core.program.at(v[1])[0] for v in views])
        pwm = [entry[3] if entry[3] is not None else [0] * len(self.sent) for entry in log]
        return Trace(t, t_ref, q_ref, np.array([v[2] for v in views]), np.array([v[3] for v in views]),
                     np.array([entry[1] for entry in log]), np.array(pwm), 1.0,
                     tuple(tj.topups for tj in self.core.joints))

    def _flush(self, timed, until: int):
        """Send the timed writes due before ``until``."""
        while timed and timed[0][0] < until:
            ms, j, p = timed.pop(0)
            self._wait_until(ms)
            self._send({j: p}, ms)
        return timed

    def _send(self, pwms: dict, ms: int) -> None:
        changed = {j: p for j, p in pwms.items() if p != self.sent[j]}
        if not changed:
            return
        for j, p in changed.items():
            self.sent[j] = p
            self.core.change(j, p, ms)
        self.backend.send(np.array(self.sent, dtype=int))

    def _wait_until(self, ms: int) -> None:
        left = ms / 1000.0 - self.backend.now()
        if left > 0:
            self.backend.wait(left)
