"""The framed serial link to the relay (``arduino/PROTOCOL.md`` "Frames", "Flow control"): frames
out, replies in, the unsolicited frames (telemetry, estimates, faults, status, DONE, STOPPED)
noted as they arrive, and the window of command frames in flight counted against the relay's
receive buffer.

>>> w = Window(128)
>>> w.fits(40), w.sent("SP", 40), w.fits(100)
(True, None, False)
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable

from ..errors import MorolabError
from ..recording import Recording
from . import messages
from . import protocol as proto
from .protocol import Code

__all__ = ["RelayError", "RelayLink", "Window", "HEARTBEAT_S", "READ_CYCLE_MIDDLE_MS", "pwm_delay_ms"]

#: The host speaks at least this often (s) while the robot plays: the relay's heartbeat
#: watchdog stops every servo after 100 ms of silence (PROTOCOL.md "Safety").
HEARTBEAT_S = 0.025

#: A telemetry frame is stamped when its read cycle's first request goes out (after any PWMs written
#: first); its angles are read over the next 5 ms (three servos, about 1.7 ms each): the recording
#: puts them in the middle.
READ_CYCLE_MIDDLE_MS = 3

#: Where on the bus each joint's reading and PWM really fall (ms), for the learning that needs
#: them to the millisecond (self-calibration; PROTOCOL.md "Servo bus"): the read cycle asks servo
#: 1, 2, ... in turn, joint j's angle read READ_FIRST_MS + j * READ_EACH_MS after the frame's stamp
#: (a 7-byte request and a 9-byte reply at 115200 baud, with the turnarounds); a schedule's PWM
#: change is written servo by servo from its time, joint j's WRITE_FIRST_MS + j * WRITE_EACH_MS
#: later (a 9-byte frame and its 4-byte ACK). Measured on the emulated bus
#: (tests/test_firmware_plans.py holds the firmware to them); a real servo's own reply latency is
#: assumed small beside them.
READ_FIRST_MS, READ_EACH_MS = 1.0, 2.0
WRITE_FIRST_MS, WRITE_EACH_MS = 1.8, 1.6


def pwm_delay_ms(joint: int) -> float:
    """How much later than its time (ms) a schedule's PWM change reaches ``joint``'s servo, on
    the time axis of the relay's recordings (where each reading sits at READ_CYCLE_MIDDLE_MS).

    >>> [round(pwm_delay_ms(j), 1) for j in range(3)]
    [3.8, 3.4, 3.0]
    """
    written = WRITE_FIRST_MS + joint * WRITE_EACH_MS
    read = READ_FIRST_MS + joint * READ_EACH_MS
    return written - read + READ_CYCLE_MIDDLE_MS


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


class Window:
    """Command frames in flight: their bytes must fit the relay's receive buffer (GRBL's character
    counting). ``sent`` adds a frame, ``answered`` takes the oldest off at its reply."""

    def __init__(self, size: int):
        self.size = int(size)
        self.frames: deque[tuple[str, int]] = deque()

    def fits(self, length: int) -> bool:
        return not self.frames or sum(n for _, n in self.frames) + length <= self.size

    def sent(self, what: str, length: int) -> None:
        self.frames.append((what, int(length)))

    def answered(self) -> str:
        return self.frames.popleft()[0]

    def count(self, what: str) -> int:
        return sum(1 for w, _ in self.frames if w == what)

    def __len__(self) -> int:
        return len(self.frames)


class RelayLink:
    """One connection to the relay: ``serial`` (a pyserial port), named ``port``. ``partial``
    gives the recording so far, for the errors; ``limits`` (set after the handshake) word them."""

    def __init__(self, serial_port, port: str, partial: Callable[[], Recording | None]):
        self.serial, self.port, self.partial = serial_port, port, partial
        self.closed = False
        self.limits: list[tuple[int, int]] = []
        self.joints = 0
        self.stop_bytes = 0  # '!' sent since HELLO (mod 256): a PWM frame carries it
        self.last_sent = 0.0
        self.lines = proto.LineReader()
        self.faults: list[proto.Reply] = []
        self.new_recording()
        self.status: proto.Status | None = None
        self.status_error: proto.FrameError | None = None
        self.done = self.stopped = False
        self.pwm_in_flight = 0
        self.telemetry_heard = 0.0

    def new_recording(self) -> None:
        """Start a new recording: the telemetry, estimates and events so far are dropped, and the
        host's clock starts again."""
        self.telemetry: list[tuple[float, list[int]]] = []
        self.estimates: list[tuple[float, list[float], int]] = []
        self.events: list[str] = []
        self.t0 = time.monotonic()
        self.t_go: float | None = None  # host time of the GO (RUN, PWM) whose board clock stamps the telemetry

    # ---- bytes out --------------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        import serial

        if self.closed:
            raise RelayError(f"the connection to {self.port} is closed: open a new RelayBackend.")
        try:
            self.serial.write(data)
        except (serial.SerialException, OSError) as err:
            raise RelayError(f"lost the connection to {self.port}: {err}", self.partial()) from None
        self.last_sent = time.monotonic()

    def realtime_stop(self) -> None:
        """The real-time stop byte; the relay counts them, and a PWM carries the count."""
        self.write(b"!")
        self.stop_bytes = (self.stop_bytes + 1) % 256

    def keep_alive(self) -> None:
        """A '?' when the host has been quiet for HEARTBEAT_S: the relay's watchdog stays fed."""
        if time.monotonic() - self.last_sent >= HEARTBEAT_S:
            self.write(b"?")

    # ---- frames in --------------------------------------------------------------------------------
    def read(self, timeout: float) -> tuple[list[proto.Reply], list[bytes]]:
        """Frames (and lines that are not frames) within ``timeout`` s; returns at the first."""
        import serial

        deadline = time.monotonic() + timeout
        out: list[proto.Reply] = []
        noise: list[bytes] = []
        while True:
            try:
                data = self.serial.read(max(1, self.serial.in_waiting))
            except (serial.SerialException, OSError, TypeError) as err:
                raise RelayError(f"lost the connection to {self.port}: {err}", self.partial()) from None
            for line in self.lines.feed(data):
                try:
                    reply = proto.decode(line)
                except proto.FrameError:
                    noise.append(line)  # e.g. the bootloader's bytes after a reset
                    continue
                if not self.note(reply):
                    out.append(reply)
            if out or noise or time.monotonic() >= deadline:
                return out, noise

    def replies(self, timeout: float) -> list[proto.Reply]:
        return self.read(timeout)[0]

    def note(self, reply: proto.Reply) -> bool:
        """Takes in the unsolicited frames (T, E, FAULT, WARN, S, DONE, STOPPED, and the replies to
        PWM frames sent without waiting); True when it was one."""
        if self.pwm_in_flight and (reply.kind == "ERR" or (reply.kind == "OK" and reply.words[:1] == ("PWM",))):
            self.pwm_in_flight -= 1
            latched = any(f.kind == "FAULT" for f in self.faults)
            if reply.kind == "ERR" and not (reply.code is Code.ERR_BUSY and latched):
                self.faults.append(reply)  # a refused PWM: the next call raises, saying why
            return True  # (refused because a fault is latched: the fault is the reason to give)
        taker = {"T": self._telemetry_frame, "E": self._estimate_frame, "FAULT": self._fault_frame,
                 "WARN": self._fault_frame, "S": self._status_frame}.get(reply.kind)
        if taker is not None:
            taker(reply)
            return True
        if reply.kind in ("DONE", "STOPPED"):
            self.done = self.done or reply.kind == "DONE"
            self.stopped = self.stopped or reply.kind == "STOPPED"
            return True
        return False

    def _telemetry_frame(self, reply: proto.Reply) -> None:
        values = reply.ints
        self.telemetry_heard = time.monotonic()
        if len(values) == self.joints + 1:
            if self.t_go is not None:  # the angles were read during the cycle the frame stamps
                t = self.t_go + (values[0] + READ_CYCLE_MIDDLE_MS) / 1000.0
            else:
                t = time.monotonic() - self.t0
            self.telemetry.append((t, values[1:]))

    def _estimate_frame(self, reply: proto.Reply) -> None:
        values = reply.ints
        if len(values) == self.joints + 2 and self.t_go is not None:
            self.estimates.append((self.t_go + values[0] / 1000.0, [x / 100.0 for x in values[1:-1]], values[-1]))

    def _fault_frame(self, reply: proto.Reply) -> None:
        self.events.append(str(reply))
        if reply.kind == "FAULT":
            self.faults.append(reply)

    def _status_frame(self, reply: proto.Reply) -> None:
        try:
            self.status = proto.Status.parse(reply)
        except proto.FrameError as err:
            self.status_error = err

    # ---- commands ---------------------------------------------------------------------------------
    def explain(self, reply: proto.Reply, what: str) -> str:
        return messages.explain(reply, what, self.limits)

    def raise_fault(self, during: str) -> None:
        """Raise the latest fault (or refusal of a PWM sent without waiting), if any."""
        if self.faults:
            reply = self.faults[-1]
            raise RelayError(f"{self.explain(reply, during)} (during {during})", self.partial(), reply)

    def command(self, body: str, expect: str, timeout: float = 1.0) -> proto.Reply:
        """Send one command frame and wait for its reply (the other frames are noted)."""
        what = body.split()[0]
        self.write(proto.encode(body))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for reply in self.replies(deadline - time.monotonic()):
                if reply.kind == "OK" and reply.words[:1] == (expect,):
                    return reply
                if reply.kind == "ERR":
                    self.raise_fault(what)  # a fault refuses the command: say the fault
                    raise RelayError(self.explain(reply, what), self.partial(), reply)
                self.events.append(f"unexpected {str(reply)!r} while waiting for OK {expect}")
        raise RelayError(f"no answer to {what} from {self.port} within {timeout:g} s: is the relay still connected "
                         "and running?", self.partial())

    def status_report(self, timeout: float = 1.0) -> proto.Status:
        """The relay's answer to '?'."""
        self.status = None
        self.status_error = None
        self.write(b"?")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.replies(0.05)
            if self.status_error is not None:
                raise RelayError(f"{self.status_error} Is the firmware the one from this morolab?", self.partial())
            if self.status is not None:
                return self.status
        raise RelayError(f"no status report from {self.port} within {timeout:g} s: is the relay still connected?",
                         self.partial())

    def stop(self, timeout: float = 1.0) -> None:
        """The real-time stop, and its STOPPED: every servo PWM 0, the buffers cleared, a fault
        cleared (but a JUMP, which needs a new handshake)."""
        self.stopped = False
        self.realtime_stop()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.replies(0.05)
            if self.stopped:
                self.faults = [f for f in self.faults if f.code is Code.FAULT_JUMP]
                return
        raise RelayError(f"no answer to the stop from {self.port} within {timeout:g} s: is the relay still connected?",
                         self.partial())

    # ---- the handshake ----------------------------------------------------------------------------
    def handshake(self, timeout: float) -> proto.Hello:
        """HELLO until the relay answers (the Mega restarts when its port opens): its Hello."""
        deadline = time.monotonic() + timeout
        heard: list[bytes] = []
        while time.monotonic() < deadline:
            self.write(proto.encode("HELLO"))
            tried = time.monotonic()
            while time.monotonic() - tried < 0.5 and time.monotonic() < deadline:
                replies, noise = self.read(0.1)
                heard.extend(n for n in noise if n.strip())
                for reply in replies:
                    hello = self._hello_reply(reply)
                    if hello is not None:
                        return hello
                    heard.append(str(reply).encode())
        if heard:
            text = b" | ".join(h.strip() for h in heard[:3]).decode("ascii", errors="replace")
            raise RelayError(f"no handshake from {self.port} within {timeout:g} s: it answered {text[:120]!r}; "
                             f"{messages.who_answered(text)}. Upload arduino/morolab_relay to the board (see README), "
                             "or check the port.")
        raise RelayError(
            f"no handshake from {self.port} within {timeout:g} s: nothing answered. Is the morolab relay "
            "firmware uploaded (arduino/morolab_relay, see README), and is this the board's port?"
        )

    def _hello_reply(self, reply: proto.Reply) -> proto.Hello | None:
        """The Hello in ``reply``; a RelayError for a busy relay or another protocol; None for other frames."""
        if reply.kind == "ERR" and reply.code is Code.ERR_BUSY:
            state = reply.words[1] if len(reply.words) > 1 else "busy"
            self.realtime_stop()
            raise RelayError(
                f"the relay on {self.port} was in state {state} when morolab connected: another "
                "program (or an earlier run) was driving the robot. morolab sent the real-time "
                "stop, so every servo got PWM 0; open the RelayBackend again to use it.",
                reply=reply,
            )
        if not (reply.kind == "OK" and reply.words[:1] == ("HELLO",)):
            return None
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
        self.stop_bytes = 0
        self.joints = hello.servos
        return hello
