"""RelayBackend: the Backend that plays plans on a real morobot through the Arduino Mega relay.

Opening one shakes hands with the relay (protocol version 5, ``arduino/PROTOCOL.md``) and sends it
the robot's joint limits, which the relay then checks before and during every motion. Every wait
has a deadline, and every error says what the relay reported and what to do.

>>> RelayBackend.__mro__[1].__name__
'Backend'
"""

from __future__ import annotations

import gc
import math
import time
from typing import Any

import numpy as np

from ..backend import Backend
from ..errors import InvalidInputError
from ..recording import Recording, detect_events
from ..robots import robot as get_robot
from . import protocol as proto
from . import streaming
from .serial_link import HEARTBEAT_S, RelayError, RelayLink, pwm_delay_ms
from .ports import find_port, no_hardware_under_test, open_port

__all__ = ["RelayBackend"]

#: While the relay plays, moves or tracks, a wait for DONE counts its time by the board's clock; a
#: relay that answers no '?' for this long (s) is gone.
_MOVING = ("PLAY", "MOVE", "DRIVE", "TRACK")
SILENT_S = 3.0
#: ...and by the host's clock it waits at most this many times as long (a board whose clock stood
#: still).
WALL_FACTOR = 3.0


def _whole_degree_limits(limits) -> list[tuple[int, int]]:
    """Joint limits rounded inwards to whole degrees (the relay's angles are whole degrees)."""
    return [(int(math.ceil(lo - 1e-9)), int(math.floor(hi + 1e-9))) for lo, hi in np.asarray(limits, dtype=float)]


class _NoCollection:
    """No cyclic garbage collection inside: one can pause Python for longer than the relay's
    watchdog period while the robot moves (objects are still freed as usual)."""

    def __enter__(self):
        self.collecting = gc.isenabled()
        gc.disable()

    def __exit__(self, *exc):
        if self.collecting:
            gc.enable()


class RelayBackend(Backend):
    """Play plans on a real morobot through the relay firmware (``arduino/morolab_relay``).

    ``port`` None finds the Mega by its USB ids. ``robot`` gives the joint limits the relay
    enforces (sent at the handshake) and the TCP path of recordings; ``limits`` (one (low, high)
    row per joint, °) overrides them, or gives them when ``robot`` is None. ``watchdog_ms`` is
    the relay's heartbeat period (20..100 ms). Opening waits for the firmware's handshake (the
    Mega restarts when its port opens).

    A PWM sent with :meth:`send` holds while the host keeps talking to the relay: :meth:`wait`,
    :meth:`angles` and :meth:`run` do. :meth:`track` lets the relay track a plan on board;
    ``estimates`` then holds the relay's own estimates, (time s, angles °, decision µs). A program
    that goes quiet for longer than the watchdog period has every servo stopped by the relay, and
    its next call raises saying so.
    """

    def __init__(self, port: str | None = None, *, robot="rrr-scara", limits=None, baudrate: int = 115200,
                 handshake_timeout: float = 5.0, telemetry_ms: int = 20, watchdog_ms: int = 100, serial_port=None,
                 owner=None):
        self._owner = owner  # what opened the port for us (the simulated Mega): closed with us
        self.robot = None if robot is None else get_robot(robot)
        if limits is None and self.robot is None:
            raise InvalidInputError("the relay needs the joints' limits: give robot=... or "
                                    "limits=[(low, high), ...] in degrees.")
        self._limits = _whole_degree_limits(limits if limits is not None else self.robot.limits)
        if not 20 <= int(watchdog_ms) <= 100:
            raise InvalidInputError(f"watchdog_ms must lie within 20..100 ms, got {watchdog_ms!r}.")
        self._owns_port = serial_port is None
        if serial_port is None:
            no_hardware_under_test()
            self.port = port or find_port()
            serial_port = open_port(self.port, baudrate)
        else:
            self.port = getattr(serial_port, "port", "given port")
        self.serial = serial_port
        self.link = RelayLink(serial_port, self.port, self._partial)
        self.link.limits = self._limits
        self._seq = 0  # the next SP sequence number (from HELLO or a stop)
        self._commands: list[tuple[float, list[int]]] = []  # (host time s, PWMs) for the recording
        self._driving = False  # the relay holds the PWMs of our last send (state DRIVE)
        self._telemetry_ms = 0
        #: bytes of command frames in flight; None: the relay's receive buffer (PROTOCOL.md "Flow control")
        self.window_bytes: int | None = None
        try:
            hello = self.link.handshake(handshake_timeout)
            self.joints = hello.servos
            self.rx_buffer = hello.rx_buffer
            if self.robot is not None and self.robot.joints != self.joints:
                raise RelayError(f"the relay drives {self.joints} servos but the {self.robot.name} has "
                                 f"{self.robot.joints}.")
            if len(self._limits) != self.joints:
                raise InvalidInputError(f"limits needs one (low, high) row per joint ({self.joints}), "
                                        f"got {len(self._limits)}.")
            self._configure(int(watchdog_ms), int(telemetry_ms))
        except BaseException:
            if self._owns_port:
                self._close_port()
            else:
                self.link.closed = True
            raise

    remote = True

    @property
    def schedule_start(self) -> float:
        """Host time (s since the last reset) at which the board's clock of the last GO, RUN or
        PWM from rest started: where a run's schedule starts on its recording's time axis."""
        return self.link.t_go if self.link.t_go is not None else 0.0

    @property
    def pwm_delay(self) -> np.ndarray:
        """How much later than its time (s, per joint) a schedule's PWM change reaches each servo
        on this backend's recordings: the bus writes the servos in turn, and reads them in turn
        while a recording puts a frame's readings at one time (serial_link.pwm_delay_ms)."""
        return np.array([pwm_delay_ms(j) for j in range(self.joints)]) / 1000.0

    @property
    def estimates(self) -> list[tuple[float, list[float], int]]:
        """The relay's own estimates while it tracked on board: (time s, angles °, decision µs)."""
        return self.link.estimates

    def __repr__(self) -> str:
        state = "closed" if self.link.closed else f"{self.joints} servos"
        return f"RelayBackend({self.port!r}, {state})"

    # ---- life cycle ------------------------------------------------------------------------
    def close(self) -> None:
        """Stop every servo (PWM 0) and close the port. Safe to call more than once."""
        if self.link.closed:
            return
        try:
            self.link.realtime_stop()
        except RelayError:
            pass  # the port is gone: the relay's watchdog stops the servos by itself
        self._close_port()

    def _close_port(self) -> None:
        self.link.closed = True
        try:
            self.serial.close()
        except Exception:  # pragma: no cover - a port whose device vanished
            pass
        owner, self._owner = self._owner, None
        if owner is not None:
            owner.close()

    def __enter__(self) -> "RelayBackend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _configure(self, watchdog_ms: int, telemetry_ms: int) -> None:
        """The robot's limits, its rule, the watchdog and telemetry periods."""
        command = self.link.command
        for j, (lo, hi) in enumerate(self._limits, start=1):
            command(f"LIM {j} {lo} {hi}", "LIM")
        elbow = getattr(self.robot, "elbow_range", None)
        if elbow is not None and self.joints == 3:
            # the palletiser's rule 20 <= 90 - q2 - q3 <= 135, as a rule on q2 + q3
            lo, hi = elbow
            command(f"SUM 2 3 {int(math.ceil(90 - hi))} {int(math.floor(90 - lo))}", "SUM")
        command(f"WD {watchdog_ms}", "WD")
        # what the Backend interface promises for send(): a PWM runs on while the host is quiet
        # for at most the watchdog period (wait(), angles() and run() keep it fed)
        self.max_hold = watchdog_ms / 1000.0
        command(f"TEL {telemetry_ms}", "TEL")
        self._telemetry_ms = telemetry_ms

    # ---- Backend primitives ----------------------------------------------------------------
    def now(self) -> float:
        return time.monotonic() - self.link.t0

    def angles(self) -> np.ndarray:
        """The servos' angles (whole degrees): while the relay drives (after :meth:`send`) the
        newest telemetry frame if it arrived within 1.5 telemetry periods (no round trip), else
        a READ."""
        link = self.link
        if self._driving and self._telemetry_ms:
            link.keep_alive()  # reading telemetry sends nothing: keep the watchdog fed
            link.replies(0.0)
            if link.telemetry and time.monotonic() - link.telemetry_heard <= 1.5 * self._telemetry_ms / 1000:
                link.raise_fault("READ")
                return np.array(link.telemetry[-1][1], dtype=int)
        reply = link.command("READ", "READ")
        link.raise_fault("READ")
        values = reply.ints
        if len(values) != self.joints:
            raise RelayError(f"the relay's READ answer {str(reply)!r} does not give {self.joints} angles.",
                             self._partial(), reply)
        return np.array(values, dtype=int)

    def reset(self, q) -> None:
        """A real robot cannot be put anywhere: start a new recording where it stands."""
        self.link.new_recording()
        self._commands = []

    def send(self, pwm) -> None:
        """Run at these PWMs now: the relay holds them (state DRIVE) until the next send, a stop
        or a fault. From any other state (a schedule playing, a MOVE, a latched fault) the
        real-time stop comes first.

        The PWMs hold while the host keeps talking: :meth:`wait` and :meth:`angles` keep the
        relay's watchdog fed. If the program goes quiet for longer than the watchdog period the
        relay stops every servo (FAULT TIMEOUT) and the next call raises.
        """
        p = [int(x) for x in np.asarray(pwm).reshape(-1)]
        if len(p) != self.joints or any(abs(x) > 255 for x in p):
            raise InvalidInputError(f"send needs {self.joints} whole PWMs within -255..255, got {p}.")
        link = self.link
        link.raise_fault("send")
        if not self._driving:
            # Our last PWM 0 may still be on its way: its answer first, then the stop. (A '!' that
            # overtook it made the relay refuse it as sent before a stop, ERR SEQ.)
            deadline = time.monotonic() + 0.5
            while link.pwm_in_flight and time.monotonic() < deadline:
                link.replies(0.01)
            self.stop()
        self._commands.append((self.now(), p))
        frame = f"PWM {link.stop_bytes} " + " ".join(map(str, p))
        if not self._driving:
            link.command(frame, "PWM")
            link.t_go = time.monotonic() - link.t0  # the board's clock starts with DRIVE
        else:  # while driving, PWMs go out without waiting for their OK (a few in flight at most)
            while link.pwm_in_flight >= 4:
                link.raise_fault("send")
                link.replies(0.01)
            link.pwm_in_flight += 1
            link.write(proto.encode(frame))
        self._driving = any(p)

    def stop(self) -> None:
        """The real-time stop: every servo PWM 0 now, the buffer cleared, a fault cleared (a
        FAULT JUMP stays: it needs a new RelayBackend, whose handshake clears it)."""
        self._driving = False
        self.link.stop()
        self._seq = 0
        self._commands.append((self.now(), [0] * self.joints))

    def move_to(self, q, speed_rpm: float = 25.0) -> None:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.joints or not np.isfinite(q).all():
            raise InvalidInputError(f"move_to needs {self.joints} finite joint angles, got {q.tolist()}.")
        if not 1 <= round(speed_rpm) <= 50:
            raise InvalidInputError(f"speed_rpm must lie within 1..50 rpm, got {speed_rpm!r}.")
        self.link.raise_fault("move_to")
        if self._driving:
            self.stop()
        self.link.done = False
        a = [int(round(x)) for x in q]
        self.link.command("MOVE " + " ".join(map(str, a)) + f" {int(round(speed_rpm))}", "MOVE")

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` pass, keeping the relay's watchdog fed and a held PWM topped up."""
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise InvalidInputError(f"wait needs a time of 0 s or more, got {seconds}.")
        end = time.monotonic() + seconds
        while True:
            self.link.raise_fault("wait")
            left = end - time.monotonic()
            if left <= 0:
                return
            self.link.keep_alive()
            self.link.replies(min(HEARTBEAT_S, left))

    def is_still(self) -> bool:
        """True when no joint moves: the relay neither plays nor moves, and two angle reads 30 ms
        apart agree."""
        if self.link.status_report().state in ("PLAY", "MOVE", "DRIVE", "TRACK"):
            return False
        first = self.angles()
        self.wait(0.03)
        return bool((self.angles() == first).all())

    def _check_start(self, start) -> None:
        """A plan must start within 3° of where the robot stands."""
        if start is None:
            return
        here = self.angles()
        start = np.asarray(start, dtype=float)
        if (np.abs(here - start) > 3.0).any():
            raise RelayError(f"the robot stands at {here.tolist()}° but the plan starts at "
                             f"{np.round(start, 1).tolist()}°: move it there first "
                             "(backend.move_to(start)), or plan from where it is.")

    def _wait_done(self, deadline: float, limit: float, during: str, since: str) -> None:
        """Keep the watchdog fed until DONE. A fault raises; so does no DONE within ``limit`` s of
        ``since`` by the relay's own clock (the ms its status reports count: a busy host's clock, or
        a simulated board's, may run apart from the board's), a relay that stops reporting for
        SILENT_S, and, by the host's clock, no DONE ``WALL_FACTOR`` x ``limit`` after ``deadline``
        was set (before the relay's first report, ``deadline`` itself)."""
        link = self.link
        heard, last = time.monotonic(), None
        while not link.done:
            link.raise_fault(during)
            now = time.monotonic()
            if link.status is not last:
                heard, last = now, link.status
            timed = last is not None and last.state in _MOVING
            silent = now - heard >= SILENT_S
            late = last.ms / 1000.0 >= limit or now >= deadline + (WALL_FACTOR - 1) * limit if timed else now >= deadline
            if silent or late:
                link.realtime_stop()
                said = f" (its last status: {last.state}, {last.buffered} setpoints buffered)" if last else ""
                why = f"reported nothing for {SILENT_S:g} s" if silent else f"did not report DONE within {limit:g} s of {since}"
                raise RelayError(f"the relay {why}{said}: morolab stopped every servo. Is the relay still connected?",
                                 self._partial())
            link.keep_alive()
            link.replies(HEARTBEAT_S)

    # ---- playing a schedule ----------------------------------------------------------------
    def run(self, schedule, *, settle: float = 0.5, final_stop: bool = True, timeout: float | None = None) -> Recording:
        """Stream ``schedule`` into the relay's buffer and record the telemetry until DONE.

        Frames go out in a window counted against the relay's receive buffer (PROTOCOL.md
        "Flow control"); a slot longer than a setpoint holds (1 s) goes as several. Raises
        RelayError, with the Recording so far, when the relay reports a fault (a servo lost, a
        limit, an underrun) or DONE does not come within ``timeout`` s (default: the schedule's
        duration + 3 s).
        """
        settle = self.check_schedule(schedule, settle)
        self.stop()
        self._check_start(schedule.start)
        self.reset(schedule.start)
        self.play_setpoints(streaming.setpoint_rows(schedule), final_stop=final_stop,
                            timeout=(schedule.duration + 3.0) if timeout is None else float(timeout))
        self.wait(settle)
        return self.recording(goal=schedule.goal, mode="schedule on the relay")

    def play_setpoints(self, rows, *, final_stop: bool = True, timeout: float = 10.0) -> None:
        """Stream setpoint ``rows`` ((ms, PWMs), each ms within 1..1000) into the relay's buffer,
        GO once 200 ms are buffered, END unless ``final_stop`` is False, and wait for DONE (at
        most ``timeout`` s): what :meth:`run` does with a schedule's slots. Raises RelayError as
        :meth:`run` does."""
        limit = float(timeout)
        deadline = time.monotonic() + limit
        self.link.done = False
        frames = streaming.schedule_frames(rows, self._seq, final_stop)
        self._seq = (self._seq + len(rows)) % 65536
        t_row = np.concatenate([[0.0], np.cumsum([ms for ms, _ in rows]) / 1000.0])
        planned = [(float(t), pwm) for t, (_, pwm) in zip(t_row, rows)]

        def on_reply(what, reply):
            if what == "GO":  # the board's clock starts here: the commands' times follow it
                self.link.t_go = time.monotonic() - self.link.t0
                self._commands += [(self.link.t_go + t, pwm) for t, pwm in planned]

        with _NoCollection():
            streaming.stream(self.link, frames, self._window(), deadline, limit, "run", on_reply)
            self._wait_done(deadline, limit, "run", "the start")
        self.link.raise_fault("run")

    def _window(self) -> int:
        return self.window_bytes if self.window_bytes is not None else max(64, self.rx_buffer)

    # ---- on-board tracking -----------------------------------------------------------------
    def track(self, program, *, start=None, settle: float = 0.3, mode: str = "on-board closed loop", line=None,
              timeout: float | None = None) -> Recording:
        """Let the relay track ``program`` on board (a :class:`~morolab.control.onboard.BoardProgram`,
        which :class:`~morolab.OnBoardLoop` builds): upload each joint's motor model, the goal and
        the segments (as many as the relay holds; the rest follow while it tracks, as it frees the
        ones it has passed), RUN, and record until DONE. The relay reads the servos every 10 ms and
        sets the PWMs itself. ``start`` (°): where the plan starts; a robot standing more than 3°
        away is refused."""
        self._check_track(program)
        self.link.raise_fault("track")
        self.stop()
        self._check_start(start)
        self.reset(start)
        bodies = program.frames()
        setup = [b for b in bodies if b.split()[0] not in ("CO", "SEG")]
        groups = streaming.segment_groups([b for b in bodies if b.split()[0] in ("CO", "SEG")])
        first = [f for g in groups[: proto.TRACK_SEGMENTS] for f in g]
        rest = [f for g in groups[proto.TRACK_SEGMENTS:] for f in g]
        limit = 3.0 * program.duration + 6.0 + 0.05 * len(groups) if timeout is None else float(timeout)
        deadline = time.monotonic() + limit
        for body in setup:
            self.link.command(body, body.split()[0])
        free = streaming.stream(self.link, first, self._window(), deadline, limit, "track", taking="plan")
        self.link.done = False
        with _NoCollection():
            self.link.command(program.run_frame(), "RUN")
            self.link.t_go = time.monotonic() - self.link.t0
            self._commands.append((self.now(), [0] * self.joints))
            streaming.stream(self.link, rest, self._window(), deadline, limit, "track", taking="plan", free=free)
            self._wait_done(deadline, limit, "track", "RUN")
        self.wait(settle)
        extra = {"line": line} if line is not None else {}
        return self.recording(goal=program.goal, mode=mode, **extra)

    def _check_track(self, program) -> None:
        """A program the relay can take: motor models on the relay's line, one per joint."""
        try:
            models, joints = program.models, program.joints
            program.frames, program.run_frame  # noqa: B018 - what track() sends
        except AttributeError:
            raise InvalidInputError("track() takes a BoardProgram (ml.OnBoardLoop().program(...)), "
                                    f"got {type(program).__name__}.") from None
        if joints != self.joints:
            raise InvalidInputError(f"the program drives {joints} joints, the relay {self.joints}.")
        for j, m in enumerate(models, start=1):
            if abs(m.slope - proto.TRACK_SLOPE) > 1e-6 or abs(m.intercept - proto.TRACK_INTERCEPT) > 1e-6:
                raise InvalidInputError(
                    f"joint {j}'s motor model bends from the line {m.slope:g} |p| + {m.intercept:g}; the relay's "
                    f"tracker uses the paper's eq 17 ({proto.TRACK_SLOPE:g} |p| + {proto.TRACK_INTERCEPT:g}): "
                    "use the paper's calibration (ml.PAPER) on board, or track from the host (ml.ClosedLoop).")

    # ---- recording -------------------------------------------------------------------------
    def _partial(self) -> Recording | None:
        try:
            return self.recording(mode="relay, cut short")
        except Exception:  # pragma: no cover - nothing recorded yet
            return None

    def recording(self, **extra: Any) -> Recording:
        telemetry = self.link.telemetry
        if not telemetry:
            t = np.array([0.0])
            q = np.zeros((1, self.joints))
        else:
            order = sorted(range(len(telemetry)), key=lambda i: telemetry[i][0])
            t = np.array([telemetry[i][0] for i in order])
            q = np.array([telemetry[i][1] for i in order], dtype=float)
            keep = np.append(True, np.diff(t) > 0)
            t, q = t[keep], q[keep]
        v = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
        pwm = np.zeros(q.shape, dtype=int)
        for when, row in sorted(self._commands, key=lambda c: c[0]):
            pwm[t >= when] = row
        tcp = None
        if self.robot is not None:
            with np.errstate(invalid="ignore"):
                tcp = self.robot.fk(q, check=False)
        notes = tuple(self.link.events) + tuple(extra.pop("notes", ()))
        return Recording(t, pwm, q, q.astype(int), v, tcp, detect_events(t, v), robot=self.robot, notes=notes, **extra)
