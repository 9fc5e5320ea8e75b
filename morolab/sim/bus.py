"""Smart Servos on a serial port: the Makeblock bus protocol, answered by the simulator's servos.

:class:`ServoBusEmulator` opens a port (a pty, or a USB-serial adapter wired to a relay's bus
pins), acknowledges every set-command as real servos do, answers angle reads, and moves its
joints with the same :class:`~morolab.sim.servo.ServoDynamics` the in-process simulator uses,
on the wall clock. So
the relay firmware can be tried against servos that behave like the simulated robot. (The
firmware tests use the simavr harness's own emulation, in simulated time: wall-clock Python is
too slow to show the bus's limit.)
"""

from __future__ import annotations

import threading
import time

from ..errors import InvalidInputError
from . import makeblock as mb
from .sim_backend import SimBackend

__all__ = ["ServoBusEmulator"]


class ServoBusEmulator:
    """Simulated Smart Servos with bus ids 1..n on ``port``.

    ``robot`` (or ``joints``), ``seed`` and ``start`` (joint angles, °) set up the simulator;
    ``silent`` lists bus ids that never answer (to test the relay's timeouts).
    Use as a context manager, or call :meth:`start` and :meth:`stop`.
    """

    def __init__(self, port, *, robot="rrr-scara", joints=None, seed: int | None = 0, start=None,
                 baudrate: int = 115200, silent=()):
        import serial

        self.sim = SimBackend(robot, seed=seed, joints=joints)
        if start is not None:
            self.sim.reset(start)
        if isinstance(port, str):
            try:
                self.serial = serial.Serial(port, baudrate, timeout=0.001)  # wake on the first byte
            except serial.SerialException as err:
                raise InvalidInputError(f"cannot open the servo bus port {port!r}: {err}") from None
        else:
            self.serial = port
        self.silent = set(silent)
        self.reader = mb.FrameReader()
        self.frames: list[mb.Frame] = []  # every frame received, for tests
        self.frame_times: list[float] = []  # when each arrived (s on the emulator's clock)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running = False
        self._t0 = 0.0
        self.error: BaseException | None = None

    # ---- life cycle ------------------------------------------------------------------------
    def start(self) -> "ServoBusEmulator":
        self._t0 = time.monotonic() - self.sim.now()
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="servo-bus", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self.serial.close()
        except Exception:  # pragma: no cover - closing a pty whose other end is gone
            pass

    def __enter__(self) -> "ServoBusEmulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ---- what the tests look at ------------------------------------------------------------
    def recording(self):
        """The simulator's Recording so far (the servos' true motion)."""
        with self._lock:
            return self.sim.recording()

    def angles(self):
        with self._lock:
            return self.sim.angles()

    def pwm_frames(self, *, with_times: bool = False) -> list[tuple]:
        """(bus id, PWM) of every PWM command received, in order (with ``with_times``:
        (time s, bus id, PWM))."""
        out = []
        for t, f in zip(self.frame_times, self.frames):
            if f.command == mb.CMD_PWM and len(f.payload) >= 4:
                item = (f.device, mb.unpack_short(f.payload[1:4]))
                out.append((t, *item) if with_times else item)
        return out

    def now(self) -> float:
        """The emulator's clock (s since it started), the time base of frame_times."""
        return time.monotonic() - self._t0

    # ---- the loop --------------------------------------------------------------------------
    def _advance(self) -> None:
        lag = (time.monotonic() - self._t0) - self.sim.now()
        if lag >= self.sim.dt:
            self.sim.wait(lag - lag % self.sim.dt)

    def _loop(self) -> None:
        try:
            waiting = hasattr(self.serial, "in_waiting")
            while self._running:
                data = self.serial.read(max(1, self.serial.in_waiting)) if waiting else self.serial.read(256)
                with self._lock:
                    self._advance()
                    for f in self.reader.feed(data):
                        self.frames.append(f)
                        self.frame_times.append(self.sim.now())
                        reply = self._answer(f)
                        if reply:
                            self.serial.write(reply)
                if not data and not waiting:
                    time.sleep(0.0005)
        except Exception as err:  # pragma: no cover - reported to the test that owns us
            if self._running:
                self.error = err

    def _answer(self, f: mb.Frame) -> bytes:
        joints = self.sim.joints
        if f.service == mb.SERVICE_ASSIGN_ID and f.device == mb.BROADCAST:
            return b"".join(mb.frame(j, mb.SERVICE_ASSIGN_ID, bytes([j])) for j in range(1, joints + 1) if j not in self.silent)
        if not 1 <= f.device <= joints or f.device in self.silent:
            return b""
        j = f.device - 1
        if f.service != mb.SERVICE_SERVO or not f.payload:
            return mb.ack(f.device, 0x12)  # wrong service
        cmd = f.command
        if cmd == mb.CMD_PWM and len(f.payload) >= 4:
            pwm = mb.unpack_short(f.payload[1:4])
            self.sim.send_joint(j, max(-255, min(255, pwm)))
            return mb.ack(f.device)
        if cmd == mb.CMD_MOVE_TO and len(f.payload) >= 8:
            angle = mb.unpack_long(f.payload[1:6])
            rpm = f.payload[6] | (f.payload[7] << 7)
            self.sim.move_joint(j, float(angle), max(1, rpm))
            return mb.ack(f.device)
        if cmd == mb.CMD_READ_ANGLE:
            return mb.angle_reply(f.device, int(self.sim.angles()[j]))
        if cmd in (mb.CMD_SET_ZERO, mb.CMD_BRAKE, mb.CMD_HANDSHAKE, mb.CMD_INIT_ANGLE):
            if cmd == mb.CMD_INIT_ANGLE:
                self.sim.move_joint(j, 0.0, 15)
            return mb.ack(f.device)
        return mb.ack(f.device, 0x11)  # error: a command we do not know
