"""The relay firmware running in simavr, with simulated Smart Servos on its servo bus: the whole
path to a real morobot without a board (for tests, benchmarks, and trying the relay out).

Needs the firmware and harness built by ``script/firmware`` (Debian packages gcc-avr, avr-libc,
arduino-core-avr, simavr, libsimavr-dev, libsimavrparts1, libsimavr-examples, libelf-dev, gcc).
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

from ..errors import MorolabError
from ..sim.bus import ServoBusEmulator
from . import protocol as proto
from .client import RelayBackend

__all__ = ["SimulatedMega", "FIRMWARE_ELF", "HARNESS"]

_ROOT = Path(__file__).resolve().parents[2]
FIRMWARE_ELF = _ROOT / "build" / "firmware" / "morolab_relay.elf"
HARNESS = _ROOT / "build" / "sim" / "relay-sim"


class SimulatedMega:
    """Start the harness on the firmware, put a :class:`ServoBusEmulator` on UART2, open UART0.

    ``host`` is the pyserial port a host program would use; :meth:`backend` gives a
    RelayBackend on it. Use as a context manager.
    """

    def __init__(self, *, robot="rrr-scara", start=None, silent=(), seed: int | None = 0,
                 elf: Path = FIRMWARE_ELF, harness: Path = HARNESS):
        import serial

        if not Path(elf).exists() or not Path(harness).exists():
            raise MorolabError(f"the firmware or the simavr harness is not built ({elf}, {harness}): run script/firmware.")
        self.robot = robot
        self.proc = subprocess.Popen(
            [str(harness), str(elf)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, start_new_session=True,
        )
        ports: dict[str, str] = {}
        deadline = time.monotonic() + 10
        while len(ports) < 2 and time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            name, _, path = line.strip().partition(" ")
            ports[name] = path
        if set(ports) != {"UART0", "UART2"}:
            self.close()
            raise MorolabError(f"the simavr harness did not give its ports (got {ports}).")
        self.ports = ports
        self.bus = ServoBusEmulator(ports["UART2"], robot=robot, start=start, silent=silent, seed=seed)
        self.host = serial.Serial(ports["UART0"], 115200, timeout=0.05)
        self._reader = proto.LineReader()
        self.bus.start()
        self.proc.stdin.write("start\n")  # the CPU starts only now that both ports are open
        self.proc.stdin.flush()

    def backend(self, **kwargs) -> RelayBackend:
        return RelayBackend(serial_port=self.host, robot=self.robot, **kwargs)

    # raw access, for tests of the wire protocol
    def send(self, data: bytes) -> None:
        self.host.write(data)

    def replies(self, seconds: float = 0.5) -> list[proto.Reply]:
        """Every frame the relay sends within ``seconds`` (a line cut by the deadline is kept
        for the next call)."""
        reader = self._reader
        out = []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            for line in reader.feed(self.host.read(max(1, self.host.in_waiting))):
                try:
                    out.append(proto.decode(line))
                except proto.FrameError:
                    out.append(proto.Reply("UNREADABLE", (line.decode(errors="replace"),)))
        return out

    def command(self, body: str, seconds: float = 0.5) -> list[proto.Reply]:
        self.send(proto.encode(body))
        return self.replies(seconds)

    def close(self) -> None:
        bus = getattr(self, "bus", None)
        if bus is not None:
            bus.stop()
        host = getattr(self, "host", None)
        if host is not None:
            host.close()
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, 15)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:  # pragma: no cover
                os.killpg(self.proc.pid, 9)

    def __enter__(self) -> "SimulatedMega":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
