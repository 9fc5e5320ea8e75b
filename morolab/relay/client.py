"""The pyserial client of the Arduino Mega relay: a Backend that plays Schedules on real servos.

Opening a RelayBackend shakes hands with the relay (protocol version 2, ``arduino/PROTOCOL.md``)
and sends it the robot's joint limits, which the relay then checks before every motion. Every
wait has a deadline, and every error says what the relay reported and what to do.

>>> RelayBackend.__mro__[1].__name__
'Backend'
"""

from __future__ import annotations

import gc
import math
import time
from collections import deque
from typing import Any

import numpy as np

from ..backend import Backend
from ..errors import InvalidInputError, MorolabError
from ..recording import Recording, detect_events
from ..robots import robot as get_robot
from . import protocol as proto
from .protocol import Code

__all__ = ["RelayBackend", "RelayError", "find_port", "MEGA_USB_IDS", "HEARTBEAT_S"]

#: USB (vendor, product) ids of Arduino Mega 2560 boards and the usual clones' USB chips.
MEGA_USB_IDS = {
    (0x2341, 0x0010): "Arduino Mega 2560",
    (0x2341, 0x0042): "Arduino Mega 2560 R3",
    (0x2A03, 0x0010): "Arduino Mega 2560 (arduino.org)",
    (0x2A03, 0x0042): "Arduino Mega 2560 R3 (arduino.org)",
    (0x1A86, 0x7523): "CH340 USB serial (Mega clone)",
    (0x0403, 0x6001): "FTDI USB serial (Mega clone)",
}

#: The host speaks at least this often (s) while the robot plays: the relay's heartbeat
#: watchdog stops every servo after 100 ms of silence (PROTOCOL.md "Safety").
HEARTBEAT_S = 0.025

#: Other firmware a Mega (or a board on its port) may answer with, by a word of its banner.
_KNOWN_BANNERS = {"grbl": "GRBL", "marlin": "Marlin", "klipper": "Klipper", "firmata": "Firmata",
                  "repetier": "Repetier", "smoothie": "Smoothieware"}


#: A telemetry frame is stamped with the start of its read cycle; its angles are read over the next
#: 5 ms (three servos, about 1.7 ms each): the recording puts them in the middle.
READ_CYCLE_MIDDLE_MS = 3


class RelayError(MorolabError):
    """The relay cannot be reached or answered wrongly; ``recording`` keeps what was recorded,
    ``reply`` the relay's frame that caused it (if any)."""

    def __init__(self, message: str, recording: Recording | None = None, reply: proto.Reply | None = None):
        super().__init__(message)
        self.recording = recording
        self.reply = reply

    @property
    def code(self) -> Code | None:
        return self.reply.code if self.reply is not None else None


def _no_hardware_under_test() -> None:
    import os

    if os.environ.get("MOROLAB_TEST"):
        raise RelayError(
            "a real robot is off limits while the test suite runs (MOROLAB_TEST is set): "
            "unset MOROLAB_TEST to use the board."
        )


def find_port() -> str:
    """The serial port of the first connected Arduino Mega (by its USB ids)."""
    from serial.tools import list_ports

    _no_hardware_under_test()

    seen = []
    for info in list_ports.comports():
        seen.append(info.device)
        if (info.vid, info.pid) in MEGA_USB_IDS:
            return info.device
    where = ", ".join(seen) if seen else "no serial ports at all"
    raise RelayError(
        f"no Arduino Mega found (looked at: {where}). Connect the board by USB, or name its port: "
        "RelayBackend('/dev/ttyACM0') / --backend serial:/dev/ttyACM0."
    )


def _whole_degree_limits(limits) -> list[tuple[int, int]]:
    """Joint limits rounded inwards to whole degrees (the relay's angles are whole degrees)."""
    return [(int(math.ceil(lo - 1e-9)), int(math.floor(hi + 1e-9))) for lo, hi in np.asarray(limits, dtype=float)]


class RelayBackend(Backend):
    """Play plans on a real morobot through the relay firmware (``arduino/morolab_relay``).

    ``port`` None finds the Mega by its USB ids. ``robot`` gives the joint limits the relay
    enforces (sent at the handshake) and the TCP path of recordings; ``limits`` (one (low, high)
    row per joint, °) overrides them, or gives them when ``robot`` is None. ``watchdog_ms`` is
    the relay's heartbeat period (20..100 ms). Opening waits for the firmware's handshake (the
    Mega restarts when its port opens).

    A PWM sent with :meth:`send` holds while the host keeps talking to the relay: :meth:`wait`,
    :meth:`angles` and :meth:`run` do. :meth:`track` lets the relay track a plan on board;
    ``estimates`` then holds the relay's own estimates, (time s, angles °, decision µs). A program that goes quiet for longer than the watchdog
    period has every servo stopped by the relay, and its next call raises saying so.
    """

    def __init__(self, port: str | None = None, *, robot="rrr-scara", limits=None, baudrate: int = 115200,
                 handshake_timeout: float = 5.0, telemetry_ms: int = 20, watchdog_ms: int = 100, serial_port=None,
                 owner=None):
        import serial

        self._owner = owner  # what opened the port for us (the simulated Mega): closed with us
        self.robot = None if robot is None else get_robot(robot)
        if limits is None and self.robot is None:
            raise InvalidInputError("the relay needs the joints' limits: give robot=... or limits=[(low, high), ...] in degrees.")
        self._limits = _whole_degree_limits(limits if limits is not None else self.robot.limits)
        if not 20 <= int(watchdog_ms) <= 100:
            raise InvalidInputError(f"watchdog_ms must lie within 20..100 ms, got {watchdog_ms!r}.")
        self._closed = False
        self._owns_port = serial_port is None
        if serial_port is not None:
            self.serial = serial_port
            self.port = getattr(serial_port, "port", "given port")
        else:
            _no_hardware_under_test()
            self.port = port or find_port()
            try:
                self.serial = serial.Serial(self.port, baudrate, timeout=0.02, write_timeout=1.0)
            except (serial.SerialException, OSError) as err:
                text = str(err)
                if isinstance(err, PermissionError) or "Permission denied" in text or "Errno 13" in text:
                    raise RelayError(
                        f"permission denied on {self.port}: add yourself to the dialout group "
                        "(sudo usermod -aG dialout $USER, then log in again)."
                    ) from None
                raise RelayError(f"cannot open {self.port}: {text}. Is the board connected?") from None
        self._link_state()
        try:
            hello = self._handshake(handshake_timeout)
            self.joints = hello.servos
            self.rx_buffer = hello.rx_buffer
            if self.robot is not None and self.robot.joints != self.joints:
                raise RelayError(f"the relay drives {self.joints} servos but the {self.robot.name} has {self.robot.joints}.")
            if len(self._limits) != self.joints:
                raise InvalidInputError(f"limits needs one (low, high) row per joint ({self.joints}), got {len(self._limits)}.")
            self._configure(int(watchdog_ms), int(telemetry_ms))
        except BaseException:
            if self._owns_port:
                self._close_port()
            else:
                self._closed = True
            raise

    remote = True

    @property
    def schedule_start(self) -> float:
        """Host time (s since the last reset) at which the board's clock of the last GO, RUN or
        PWM from rest started: where a run's schedule starts on its recording's time axis."""
        return self._t_go if self._t_go is not None else 0.0

    def _link_state(self) -> None:
        """What the host keeps of the link: replies, telemetry, counters."""
        self._lines = proto.LineReader()
        self._telemetry: list[tuple[float, list[int]]] = []
        self.estimates: list[tuple[float, list[float], int]] = []
        self._events_text: list[str] = []
        self._faults: list[proto.Reply] = []
        self._t0 = time.monotonic()
        self._t_go = None  # host time of the GO whose board clock stamps the telemetry
        self._seq = 0
        self._last_sent = 0.0
        self._commands: list[tuple[float, list[int]]] = []
        self._status_seen: proto.Status | None = None
        self._status_error: proto.FrameError | None = None
        self._done = self._stopped = False
        self._driving = False  # the relay holds the PWMs of our last send (state DRIVE)
        self._pwm_in_flight, self._telemetry_heard, self._telemetry_ms = 0, 0.0, 0
        self._stop_bytes = 0  # '!' sent since HELLO (mod 256): a PWM frame carries it
        self._window: int | None = None  # bytes in flight; None: the relay's receive buffer

    def __repr__(self) -> str:
        state = "closed" if self._closed else f"{self.joints} servos"
        return f"RelayBackend({self.port!r}, {state})"

    # ---- life cycle ------------------------------------------------------------------------
    def close(self) -> None:
        """Stop every servo (PWM 0) and close the port. Safe to call more than once."""
        if self._closed:
            return
        try:
            self._realtime_stop()
        except RelayError:
            pass  # the port is gone: the relay's watchdog stops the servos by itself
        self._close_port()

    def _close_port(self) -> None:
        self._closed = True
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

    # ---- wire ------------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        import serial

        if self._closed:
            raise RelayError(f"the connection to {self.port} is closed: open a new RelayBackend.")
        try:
            self.serial.write(data)
        except (serial.SerialException, OSError) as err:
            raise RelayError(f"lost the connection to {self.port}: {err}", self._partial()) from None
        self._last_sent = time.monotonic()

    def _realtime_stop(self) -> None:
        """The real-time stop byte; the relay counts them, and a PWM carries the count."""
        self._write(b"!")
        self._stop_bytes = (self._stop_bytes + 1) % 256

    def _read(self, timeout: float) -> tuple[list[proto.Reply], list[bytes]]:
        """Frames (and lines that are not frames) within ``timeout`` s; returns at the first."""
        import serial

        deadline = time.monotonic() + timeout
        out: list[proto.Reply] = []
        noise: list[bytes] = []
        while True:
            try:
                data = self.serial.read(max(1, self.serial.in_waiting))
            except (serial.SerialException, OSError, TypeError) as err:
                raise RelayError(f"lost the connection to {self.port}: {err}", self._partial()) from None
            for line in self._lines.feed(data):
                try:
                    reply = proto.decode(line)
                except proto.FrameError:
                    noise.append(line)  # e.g. the bootloader's bytes after a reset
                    continue
                if not self._note(reply):
                    out.append(reply)
            if out or noise or time.monotonic() >= deadline:
                return out, noise

    def _note(self, reply: proto.Reply) -> bool:
        """Takes in the unsolicited frames (T, FAULT, WARN, S, DONE, STOPPED); True when it was one."""
        if reply.kind == "OK" and reply.words[:1] == ("PWM",) and self._pwm_in_flight:
            self._pwm_in_flight -= 1
            return True
        if reply.kind == "ERR" and self._pwm_in_flight:
            self._pwm_in_flight -= 1
            if not (reply.code is Code.ERR_BUSY and any(f.kind == "FAULT" for f in self._faults)):
                self._faults.append(reply)  # a refused PWM: the next call raises, saying why
            return True  # (refused because a fault is latched: the fault is the reason to give)
        if reply.kind == "T":
            values = reply.ints
            self._telemetry_heard = time.monotonic()
            if len(values) == self.joints + 1:
                if self._t_go is not None:  # the angles were read during the cycle the frame stamps
                    t = self._t_go + (values[0] + READ_CYCLE_MIDDLE_MS) / 1000.0
                else:
                    t = time.monotonic() - self._t0
                self._telemetry.append((t, values[1:]))
            return True
        if reply.kind == "E":
            values = reply.ints
            if len(values) == self.joints + 2 and self._t_go is not None:
                self.estimates.append((self._t_go + values[0] / 1000.0, [x / 100.0 for x in values[1:-1]], values[-1]))
            return True
        if reply.kind in ("FAULT", "WARN"):
            self._events_text.append(str(reply))
            if reply.kind == "FAULT":
                self._faults.append(reply)
            return True
        if reply.kind == "S":
            try:
                self._status_seen = proto.Status.parse(reply)
            except proto.FrameError as err:
                self._status_error = err
            return True
        if reply.kind == "DONE":
            self._done = True
            return True
        if reply.kind == "STOPPED":
            self._stopped = True
            return True
        return False

    def _replies(self, timeout: float) -> list[proto.Reply]:
        return self._read(timeout)[0]

    def _explain(self, reply: proto.Reply, what: str) -> str:
        """A sentence for an ERR reply to ``what`` or a FAULT frame."""
        code = reply.code
        if code is None:
            return f"the relay answered {what} with {str(reply)!r}, which this morolab does not know: is the firmware from this morolab?"
        j = reply.joint
        if code is Code.ERR_LIMIT:
            lo, hi = self._limits[j - 1]
            return (f"the relay refused {what}: joint {j}'s target is outside its limits [{lo}, {hi}]° "
                    "(checked on the relay): choose a target inside them.")
        if code is Code.ERR_BUSY:
            state = reply.words[1] if len(reply.words) > 1 else "?"
            advice = {
                "PLAY": "a schedule is playing: wait for it, or stop it with backend.stop()",
                "MOVE": "a MOVE is under way: wait for it (backend.wait), or stop it with backend.stop()",
                "FAULT": "a fault is latched (every servo got PWM 0): backend.stop() clears it once you know why",
            }.get(state, "stop it with backend.stop()")
            return f"the relay refused {what}: it is in state {state}; {advice}."
        if code is Code.ERR_FULL:
            return f"the relay refused {what}: its setpoint buffer is full (the host ran ahead of the flow control)."
        if code is Code.FAULT_LIMIT:
            lo, hi = self._limits[j - 1]
            return (f"FAULT LIMIT {j}: the relay stopped every servo because a setpoint would have carried "
                    f"joint {j} past its limits [{lo}, {hi}]° at its speed (checked before motion). "
                    "Plan the move inside the limits, or slower near them; backend.stop() clears the fault.")
        if code is Code.FAULT_SERVO:
            return (f"FAULT SERVO {j}: servo {j} stopped answering on the bus while the robot moved, so the "
                    "relay stopped every servo. Check its cable and power; backend.stop() clears the fault.")
        if code is Code.FAULT_UNDERRUN:
            return ("FAULT UNDERRUN: the relay's setpoint buffer ran dry before the end of the schedule (the "
                    "host fell behind), so it stopped every servo. Use longer slots, or a less busy computer.")
        if code is Code.FAULT_TIMEOUT:
            return ("FAULT TIMEOUT: the host sent nothing for the relay's watchdog period while the robot "
                    "played, so the relay stopped every servo. A held PWM needs the host to keep talking "
                    "(backend.wait keeps it alive); backend.stop() clears the fault.")
        return f"the relay refused {what}: {str(reply)} ({code.meaning})."

    def _raise_fault(self, during: str) -> None:
        if self._faults:
            reply = self._faults[-1]
            raise RelayError(f"{self._explain(reply, during)} (during {during})", self._partial(), reply)

    def _command(self, body: str, expect: str, timeout: float = 1.0) -> proto.Reply:
        """Send one command frame and wait for its reply (the other frames are noted)."""
        what = body.split()[0]
        self._write(proto.encode(body))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for reply in self._replies(deadline - time.monotonic()):
                if reply.kind == "OK" and reply.words[:1] == (expect,):
                    return reply
                if reply.kind == "ERR":
                    self._raise_fault(what)  # a fault refuses the command: say the fault
                    raise RelayError(self._explain(reply, what), self._partial(), reply)
                self._events_text.append(f"unexpected {str(reply)!r} while waiting for OK {expect}")
        raise RelayError(f"no answer to {what} from {self.port} within {timeout:g} s: is the relay still connected and running?",
                         self._partial())

    def _handshake(self, timeout: float) -> proto.Hello:
        deadline = time.monotonic() + timeout
        heard: list[bytes] = []
        while time.monotonic() < deadline:
            self._write(proto.encode("HELLO"))
            tried = time.monotonic()
            while time.monotonic() - tried < 0.5 and time.monotonic() < deadline:
                replies, noise = self._read(0.1)
                heard.extend(n for n in noise if n.strip())
                for reply in replies:
                    if reply.kind == "ERR" and reply.code is Code.ERR_BUSY:
                        state = reply.words[1] if len(reply.words) > 1 else "busy"
                        self._realtime_stop()
                        raise RelayError(
                            f"the relay on {self.port} was in state {state} when morolab connected: another "
                            "program (or an earlier run) was driving the robot. morolab sent the real-time "
                            "stop, so every servo got PWM 0; open the RelayBackend again to use it.",
                            reply=reply,
                        )
                    if reply.kind == "OK" and reply.words[:1] == ("HELLO",):
                        try:
                            hello = proto.Hello.parse(reply)
                        except proto.FrameError as err:
                            raise RelayError(f"{err} Upload the relay firmware of this morolab (arduino/morolab_relay, see README).",
                                             reply=reply) from None
                        if hello.name != proto.FIRMWARE or hello.version != proto.VERSION:
                            raise RelayError(
                                f"{self.port} runs firmware {hello.name!r} protocol {hello.version}; this morolab "
                                f"speaks {proto.FIRMWARE!r} protocol {proto.VERSION}: upload the relay firmware "
                                "of this morolab (arduino/morolab_relay, see README).",
                                reply=reply,
                            )
                        self._seq = 0
                        self._stop_bytes = 0
                        return hello
                    heard.append(str(reply).encode())
        if heard:
            text = b" | ".join(h.strip() for h in heard[:3]).decode("ascii", errors="replace")
            who = next((name for key, name in _KNOWN_BANNERS.items() if key in text.lower()), None)
            who = f"that is {who}, not the morolab relay" if who else "that is not the morolab relay's handshake"
            raise RelayError(f"no handshake from {self.port} within {timeout:g} s: it answered {text[:120]!r}; {who}. "
                             "Upload arduino/morolab_relay to the board (see README), or check the port.")
        raise RelayError(
            f"no handshake from {self.port} within {timeout:g} s: nothing answered. Is the morolab relay "
            "firmware uploaded (arduino/morolab_relay, see README), and is this the board's port?"
        )

    def _configure(self, watchdog_ms: int, telemetry_ms: int) -> None:
        """The robot's limits, its rule, the watchdog and telemetry periods."""
        for j, (lo, hi) in enumerate(self._limits, start=1):
            self._command(f"LIM {j} {lo} {hi}", "LIM")
        elbow = getattr(self.robot, "elbow_range", None)
        if elbow is not None and self.joints == 3:
            # the palletiser's rule 20 <= 90 - q2 - q3 <= 135, as a rule on q2 + q3
            lo, hi = elbow
            self._command(f"SUM 2 3 {int(math.ceil(90 - hi))} {int(math.floor(90 - lo))}", "SUM")
        self._command(f"WD {watchdog_ms}", "WD")
        # what the Backend interface promises for send(): a PWM runs on while the host is quiet
        # for at most the watchdog period (wait(), angles() and run() keep it fed)
        self.max_hold = watchdog_ms / 1000.0
        self._command(f"TEL {telemetry_ms}", "TEL")
        self._telemetry_ms = telemetry_ms

    # ---- Backend primitives ----------------------------------------------------------------
    def now(self) -> float:
        return time.monotonic() - self._t0

    def angles(self) -> np.ndarray:
        """The servos' angles (whole degrees): while the relay drives (after :meth:`send`) the
        newest telemetry frame if it arrived within 1.5 telemetry periods (no round trip), else
        a READ."""
        if self._driving and self._telemetry_ms:
            if time.monotonic() - self._last_sent >= HEARTBEAT_S:
                self._write(b"?")  # reading telemetry sends nothing: keep the watchdog fed
            self._replies(0.0)
            if self._telemetry and time.monotonic() - self._telemetry_heard <= 1.5 * self._telemetry_ms / 1000:
                self._raise_fault("READ")
                return np.array(self._telemetry[-1][1], dtype=int)
        reply = self._command("READ", "READ")
        self._raise_fault("READ")
        values = reply.ints
        if len(values) != self.joints:
            raise RelayError(f"the relay's READ answer {str(reply)!r} does not give {self.joints} angles.", self._partial(), reply)
        return np.array(values, dtype=int)

    def reset(self, q) -> None:
        """A real robot cannot be put anywhere: start a new recording where it stands."""
        self._telemetry = []
        self.estimates = []
        self._events_text = []
        self._commands = []
        self._t_go = None
        self._t0 = time.monotonic()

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
        self._raise_fault("send")
        if not self._driving:
            self.stop()
        self._commands.append((self.now(), p))
        frame = f"PWM {self._stop_bytes} " + " ".join(map(str, p))
        if not self._driving:
            self._command(frame, "PWM")
            self._t_go = time.monotonic() - self._t0  # the board's clock starts with DRIVE
        else:  # while driving, PWMs go out without waiting for their OK (a few in flight at most)
            while self._pwm_in_flight >= 4:
                self._raise_fault("send")
                self._replies(0.01)
            self._pwm_in_flight += 1
            self._write(proto.encode(frame))
        self._driving = any(p)

    def stop(self) -> None:
        """The real-time stop: every servo PWM 0 now, the buffer cleared, a fault cleared."""
        self._stopped = False
        self._driving = False
        self._realtime_stop()
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            self._replies(0.05)
            if self._stopped:
                self._seq = 0
                self._faults = []
                self._commands.append((self.now(), [0] * self.joints))
                return
        raise RelayError(f"no answer to the stop from {self.port} within 1 s: is the relay still connected?", self._partial())

    def move_to(self, q, speed_rpm: float = 25.0) -> None:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.joints or not np.isfinite(q).all():
            raise InvalidInputError(f"move_to needs {self.joints} finite joint angles, got {q.tolist()}.")
        if not 1 <= round(speed_rpm) <= 50:
            raise InvalidInputError(f"speed_rpm must lie within 1..50 rpm, got {speed_rpm!r}.")
        self._raise_fault("move_to")
        if self._driving:
            self.stop()
        self._done = False
        a = [int(round(x)) for x in q]
        self._command("MOVE " + " ".join(map(str, a)) + f" {int(round(speed_rpm))}", "MOVE")

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` pass, keeping the relay's watchdog fed and a held PWM topped up."""
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise InvalidInputError(f"wait needs a time of 0 s or more, got {seconds}.")
        end = time.monotonic() + seconds
        while True:
            self._raise_fault("wait")
            left = end - time.monotonic()
            if left <= 0:
                return
            if time.monotonic() - self._last_sent >= HEARTBEAT_S:
                self._write(b"?")
            self._replies(min(HEARTBEAT_S, left))

    def is_still(self) -> bool:
        """True when no joint moves: the relay neither plays nor moves, and two angle reads 30 ms
        apart agree."""
        status = self._status()
        if status.state in ("PLAY", "MOVE", "DRIVE", "TRACK"):
            return False
        first = self.angles()
        self.wait(0.03)
        return bool((self.angles() == first).all())

    def _all_still(self) -> bool:
        return self.is_still()

    def _status(self, timeout: float = 1.0) -> proto.Status:
        self._status_seen = None
        self._status_error = None
        self._write(b"?")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._replies(0.05)
            if self._status_error is not None:
                raise RelayError(f"{self._status_error} Is the firmware the one from this morolab?", self._partial())
            if self._status_seen is not None:
                return self._status_seen
        raise RelayError(f"no status report from {self.port} within {timeout:g} s: is the relay still connected?", self._partial())

    # ---- playing a schedule ----------------------------------------------------------------
    def run(self, schedule, *, settle: float = 0.5, final_stop: bool = True, timeout: float | None = None) -> Recording:
        """Stream ``schedule`` into the relay's buffer and record the telemetry until DONE.

        Frames go out in a window counted against the relay's receive buffer (PROTOCOL.md
        "Flow control"). Raises RelayError, with the Recording so far, when the relay reports a
        fault (a servo lost, a limit, an underrun) or DONE does not come within ``timeout`` s
        (default: the schedule's duration + 3 s).
        """
        settle = self.check_schedule(schedule, settle)
        self.stop()
        if schedule.start is not None:
            here = self.angles()
            off = np.abs(here - schedule.start)
            if (off > 3.0).any():
                raise RelayError(
                    f"the robot stands at {here.tolist()}° but the plan starts at "
                    f"{np.round(schedule.start, 1).tolist()}°: move it there first "
                    "(backend.move_to(schedule.start)), or plan from where it is."
                )
        self.reset(schedule.start)
        edges = np.round(np.append(schedule.t, schedule.duration) * 1000).astype(int)
        rows = [(int(b - a), [int(x) for x in row]) for a, b, row in zip(edges[:-1], edges[1:], schedule.pwm) if b > a]
        limit = (schedule.duration + 3.0) if timeout is None else float(timeout)
        deadline = time.monotonic() + limit
        self._done = False
        # A cyclic garbage collection can pause Python for longer than the relay's watchdog
        # period: none runs while the robot plays (objects are still freed as usual).
        collecting = gc.isenabled()
        gc.disable()
        try:
            self._play(rows, final_stop, deadline, limit)
        finally:
            if collecting:
                gc.enable()
        self._raise_fault("run")
        self.wait(settle)
        return self.recording(goal=schedule.goal, mode="schedule on the relay")

    def _play(self, rows, final_stop: bool, deadline: float, limit: float) -> None:
        self._stream(rows, final_stop, deadline, limit)
        while not self._done:
            self._raise_fault("run")
            if time.monotonic() >= deadline:
                self._realtime_stop()
                status = self._status_seen
                said = f" (its last status: {status.state}, {status.buffered} setpoints buffered)" if status else ""
                raise RelayError(f"the relay did not report DONE within {limit:g} s of the start{said}: morolab stopped "
                                 "every servo. Is the relay still connected?", self._partial())
            if time.monotonic() - self._last_sent >= HEARTBEAT_S:
                self._write(b"?")
            self._replies(HEARTBEAT_S)

    def _frames(self, rows: list[tuple[int, list[int]]], final_stop: bool) -> tuple[list[tuple[str, bytes]], int]:
        """The frames that play ``rows``: the setpoints with GO among them, and END; and where in
        the command log this schedule's commands start."""
        t_row = 0.0
        frames: list[tuple[str, bytes]] = []
        # GO once 200 ms are buffered (or the buffer is nearly full, or the rows end): a host
        # that stalls briefly then never lets the buffer run dry.
        go_at = min(len(rows) - 1, 27, int(np.searchsorted(np.cumsum([ms for ms, _ in rows]), 200))) if rows else -1
        for i, (ms, pwm) in enumerate(rows):
            frames.append(("SP", proto.encode(f"SP {(self._seq + i) % 65536} {ms} " + " ".join(map(str, pwm)))))
            self._commands.append((t_row, pwm))
            t_row += ms / 1000.0
            if i == go_at:
                frames.append(("GO", proto.encode("GO")))
        if not rows:
            frames.append(("GO", proto.encode("GO")))
        if final_stop:
            frames.append(("END", proto.encode("END")))
        self._seq = (self._seq + len(rows)) % 65536
        return frames, len(self._commands) - len(rows)

    def _stream(self, rows: list[tuple[int, list[int]]], final_stop: bool, deadline: float, limit: float) -> None:
        """Send the setpoints, GO and END with a window of frames in flight."""
        window = self._window if self._window is not None else max(64, self.rx_buffer)
        in_flight: deque[tuple[str, int]] = deque()  # (command, frame bytes) awaiting replies
        free = None  # setpoints the relay can take, from its last OK SP, minus those in flight
        frames, shift_commands = self._frames(rows, final_stop)
        sent = 0
        while sent < len(frames) or in_flight:
            self._raise_fault("run")
            if time.monotonic() >= deadline:
                self._realtime_stop()
                raise RelayError(f"the relay did not take the schedule within {limit:g} s (its buffer stayed full): "
                                 "morolab stopped every servo. Is the relay still playing?", self._partial())
            progressed = False
            while sent < len(frames):
                what, frame = frames[sent]
                bytes_in_flight = sum(n for _, n in in_flight)
                sps_in_flight = sum(1 for c, _ in in_flight if c == "SP")
                if in_flight and bytes_in_flight + len(frame) > window:
                    break
                if what == "SP" and free is not None and free - sps_in_flight <= 0:
                    break
                if what == "SP" and free is None and sps_in_flight >= 1:
                    break  # the first reply tells how much room there is
                self._write(frame)
                in_flight.append((what, len(frame)))
                sent += 1
                progressed = True
            if not progressed and time.monotonic() - self._last_sent >= HEARTBEAT_S:
                self._write(b"?")  # the buffer is full: keep the watchdog fed while it drains
            for reply in self._replies(0.002 if progressed else HEARTBEAT_S):
                if not in_flight:
                    self._events_text.append(f"unexpected {str(reply)!r}")
                    continue
                what, _ = in_flight.popleft()
                if reply.kind == "ERR":
                    self._realtime_stop()
                    raise RelayError(self._explain(reply, what) + " morolab stopped every servo.", self._partial(), reply)
                if what == "SP":
                    free = int(reply.words[2]) if len(reply.words) > 2 and reply.words[2].isdigit() else 0
                    self._status_seen = None  # a status sent before this reply is older than it
                elif what == "GO":
                    self._t_go = time.monotonic() - self._t0
                    for k in range(shift_commands, len(self._commands)):
                        t, pwm = self._commands[k]
                        self._commands[k] = (self._t_go + t, pwm)
            if free is not None and free <= 0 and self._status_seen is not None and not any(c == "SP" for c, _ in in_flight):
                free = self._status_seen.free
                self._status_seen = None

    # ---- on-board tracking -----------------------------------------------------------------
    def track(self, program, *, start=None, settle: float = 0.3, mode: str = "on-board closed loop", line=None,
              timeout: float | None = None) -> Recording:
        """Let the relay track ``program`` on board (an :class:`~morolab.control.onboard.BoardProgram`,
        which :class:`~morolab.OnBoardLoop` builds): upload each joint's motor model and the
        segments, RUN, and record until DONE. The relay reads the servos every 10 ms and sets
        the PWMs itself; the host only keeps the watchdog fed. ``start`` (°): where the plan
        starts; a robot standing more than 3° away is refused."""
        self._check_track(program)
        self._raise_fault("track")
        self.stop()
        if start is not None:
            here = self.angles()
            off = np.abs(here - np.asarray(start, dtype=float))
            if (off > 3.0).any():
                raise RelayError(f"the robot stands at {here.tolist()}° but the plan starts at "
                                 f"{np.round(np.asarray(start, dtype=float), 1).tolist()}°: move it there first "
                                 "(backend.move_to(start)), or plan from where it is.")
        self.reset(start)
        for body in program.frames():
            self._command(body, body.split()[0])
        limit = 3.0 * program.duration + 6.0 if timeout is None else float(timeout)
        deadline = time.monotonic() + limit
        self._done = False
        collecting = gc.isenabled()
        gc.disable()  # no collection may silence the host for the watchdog's period
        try:
            self._command("RUN " + " ".join(str(int(m)) for m in program.mono_ms), "RUN")
            self._t_go = time.monotonic() - self._t0
            self._commands.append((self.now(), [0] * self.joints))
            while not self._done:
                self._raise_fault("track")
                if time.monotonic() >= deadline:
                    self._realtime_stop()
                    raise RelayError(f"the relay did not report DONE within {limit:g} s of RUN: morolab stopped every "
                                     "servo. Is the relay still connected?", self._partial())
                if time.monotonic() - self._last_sent >= HEARTBEAT_S:
                    self._write(b"?")
                self._replies(HEARTBEAT_S)
        finally:
            if collecting:
                gc.enable()
        self.wait(settle)
        extra = {"line": line} if line is not None else {}
        return self.recording(goal=program.goal, mode=mode, **extra)

    def _check_track(self, program) -> None:
        """A program the relay can take: its segment count, and motor models on the relay's line."""
        try:
            segments, models, joints = len(program.durations_ms), program.models, program.joints
        except AttributeError:
            raise InvalidInputError(f"track() takes an BoardProgram (ml.OnBoardLoop().program(...)), got {type(program).__name__}.") from None
        if joints != self.joints:
            raise InvalidInputError(f"the program drives {joints} joints, the relay {self.joints}.")
        if segments > proto.TRACK_SEGMENTS:
            raise InvalidInputError(f"the program has {segments} segments; the relay holds {proto.TRACK_SEGMENTS} per move: "
                                    "use fewer via points, or split the move.")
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
        if not self._telemetry:
            t = np.array([0.0])
            q = np.zeros((1, self.joints))
        else:
            order = sorted(range(len(self._telemetry)), key=lambda i: self._telemetry[i][0])
            t = np.array([self._telemetry[i][0] for i in order])
            q = np.array([self._telemetry[i][1] for i in order], dtype=float)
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
        notes = tuple(self._events_text) + tuple(extra.pop("notes", ()))
        return Recording(t, pwm, q, q.astype(int), v, tcp, detect_events(t, v), robot=self.robot, notes=notes, **extra)
