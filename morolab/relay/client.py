"""The pyserial client of the Arduino Mega relay: a Backend that plays Schedules on real servos.

>>> RelayBackend.__mro__[1].__name__
'Backend'
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..backend import Backend
from ..recording import Recording, detect_events
from ..robots import robot as get_robot
from ..errors import InvalidInputError, MorolabError
from . import protocol as proto

__all__ = ["RelayBackend", "RelayError", "find_port", "MEGA_USB_IDS"]

#: USB (vendor, product) ids of Arduino Mega 2560 boards and the usual clones' USB chips.
MEGA_USB_IDS = {
    (0x2341, 0x0010): "Arduino Mega 2560",
    (0x2341, 0x0042): "Arduino Mega 2560 R3",
    (0x2A03, 0x0010): "Arduino Mega 2560 (arduino.org)",
    (0x2A03, 0x0042): "Arduino Mega 2560 R3 (arduino.org)",
    (0x1A86, 0x7523): "CH340 USB serial (Mega clone)",
    (0x0403, 0x6001): "FTDI USB serial (Mega clone)",
}


class RelayError(MorolabError):
    """The relay cannot be reached or answered wrongly; ``recording`` keeps what was recorded."""

    def __init__(self, message: str, recording: Recording | None = None):
        super().__init__(message)
        self.recording = recording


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


class RelayBackend(Backend):
    """Play plans on a real morobot through the relay firmware (``arduino/morolab_relay``).

    ``port`` None finds the Mega by its USB ids. ``robot`` gives the TCP path of recordings.
    Opening waits for the firmware's handshake (the Mega restarts when its port opens).
    """

    def __init__(self, port: str | None = None, *, robot="rrr-scara", baudrate: int = 115200,
                 handshake_timeout: float = 5.0, telemetry_ms: int = 20, serial_port=None, owner=None):
        import serial

        self._owner = owner
        self.robot = None if robot is None else get_robot(robot)
        if serial_port is not None:
            self.serial = serial_port
            self.port = getattr(serial_port, "port", "given port")
        else:
            _no_hardware_under_test()
            self.port = port or find_port()
            try:
                self.serial = serial.Serial(self.port, baudrate, timeout=0.05, write_timeout=1.0)
            except PermissionError:
                raise RelayError(
                    f"permission denied on {self.port}: add yourself to the dialout group "
                    "(sudo usermod -aG dialout $USER, then log in again)."
                ) from None
            except (serial.SerialException, OSError) as err:
                text = str(err)
                if "Permission denied" in text or "Errno 13" in text:
                    raise RelayError(
                        f"permission denied on {self.port}: add yourself to the dialout group "
                        "(sudo usermod -aG dialout $USER, then log in again)."
                    ) from None
                raise RelayError(f"cannot open {self.port}: {text}. Is the board connected?") from None
        self._lines = proto.LineReader()
        self._telemetry: list[tuple[float, list[int]]] = []
        self._pending: list[proto.Reply] = []
        self._events_text: list[str] = []
        self._t0 = time.monotonic()
        self._seq = 0
        self._commands: list[tuple[float, list[int]]] = []
        self.joints = self._handshake(handshake_timeout)
        if self.robot is not None and self.robot.joints != self.joints:
            raise RelayError(f"the relay drives {self.joints} servos but the {self.robot.name} has {self.robot.joints}.")
        self._command(f"TEL {int(telemetry_ms)}", "TEL")

    def __repr__(self) -> str:
        return f"RelayBackend({self.port!r}, {self.joints} servos)"

    def close(self) -> None:
        try:
            self.serial.close()
        except Exception:  # pragma: no cover
            pass
        owner, self._owner = getattr(self, "_owner", None), None
        if owner is not None:  # what opened the port for us (the simulated Mega) goes too
            owner.close()

    def is_still(self) -> bool:
        """True when the last two telemetry readings agree and the last command was PWM 0."""
        self._read_replies(0.0)
        if len(self._telemetry) < 2 or (self._commands and any(self._commands[-1][1])):
            return False
        return self._telemetry[-1][1] == self._telemetry[-2][1]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- wire ------------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        import serial

        try:
            self.serial.write(data)
        except (serial.SerialException, OSError) as err:
            raise RelayError(f"lost the connection to {self.port}: {err}", self._partial()) from None

    def _read_replies(self, timeout: float) -> list[proto.Reply]:
        import serial

        deadline = time.monotonic() + timeout
        out: list[proto.Reply] = []
        while True:
            try:
                data = self.serial.read(max(1, self.serial.in_waiting))
            except (serial.SerialException, OSError) as err:
                raise RelayError(f"lost the connection to {self.port}: {err}", self._partial()) from None
            for line in self._lines.feed(data):
                try:
                    reply = proto.decode(line)
                except proto.FrameError:
                    continue  # noise (e.g. the bootloader's bytes after a reset)
                if reply.kind == "T":
                    values = reply.ints
                    self._telemetry.append((time.monotonic() - self._t0, values[1:]))
                else:
                    if reply.kind == "ERR" and reply.words and reply.words[0] in ("UNDERRUN", "TIMEOUT", "LIMIT", "SERVO"):
                        self._events_text.append(" ".join(reply.words))
                    out.append(reply)
            if out or time.monotonic() >= deadline:
                return out

    def _command(self, body: str, expect: str, timeout: float = 1.0) -> proto.Reply:
        self._write(proto.encode(body))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for reply in self._read_replies(deadline - time.monotonic()):
                if reply.kind == "OK" and reply.words and reply.words[0] == expect:
                    return reply
                if reply.kind == "ERR" and reply.words and reply.words[0] in ("UNDERRUN", "TIMEOUT", "LIMIT", "SERVO"):
                    self._pending.append(reply)
                    continue
                if reply.kind == "ERR":
                    raise RelayError(f"the relay refused {body.split()[0]}: {' '.join(reply.words)}", self._partial())
                self._pending.append(reply)
        raise RelayError(f"no answer to {body.split()[0]} from {self.port} within {timeout:g} s: is the relay running?", self._partial())

    def _handshake(self, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._write(proto.encode("HELLO"))
            for reply in self._read_replies(0.5):
                if reply.kind == "OK" and reply.words[:1] == ("HELLO",):
                    name, version, servos = (reply.words + ("", "", ""))[1:4]
                    if name != proto.FIRMWARE or version != str(proto.VERSION):
                        raise RelayError(
                            f"{self.port} runs firmware {name!r} protocol {version!r}; morolab needs "
                            f"{proto.FIRMWARE!r} protocol {proto.VERSION}: upload arduino/morolab_relay (see README)."
                        )
                    self._seq = 0
                    return int(servos)
        raise RelayError(
            f"no handshake from {self.port} within {timeout:g} s: is the morolab relay firmware "
            "uploaded (arduino/morolab_relay, see README)?"
        )

    # ---- Backend primitives ----------------------------------------------------------------
    def now(self) -> float:
        return time.monotonic() - self._t0

    def angles(self) -> np.ndarray:
        reply = self._command("READ", "READ")
        return np.array(reply.ints, dtype=int)

    def reset(self, q) -> None:
        """A real robot cannot be put anywhere: start a new recording where it stands."""
        self._telemetry = []
        self._events_text = []
        self._commands = []
        self._t0 = time.monotonic()

    def send(self, pwm) -> None:
        """Run at these PWMs now (clears the buffer with a real-time stop first)."""
        p = [int(x) for x in np.asarray(pwm).reshape(-1)]
        self.stop()
        self._commands.append((self.now(), p))
        if any(p):
            for _ in range(2):
                self._setpoint(1000, p)
            self._command("GO", "GO")

    def stop(self) -> None:
        """The real-time stop: every servo PWM 0 now, the buffer cleared."""
        self._write(b"!")
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            for reply in self._read_replies(0.2):
                if reply.kind == "STOPPED":
                    self._seq = 0
                    self._commands.append((self.now(), [0] * self.joints))
                    return
        raise RelayError(f"no answer to the stop from {self.port}", self._partial())

    def move_to(self, q, speed_rpm: float = 25.0) -> None:
        a = [int(round(x)) for x in np.asarray(q, dtype=float).reshape(-1)]
        self._command("MOVE " + " ".join(map(str, a)) + f" {int(round(speed_rpm))}", "MOVE")

    def wait(self, seconds: float) -> None:
        end = time.monotonic() + max(0.0, seconds)
        while time.monotonic() < end:
            self._pending.extend(self._read_replies(min(0.05, max(0.0, end - time.monotonic()))))

    def _setpoint(self, ms: int, pwm: list[int]) -> int:
        reply = self._command(f"SP {self._seq} {ms} " + " ".join(map(str, pwm)), "SP")
        self._seq = (self._seq + 1) % 65536
        return int(reply.words[2]) if len(reply.words) > 2 else 0

    # ---- playing a schedule ----------------------------------------------------------------
    def run(self, schedule, *, settle: float = 0.5, final_stop: bool = True) -> Recording:
        """Stream ``schedule`` into the relay's buffer and record the telemetry until DONE."""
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
        started = False
        free = 1
        for i, (ms, pwm) in enumerate(rows):
            while free <= 0:
                self._pending.extend(self._read_replies(0.01))
                free = int(self._status()[2])
            free = self._setpoint(ms, pwm)
            self._commands.append((self.now(), pwm))
            if not started and (i >= 3 or i == len(rows) - 1):
                self._command("GO", "GO")
                started = True
        if final_stop:
            self._command("END", "END")
        deadline = time.monotonic() + schedule.duration + 2.0
        done = False
        while time.monotonic() < deadline and not done:
            for reply in self._read_replies(0.05):
                done = done or reply.kind == "DONE"
        self.wait(settle)
        return self.recording(goal=schedule.goal, mode="schedule on the relay")

    def _status(self) -> tuple[str, ...]:
        self._write(b"?")
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            for reply in self._read_replies(0.2):
                if reply.kind == "S":
                    return reply.words
                self._pending.append(reply)
        raise RelayError(f"no status report from {self.port}", self._partial())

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
            t = np.array([x[0] for x in self._telemetry])
            q = np.array([x[1] for x in self._telemetry], dtype=float)
        v = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
        pwm = np.zeros(q.shape, dtype=int)
        for when, row in self._commands:
            pwm[t >= when] = row
        tcp = None
        if self.robot is not None:
            with np.errstate(invalid="ignore"):
                tcp = self.robot.fk(q, check=False)
        notes = tuple(self._events_text) + tuple(extra.pop("notes", ()))
        return Recording(t, pwm, q, q.astype(int), v, tcp, detect_events(t, v), robot=self.robot, notes=notes, **extra)
