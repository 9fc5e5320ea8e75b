"""Fuzz the relay firmware in simavr with random and mutated frames (a fixed seed).

Every line the relay can see gets exactly one reply (OK or ERR), no bad frame may put a non-zero
PWM on the servo bus, and the relay still answers HELLO afterwards. Frames that would be a
well-formed GO, MOVE, PWM or RUN are left out, so that no frame can legitimately start a motion: any
non-zero PWM is a bug. tests/test_firmware.py runs 10,000 frames; script/fuzz-relay runs more.

Run: python tests/fuzz_relay.py [--frames N] [--seed S] [--budget SECONDS]
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections import Counter, deque
from dataclasses import dataclass, field

from morolab.relay import protocol as proto
from morolab.relay.simavr import SimulatedMega

TEMPLATES = [
    "HELLO", "READ", "END", "GO", "TEL 20", "TEL 0", "WD 50", "LIM 1 -100 100", "LIM 3 -180 180",
    "SUM 2 3 -45 70", "SP 0 20 10 -8 0", "SP 1 1000 255 -255 0", "MOVE 53 18 30 25", "MOVE -10 0 170 50",
    "PWM 0 20 -8 0", "PWM 1 0 0 0", "MOT 1 8 2759 1000 1000 80 250 500 400 2", "MOT 3 10 3000 1200 800 100 300 600 350 16",
    "CO 1 0 53000 0 159000 -106000", "CO 2 4 -1200 300", "SEG 0 1000 0", "SEG 1 30000 1", "GOAL 53000 -18000 30000",
    "GOAL 1800000 -1800000 0", "RUN 0 0 0", "RUN 120 -1 900", "LIM 2 -1800 1800", "SUM 2 3 -3600 3600",
]
WINDOW = 100  # bytes of unanswered lines in the relay's 128-byte receive ring


@dataclass
class FuzzReport:
    frames: int = 0
    bytes_sent: int = 0
    lines: int = 0
    replies: int = 0
    nonzero_pwm: int = 0
    answers_after: bool = False
    wall_s: float = 0.0
    sim_s: float = 0.0
    answers: Counter = field(default_factory=Counter)

    def __str__(self) -> str:
        top = ", ".join(f"{k} x{v}" for k, v in self.answers.most_common(8))
        return (f"fuzz: {self.frames} frames ({self.bytes_sent} bytes), {self.lines} lines, {self.replies} replies "
                f"({top}); non-zero PWM from bad frames: {self.nonzero_pwm}; answers after: {self.answers_after}; "
                f"{self.wall_s:.1f} s wall, {self.sim_s:.1f} s simulated")


def _framed(body: bytes, rng: random.Random, crc_ok: bool) -> bytes:
    crc = proto.crc8(body) if crc_ok else rng.randrange(256)
    return body + b"*" + f"{crc:02x}".encode() + b"\n"


def mutate(rng: random.Random) -> bytes:
    body = bytearray(rng.choice(TEMPLATES).encode())
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        op = rng.randrange(9)
        i = rng.randrange(len(body) + 1)
        if op == 0 and body:
            body[min(i, len(body) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:
            body.insert(i, rng.randrange(256))
        elif op == 2 and body:
            del body[min(i, len(body) - 1)]
        elif op == 3:
            body.insert(i, 0)
        elif op == 4:
            body[i:i] = b" "
        elif op == 5:
            body[i:i] = str(rng.choice((10**6, -(10**9), 65536, 1001, 32001, 2**31))).encode()
        elif op == 6:
            body[i:] = b""
        elif op == 7:
            body += b" " + str(rng.randrange(-300, 300)).encode()
        else:
            body *= 2
    frame = _framed(bytes(body), rng, crc_ok=rng.random() < 0.7)
    if rng.random() < 0.1:
        frame = frame.upper()
    if rng.random() < 0.05:
        frame = frame.replace(b"\n", b"\r\n")
    return frame


def random_frame(rng: random.Random) -> bytes:
    return bytes(rng.randrange(256) for _ in range(min(90, int(rng.expovariate(1 / 14))))) + b"\n"


def relay_lines(data: bytes) -> list[bytes]:
    """The lines the relay gathers from ``data``: real-time bytes taken out, '\\r' dropped."""
    data = bytes(b for b in data if b not in proto.REALTIME and b != 0x0D)
    return data.split(b"\n")[:-1] if data.endswith(b"\n") else data.split(b"\n")


def starts_motion(line: bytes) -> bool:
    """True for a well-formed GO, MOVE, PWM or RUN frame (left out of the fuzz)."""
    try:
        reply = proto.decode(line)
    except proto.FrameError:
        return False
    return reply.kind in ("GO", "MOVE", "PWM", "RUN")


def generate(rng: random.Random, n: int) -> list[bytes]:
    out = []
    while len(out) < n:
        r = rng.random()
        frame = random_frame(rng) if r < 0.3 else mutate(rng)
        if rng.random() < 0.02:
            frame = rng.choice((b"?", b"!")) + frame
        if any(starts_motion(line) for line in relay_lines(frame)):
            continue
        out.append(frame)
    return out


def fuzz(frames: int = 10_000, seed: int = 2026, budget_s: float = 60.0) -> FuzzReport:
    rng = random.Random(seed)
    report = FuzzReport()
    corpus = generate(rng, frames)
    t0 = time.monotonic()
    with SimulatedMega(free_run=True) as mega:
        mega.configure(((-100, 100), (-100, 100), (-180, 180)))
        in_flight: deque[int] = deque()  # bytes of each line awaiting its reply
        pending = b""
        i = 0
        deadline = t0 + budget_s
        while (i < len(corpus) or in_flight) and time.monotonic() < deadline:
            while i < len(corpus):
                frame = corpus[i]
                lines = [line for line in relay_lines(pending + frame)]
                # a line without its newline yet stays pending; count only whole lines
                whole = lines if (pending + frame).endswith(b"\n") else lines[:-1]
                cost = sum(len(line) + 1 for line in whole if line)
                if in_flight and sum(in_flight) + cost > WINDOW:
                    break
                mega.send(frame)
                report.frames += 1
                report.bytes_sent += len(frame)
                for line in whole:
                    if line:
                        in_flight.append(len(line) + 1)
                        report.lines += 1
                pending = b""
                i += 1
            for reply in mega.replies(0.0):
                if reply.kind in ("OK", "ERR"):
                    report.replies += 1
                    report.answers[str(reply.kind) + " " + (reply.words[0] if reply.words else "")] += 1
                    if in_flight:
                        in_flight.popleft()
        report.replies += sum(r.kind in ("OK", "ERR") for r in mega.replies(0.3))
        mega.send(b"\n" + proto.encode("HELLO"))
        report.answers_after = any(str(r).startswith("OK HELLO morolab-relay") for r in mega.replies(0.5))
        report.nonzero_pwm = sum(1 for _, p in mega.bus.pwm_frames() if p)
        report.sim_s = mega.bus.now()
    report.wall_s = time.monotonic() - t0
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--budget", type=float, default=600.0, help="wall-clock seconds at most")
    args = parser.parse_args(argv)
    report = fuzz(args.frames, args.seed, args.budget)
    print(report)
    ok = report.frames >= args.frames and report.replies == report.lines and report.nonzero_pwm == 0 and report.answers_after
    print("fuzz: PASS" if ok else "fuzz: FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
