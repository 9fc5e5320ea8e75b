"""The relay firmware running in simavr, with emulated Smart Servos on its servo bus: the whole
path to a real morobot without a board (for tests, benchmarks, and trying the relay out).

The harness (``arduino/sim/``: ``relay_sim.c`` the simavr glue, ``sim_bus.c`` the servo bus,
``sim_servo.c`` the servos) runs the real firmware on a simulated ATmega2560, bridges its USB port
(UART0) to a pty that pyserial opens, and answers its servo bus (UART2) itself, in simulated time,
with servos that step the same model as :class:`morolab.SimBackend` (``tests/test_firmware.py``
holds the two to each other). Every bus frame, host byte and reply comes back stamped with the
simulated time, so timing claims do not depend on a busy machine. It injects the faults a lab
meets (:meth:`SimulatedMega.offset`, :meth:`~SimulatedMega.stick`, :meth:`~SimulatedMega.lag`,
:meth:`~SimulatedMega.glitch`, :meth:`~SimulatedMega.block`, :meth:`~SimulatedMega.reverse`,
:meth:`~SimulatedMega.drift`, :meth:`~SimulatedMega.scale`, :meth:`~SimulatedMega.noise`,
:meth:`~SimulatedMega.corrupt`, :meth:`~SimulatedMega.lose`) and reports the firmware's stack
(:meth:`~SimulatedMega.stack`); :meth:`~SimulatedMega.reset` starts a running one afresh.

Needs the firmware and harness built by ``script/firmware`` (Debian packages gcc-avr, avr-libc,
arduino-core-avr, simavr, libsimavr-dev, libsimavr-examples, libelf-dev, gcc).
"""

from __future__ import annotations

import os
import subprocess
from array import array
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError, MorolabError
from ..readout import ReadoutModel
from . import protocol as proto
from .relay_backend import RelayBackend

__all__ = ["SimulatedMega", "BusLog", "FIRMWARE_ELF", "HARNESS", "SERVO_FIELDS"]

_ROOT = Path(__file__).resolve().parents[2]
FIRMWARE_ELF = _ROOT / "build" / "firmware" / "morolab_relay.elf"
HARNESS = _ROOT / "build" / "sim" / "relay-sim"

#: The servo parameters the harness takes per servo, in its order (the fields of
#: ``morolab.sim.servo.ServoDynamics``; sim_servo.h's SERVO_FIELDS).
SERVO_FIELDS = (
    "pwm_min", "v_min", "slope", "intercept", "knee_pwm", "v_max", "gain",
    "reverse_gain", "tau_driver", "tau_rotor", "tau_coast", "a_max", "coast_decel",
    "stop_decel", "regulator_gain", "arrive_band", "brake_decel", "counts_per_rev",
)


@dataclass(frozen=True)
class Motion:
    """The emulated servos' true angles: ``t`` (s of simulated time), ``q[sample, joint]`` (°)."""

    t: np.ndarray
    q: np.ndarray


class BusLog:
    """What the harness reports, in simulated time (s since the CPU started). Each accessor
    first waits until the harness has reported everything up to now (while it runs)."""

    def __init__(self, joints: int, sync=None) -> None:
        self.joints = joints
        self._sync = sync or (lambda: None)
        self._lock = threading.Lock()
        # Flat arrays, not lists of tuples: thousands of lines a second must not give the
        # garbage collector work (a long collection would silence the host for the watchdog).
        self._pwm_t, self._pwm_dev, self._pwm_value = array("d"), array("i"), array("i")
        self._moves: list[tuple[float, int, int, int]] = []
        self._frames: list[tuple[float, bytes]] = []
        self._host_in_t, self._host_in_byte = array("d"), array("i")
        self._host_out: list[tuple[float, str]] = []
        self._q_t, self._q = array("d"), array("d")
        self._marks: dict[int, float] = {}
        self._stack: list[tuple[float, int, int]] = []
        self._late: list[tuple[float, str, int, float]] = []
        self._marked = threading.Condition(self._lock)

    def take(self, line: str) -> None:
        """Read one line of the harness's log."""
        self._line(line)

    def forget(self) -> None:
        """Drop everything reported so far (a test starting afresh on a running harness)."""
        self._sync()
        with self._lock:
            logs = (self._pwm_t, self._pwm_dev, self._pwm_value, self._host_in_t, self._host_in_byte, self._q_t,
                    self._q)
            for log in logs:
                del log[:]
            self._moves.clear()
            self._frames.clear()
            self._host_out.clear()
            self._late.clear()

    def wait_for_stack(self, count: int, timeout: float) -> tuple[float, int, int] | None:
        """The ``count``-th stack report (time s, bytes never reached, bytes used), or None."""
        with self._marked:
            if not self._marked.wait_for(lambda: len(self._stack) >= count, timeout):
                return None
            return self._stack[count - 1]

    def stack_reports(self) -> int:
        """How many stack reports the harness has given."""
        with self._lock:
            return len(self._stack)

    def wait_for_mark(self, mark: int, timeout: float) -> float | None:
        """The simulated time (s) at which the harness reached ``mark``, or None after ``timeout`` s."""
        with self._marked:
            if not self._marked.wait_for(lambda: mark in self._marks, timeout):
                return None
            return self._marks[mark]

    def _line(self, line: str) -> None:
        kind, _, rest = line.partition(" ")
        stamp, _, rest = rest.partition(" ")
        try:
            t = int(stamp) / 1e6
        except ValueError:
            return
        with self._lock:
            if kind == "Q":
                self._q_t.append(t)
                self._q.extend(float(x) for x in rest.split())
            elif kind == "P":
                dev, pwm = rest.split()
                self._pwm_t.append(t)
                self._pwm_dev.append(int(dev))
                self._pwm_value.append(int(pwm))
            elif kind == "H":
                self._host_in_t.append(t)
                self._host_in_byte.append(int(rest, 16))
            elif kind == "O":
                self._host_out.append((t, rest))
            elif kind == "M":
                dev, angle, rpm = rest.split()
                self._moves.append((t, int(dev), int(angle), int(rpm)))
            elif kind == "F":
                self._frames.append((t, bytes.fromhex(rest)))
            elif kind == "K":
                self._marks[int(rest)] = t
                self._marked.notify_all()
            elif kind == "W":
                free, used = rest.split()
                self._stack.append((t, int(free), int(used)))
                self._marked.notify_all()
            elif kind == "L":
                name, dev, late = rest.split()
                self._late.append((t, name, int(dev), int(late) / 1000))

    # ---- what tests and benchmarks look at --------------------------------------------------
    def pwm_frames(self, *, with_times: bool = False) -> list[tuple]:
        """(bus id, PWM) of every PWM frame that reached the bus, in order (with ``with_times``:
        (time s, bus id, PWM))."""
        self._sync()
        with self._lock:
            rows = zip(self._pwm_t, self._pwm_dev, self._pwm_value)
            return [x if with_times else x[1:] for x in rows]

    def moves(self) -> list[tuple[float, int, int, int]]:
        """(time s, bus id, angle, rpm) of every move frame."""
        self._sync()
        with self._lock:
            return list(self._moves)

    def frames(self, *, with_times: bool = False) -> list:
        """Every frame the relay sent on the bus, as bytes (after :meth:`SimulatedMega.log_frames`;
        with ``with_times``: (time s, bytes))."""
        self._sync()
        with self._lock:
            return list(self._frames) if with_times else [f for _, f in self._frames]

    def host_bytes(self, byte: bytes | None = None) -> list[float]:
        """When the relay received each '\\n', '!' and '?' (or only ``byte``) from the host."""
        self._sync()
        with self._lock:
            return [t for t, b in zip(self._host_in_t, self._host_in_byte) if byte is None or b == byte[0]]

    def host_lines(self) -> list[tuple[float, str]]:
        """(time s, text) of every line the relay sent to the host."""
        self._sync()
        with self._lock:
            return list(self._host_out)

    def late_faults(self) -> list[tuple[float, str, int, float]]:
        """(time s, fault, bus id, s late) of every injected fault whose command reached the harness
        after the simulated time it was to act from (a busy machine stalled the test): it acted
        from its arrival (a stuck readout still repeats the reading of its own time)."""
        self._sync()
        with self._lock:
            return list(self._late)

    def recording(self) -> Motion:
        """The servos' true motion so far."""
        self._sync()
        with self._lock:
            if not self._q:
                return Motion(np.zeros(1), np.zeros((1, self.joints)))
            t = np.array(self._q_t)
            return Motion(t, np.array(self._q).reshape(len(t), -1)[:, : self.joints])

    def angles(self) -> np.ndarray:
        return self.recording().q[-1]

    def now(self) -> float:
        """The simulated time now (s), or the last one reported once the harness has stopped."""
        t = self._sync()
        if t is not None:
            return t
        with self._lock:
            return self._q_t[-1] if self._q_t else 0.0


class SimulatedMega:
    """Start the harness on the firmware with emulated servos, open the host port.

    ``robot`` names the robot a :meth:`backend` drives; ``start`` the joints' angles at the start
    (°); ``servos`` one object per servo with the :data:`SERVO_FIELDS` attributes (e.g.
    ``morolab.SimBackend(...).servos``; default: the nominal Smart Servo); ``silent`` bus ids
    that never answer; ``readout_model`` how every servo reads (a :class:`~morolab.ReadoutModel`,
    kept through :meth:`reset` and given to each :meth:`backend`; default the ideal readout, which
    the fault tests assume). ``host`` is the pyserial port a host program would use. Use as a
    context manager.
    """

    def __init__(self, *, robot="rrr-scara", start=None, servos=None, silent=(), joints: int = 3,
                 elf: Path | str | None = None, harness: Path = HARNESS, free_run: bool = False,
                 readout_model: ReadoutModel | None = None):
        import serial

        if readout_model is not None and not isinstance(readout_model, ReadoutModel):
            raise InvalidInputError(f"readout_model must be a morolab.ReadoutModel, got {readout_model!r}.")
        self.readout_model = readout_model

        elf = Path(elf) if elf is not None else Path(os.environ.get("MOROLAB_RELAY_ELF", FIRMWARE_ELF))
        if not elf.exists() or not Path(harness).exists():
            raise MorolabError(f"the firmware or the simavr harness is not built ({elf}, {harness}): "
                               "run script/firmware.")
        self.robot = robot
        args = [str(harness), "--servos", str(joints)]
        if free_run:
            args.append("--free-run")
        if start is not None:
            start = [float(x) for x in np.asarray(start, dtype=float).reshape(-1)]
            if len(start) != joints:
                raise InvalidInputError(f"start needs {joints} joint angles, got {len(start)}.")
            args += ["--start", ",".join(f"{x:.6f}" for x in start)]
        if servos is not None:
            servos = list(servos)
            if len(servos) != joints:
                raise InvalidInputError(f"servos needs {joints} servo models, got {len(servos)}.")
            for s in servos:
                try:
                    args += ["--servo", ",".join(repr(float(getattr(s, f))) for f in SERVO_FIELDS)]
                except AttributeError as err:
                    raise InvalidInputError(f"a servo model needs the fields {', '.join(SERVO_FIELDS)}: "
                                            f"{err}") from None
        args.append(str(elf))
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, bufsize=1, start_new_session=True)
        first = self.proc.stdout.readline().split()
        if len(first) != 2 or first[0] != "UART0":
            err = self.proc.stderr.read() if self.proc.poll() is not None else ""
            self.close()
            raise MorolabError(f"the simavr harness did not give its port (got {first}): {err.strip()}")
        self.port = first[1]
        self.bus = BusLog(joints, self._sync_if_running)
        self._reader_thread = threading.Thread(target=self._read_log, name="relay-sim-log", daemon=True)
        self._reader_thread.start()
        self._drain = threading.Thread(target=self.proc.stderr.read, name="relay-sim-stderr", daemon=True)
        self._drain.start()
        self.host = serial.Serial(self.port, 115200, timeout=0.002)
        self._lines = proto.LineReader()
        self._mark = 0
        for bus_id in silent:
            self.silence(bus_id, 0.0)
        self.joints = joints
        self._apply_readout()
        self._control("start")  # the CPU starts only now that the port is open

    def _apply_readout(self) -> None:
        """Every servo reads as :attr:`readout_model` says (nothing to do for the ideal one): the
        harness ages a reading a fixed number of whole ms and up to the jitter's more (uniform),
        as ReadoutModel.draw does to the ms."""
        m = self.readout_model
        if m is None or m.is_ideal:
            return
        for bus_id in range(1, self.joints + 1):
            self.noise(bus_id, sd=m.sd, age_ms=int(round(m.jitter * 1000)), outliers=m.outliers,
                       fixed_ms=int(round(m.age * 1000)))

    def _read_log(self) -> None:
        try:
            for line in self.proc.stdout:
                self.bus.take(line.rstrip("\n"))
        except (ValueError, OSError):  # the pipe closed under us at close()
            pass

    def _control(self, text: str) -> None:
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def silence(self, bus_id: int, at: float) -> None:
        """From simulated time ``at`` (s) on, servo ``bus_id`` answers nothing."""
        self._control(f"silent {int(bus_id)} {int(round(at * 1000))}")

    def revive(self, bus_id: int, at: float) -> None:
        """From simulated time ``at`` (s) on, servo ``bus_id`` answers again."""
        self._control(f"answer {int(bus_id)} {int(round(at * 1000))}")

    # ---- faults the harness injects (arduino/sim/relay_sim.c "Commands") ---------------------
    def _fault(self, name: str, bus_id: int, at: float, *values, until: float | None = None) -> None:
        words = [name, str(int(bus_id)), str(int(round(at * 1000)))] + [f"{v:g}" for v in values]
        if until is not None:
            words.append(str(int(round(until * 1000))))
        self._control(" ".join(words))

    def glitch(self, bus_id: int, at: float, angle: int) -> None:
        """Servo ``bus_id``'s first angle reading at or after ``at`` (s) says ``angle`` (°), once."""
        self._fault("glitch", bus_id, at, int(angle))

    def offset(self, bus_id: int, at: float, degrees: float, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s readings are ``degrees`` off (a servo that re-zeroed)."""
        self._fault("offset", bus_id, at, float(degrees), until=until)

    def stick(self, bus_id: int, at: float, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s readings repeat the reading it gave at ``at`` (by
        the simulated clock, however late the command reaches the harness)."""
        self._fault("stuck", bus_id, at, until=until)

    def lag(self, bus_id: int, at: float, lag_ms: int, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s readings give its angle ``lag_ms`` ms before."""
        self._fault("lag", bus_id, at, int(lag_ms), until=until)

    def block(self, bus_id: int, at: float, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s shaft is held: the motor pushes, nothing turns."""
        self._fault("block", bus_id, at, until=until)

    def reverse(self, bus_id: int, at: float, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s motor is wired in reverse: a PWM turns it the other way."""
        self._fault("reverse", bus_id, at, until=until)

    def drift(self, bus_id: int, at: float, dps: float, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s readings drift off its true angle at ``dps`` °/s."""
        self._fault("drift", bus_id, at, float(dps), until=until)

    def scale(self, bus_id: int, at: float, k: float, until: float | None = None) -> None:
        """From ``at`` (s), servo ``bus_id``'s readings show ``k`` times its travel since then
        (``k`` < 1: a readout that misses counts)."""
        self._fault("scale", bus_id, at, float(k), until=until)

    def miscount(self, bus_id: int, at: float, forward: float, reverse: float, above_dps: float = 3.0,
                 until: float | None = None) -> None:
        """From ``at`` (s), of servo ``bus_id``'s travel made faster than ``above_dps`` °/s its
        readings show ``forward`` times (turning forward) or ``reverse`` times (back): an encoder
        that miscounts at speed. What it got wrong stays after ``until``."""
        self._fault("miscount", bus_id, at, float(forward), float(reverse), float(above_dps), until=until)

    def noise(self, bus_id: int, sd: float = 0.2, age_ms: int = 30, outliers: float = 0.1, fixed_ms: int = 0) -> None:
        """Honest readout noise on servo ``bus_id``: a normal error of ``sd`` ° before the
        rounding, readings ``fixed_ms`` and up to ``age_ms`` more old (whole ms, uniform), and a
        fraction ``outliers`` of them a degree off."""
        self._control(f"noise {int(bus_id)} {int(round(sd * 1000))} {int(age_ms)} {int(round(outliers * 1000))} "
                      f"{int(fixed_ms)}")

    def corrupt(self, fraction: float) -> None:
        """From now, a ``fraction`` of the servos' replies have one byte replaced by a random one."""
        self._control(f"corrupt {int(round(fraction * 1000))}")

    def lose(self, fraction: float) -> None:
        """From now, a ``fraction`` of the relay's frames to the servos are lost (no answer)."""
        self._control(f"lose {int(round(fraction * 1000))}")

    def reset(self, start=None, *, robot=None) -> None:
        """Start afresh on this running harness (tests that share one booted Mega): no fault
        injected, every servo standing still at ``start`` (° per joint; default where it is), the
        relay stopped ('!') and the log emptied. The next HELLO (``backend()``, ``configure()``)
        makes the relay forget its limits, plan and faults as a fresh boot would."""
        if robot is not None:
            self.robot = robot
        if not self.host.is_open:  # a test that closed its backend closed the port with it
            self.host.open()
        self._control("clear")
        if start is not None:
            for j, q in enumerate(np.asarray(start, dtype=float).reshape(-1), start=1):
                self._control(f"place {j} {q:.6f}")
        self.send(b"!")
        self.replies(0.3, until=lambda r: r.kind == "STOPPED")
        self._apply_readout()  # (placing a servo made it afresh)
        self.replies(0.02)
        self.bus.forget()

    def seed(self, seed: int) -> None:
        """Seed the harness's random source (noise, corruption, loss)."""
        self._control(f"seed {int(seed)}")

    def stack(self, timeout: float = 5.0) -> tuple[int, int]:
        """(bytes of RAM the stack has never reached, bytes it has used at its deepest), so far."""
        count = self.bus.stack_reports() + 1
        self._control("stack")
        got = self.bus.wait_for_stack(count, timeout)
        if got is None:
            raise MorolabError(f"the simavr harness did not report its stack within {timeout:g} s: has it stopped?")
        return got[1], got[2]

    def sync(self, timeout: float = 5.0) -> float:
        """Wait until the harness has reported everything up to now; the simulated time (s)."""
        self._mark += 1
        mark = self._mark
        self._control(f"mark {mark}")
        at = self.bus.wait_for_mark(mark, timeout)
        if at is None:
            raise MorolabError(f"the simavr harness did not answer within {timeout:g} s: has it stopped?")
        return at

    def host_fell_silent(self, since: float = 0.0) -> bool:
        """True when the relay's first fault after ``since`` (simulated s) is a FAULT TIMEOUT the
        host earned: it sent nothing for the watchdog's 100 ms before it (a busy machine can stall
        a test's host that long; the relay was right to stop)."""
        self.sync()
        faults = [(t, text) for t, text in self.bus.host_lines() if t >= since and text.startswith("FAULT")]
        if not faults or not faults[0][1].startswith("FAULT TIMEOUT"):
            return False
        heard = [t for t in self.bus.host_bytes() if t < faults[0][0]]
        return not heard or faults[0][0] - heard[-1] >= 0.099

    def _sync_if_running(self) -> float | None:
        if self.proc.poll() is None and not self.proc.stdin.closed:
            return self.sync()
        return None

    def true_recording(self, recording, *, since=("OK RUN", "OK GO", "OK PWM")):
        """``recording`` (a RelayBackend's, whose angles are the readout) with the emulated
        servos' true motion instead, from the relay's last reply that starts with one of
        ``since`` (RUN, GO or a PWM from rest) on: the angles every 2 ms, their velocity, the
        TCP path and the PWMs the servos got, as the simulator records them."""
        from dataclasses import replace

        from ..recording import detect_events

        motion = self.bus.recording()
        starts = [t for t, text in self.bus.host_lines() if text.startswith(tuple(since))]
        t0 = starts[-1] if starts else 0.0
        keep = motion.t >= t0 - 1e-9
        t, q = motion.t[keep] - t0, motion.q[keep]
        if len(t) < 2:
            raise MorolabError("the harness has not reported the servos' motion for this recording yet.")
        v = np.gradient(q, t, axis=0)
        pwm = np.zeros(q.shape, dtype=int)
        for when, dev, p in self.bus.pwm_frames(with_times=True):
            if dev <= q.shape[1]:
                pwm[t >= when - t0, dev - 1] = p
        tcp = None
        robot = recording.robot
        if robot is not None:
            with np.errstate(invalid="ignore"):
                tcp = robot.fk(q, check=False)
        return replace(recording, t=t, q=q, v=v, pwm=pwm, readout=np.rint(q).astype(int), tcp=tcp,
                       events=detect_events(t, v))

    def log_frames(self, on: bool = True) -> None:
        """Keep every bus frame's bytes (BusLog.frames)."""
        self._control(f"frames {1 if on else 0}")

    def backend(self, **kwargs) -> RelayBackend:
        """A RelayBackend on the host port; with a :attr:`readout_model`, it says so."""
        backend = RelayBackend(serial_port=self.host, robot=self.robot, **kwargs)
        if self.readout_model is not None:
            backend.readout_model = self.readout_model
        return backend

    # raw access, for tests of the wire protocol
    def send(self, data: bytes) -> None:
        self.host.write(data)

    def replies(self, seconds: float = 0.5, *, until=None) -> list[proto.Reply]:
        """Every frame the relay sends within ``seconds`` (a line cut by the deadline is kept
        for the next call); with ``until`` (a test on a Reply), up to the first that passes it."""
        out = []
        deadline = time.monotonic() + seconds
        while True:
            for line in self._lines.feed(self.host.read(max(1, self.host.in_waiting))):
                try:
                    out.append(proto.decode(line))
                except proto.FrameError:
                    out.append(proto.Reply("UNREADABLE", (line.decode(errors="replace"),)))
            if time.monotonic() >= deadline or (until is not None and any(until(r) for r in out)):
                return out

    def command(self, body: str, seconds: float = 0.5) -> list[proto.Reply]:
        """Send one command frame; the frames that came back, up to its reply (OK or ERR) or for
        at most ``seconds``."""
        self.send(proto.encode(body))
        return self.replies(seconds, until=lambda r: r.kind in ("OK", "ERR"))

    def configure(self, limits=((-100, 100), (-100, 100), (-180, 180))) -> list[proto.Reply]:
        """HELLO and a LIM per joint, as a host does at its handshake; the replies."""
        out = self.command("HELLO", 0.3)
        for j, (lo, hi) in enumerate(limits, start=1):
            out += self.command(f"LIM {j} {int(lo)} {int(hi)}", 0.1)
        return out

    def close(self) -> None:
        host = getattr(self, "host", None)
        if host is not None:
            host.close()
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, 15)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:  # pragma: no cover
                os.killpg(self.proc.pid, 9)
                self.proc.wait(timeout=5)
        for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                stream.close()
            except Exception:  # pragma: no cover - a pipe already gone
                pass

    def __enter__(self) -> "SimulatedMega":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
