"""The relay's host protocol, version 5 (see ``arduino/PROTOCOL.md``): ASCII frames
``<body>*<crc>\\n`` with a CRC-8/SMBUS of the body in two lowercase hex digits.

The commands, frame kinds and codes mirror the firmware's one table
(``arduino/morolab_relay/relay_codes.h``); ``tests/test_codecs.py`` reads that header and proves
the two agree.

>>> encode("HELLO")
b'HELLO*35\\n'
>>> decode(b"OK READ 53 19 -34*34\\n")
Reply(kind='OK', words=('READ', '53', '19', '-34'))
>>> decode(encode("FAULT LIMIT 1")).code
<Code.FAULT_LIMIT: ('FAULT', 'LIMIT', 'joint')>
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from ..errors import MorolabError

__all__ = [
    "VERSION", "FIRMWARE", "TRACK_SEGMENTS", "TRACK_SLOPE", "TRACK_INTERCEPT", "MAX_BODY", "REALTIME", "Command",
    "Kind", "Code", "crc8", "encode",
    "decode", "Reply", "Hello", "Status", "FrameError", "LineReader",
]

VERSION = 5
FIRMWARE = "morolab-relay"
#: Segments the relay holds at once (a longer plan's follow while it tracks), and the calibration
#: line its motor models bend from (relay_config.h RELAY_TRACK_SEGMENTS, RELAY_TRACK_SLOPE_MICRO,
#: RELAY_TRACK_INTERCEPT_MICRO).
TRACK_SEGMENTS = 40
TRACK_SLOPE = 3.5096
TRACK_INTERCEPT = 8.974
MAX_BODY = 48
#: The real-time bytes: never inside a frame body.
REALTIME = b"!?"


class _Described(enum.Enum):
    """A table row whose last item says what fields follow the word."""

    @property
    def fields(self) -> str:
        return self.value[-1]


class Command(_Described):
    """The commands (first word of a host frame): (word, fields); ``OK <command>`` answers."""

    HELLO = ("HELLO", "-> name version servos rx_buffer")
    LIM = ("LIM", "joint low high")
    SUM = ("SUM", "joint_a joint_b low high")
    WD = ("WD", "ms")
    SP = ("SP", "seq ms pwm... -> seq free")
    GO = ("GO", "")
    END = ("END", "")
    MOVE = ("MOVE", "angle... rpm")
    READ = ("READ", "-> angle...")
    TEL = ("TEL", "ms")
    PWM = ("PWM", "stops pwm...")
    MOT = ("MOT", "joint pwm_min v_min gain_fwd gain_rev tau_d tau_r tau_c decel error")
    CO = ("CO", "joint first coefficient...")
    GOAL = ("GOAL", "angle_mdeg...")
    SEG = ("SEG", "seq ms last -> seq free")
    RUN = ("RUN", "mono_ms...")


class Kind(_Described):
    """The kinds of frame the relay sends (their first word): (word, fields)."""

    OK = ("OK", "command fields...")
    ERR = ("ERR", "code [field]: a command was refused")
    FAULT = ("FAULT", "code [joint]: every servo got PWM 0, latched")
    WARN = ("WARN", "code joint: reported, nothing stopped")
    S = ("S", "state buffered free ms fault")
    T = ("T", "ms angle...")
    E = ("E", "ms estimate... tick_us")
    DONE = ("DONE", "")
    STOPPED = ("STOPPED", "")


class Code(enum.Enum):
    """The codes after ERR, FAULT and WARN: (kind, code, fields)."""

    ERR_LONG = ("ERR", "LONG", "")
    ERR_CRC = ("ERR", "CRC", "")
    ERR_PARSE = ("ERR", "PARSE", "")
    ERR_RANGE = ("ERR", "RANGE", "")
    ERR_CONFIG = ("ERR", "CONFIG", "")
    ERR_LIMIT = ("ERR", "LIMIT", "joint")
    ERR_BUSY = ("ERR", "BUSY", "state")
    ERR_SEQ = ("ERR", "SEQ", "expected")
    ERR_FULL = ("ERR", "FULL", "")
    FAULT_UNDERRUN = ("FAULT", "UNDERRUN", "")
    FAULT_TIMEOUT = ("FAULT", "TIMEOUT", "")
    FAULT_LIMIT = ("FAULT", "LIMIT", "joint")
    FAULT_SERVO = ("FAULT", "SERVO", "joint")
    FAULT_FOLLOW = ("FAULT", "FOLLOW", "joint")
    FAULT_JUMP = ("FAULT", "JUMP", "joint")
    FAULT_LATE = ("FAULT", "LATE", "joint error")
    FAULT_SHORT = ("FAULT", "SHORT", "joint error")
    WARN_SERVO = ("WARN", "SERVO", "joint")

    @property
    def kind(self) -> str:
        return self.value[0]

    @property
    def word(self) -> str:
        return self.value[1]

    @property
    def meaning(self) -> str:
        """What the code means, in words a student can act on."""
        return _MEANINGS[self]


_MEANINGS = {
    Code.ERR_LONG: "the frame was longer than 48 bytes",
    Code.ERR_CRC: "the frame's CRC did not match (a damaged or garbled frame)",
    Code.ERR_PARSE: "the frame did not parse (unknown command, wrong word count, or a byte outside printable ASCII)",
    Code.ERR_RANGE: "a value was out of range",
    Code.ERR_CONFIG: "the relay has no joint limits since its last HELLO (the handshake sends them)",
    Code.ERR_LIMIT: ("a target, or a plan's segment, lies outside a joint's limits, or the joint stands outside "
                     "them or more than 5° from where the plan starts it"),
    Code.ERR_BUSY: "the command is not allowed in the relay's state",
    Code.ERR_SEQ: "a setpoint's or segment's sequence number was not the one expected",
    Code.ERR_FULL: "the buffer (setpoints, or a plan's segments) was full",
    Code.FAULT_UNDERRUN: ("the setpoint buffer ran dry before END, or a plan's segments before its last: the host "
                          "fell behind the robot"),
    Code.FAULT_TIMEOUT: "the host sent nothing for the watchdog period while the robot played",
    Code.FAULT_LIMIT: "a joint would have stopped past its limit (checked before motion)",
    Code.FAULT_SERVO: "a servo stopped answering on the bus while the robot moved",
    Code.FAULT_FOLLOW: "a joint's readout and its motor model disagreed for longer than noise explains",
    Code.FAULT_JUMP: "a servo's reading jumped further than a servo can turn (it needs a new handshake)",
    Code.FAULT_LATE: "an on-board move did not finish in time (the joint furthest from its goal, its error in 0.01°)",
    Code.FAULT_SHORT: "an on-board move came to rest off its goal (the joint furthest from it, its error in 0.01°)",
    Code.WARN_SERVO: "a servo did not answer on the bus",
}

_CODES = {(c.kind, c.word): c for c in Code}


class FrameError(MorolabError):
    """A frame from the relay that does not check out (CRC, length, characters, fields)."""


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS: polynomial 0x07, initial 0, no reflection, no final XOR.

    >>> hex(crc8(b"123456789"))
    '0xf4'
    """
    c = 0
    for byte in data:
        c ^= byte
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c


def encode(body: str) -> bytes:
    """One frame for ``body`` (printable ASCII without ``!`` and ``?``, at most 48 bytes)."""
    raw = body.encode("ascii", errors="replace")
    if len(raw) > MAX_BODY or any(not 0x20 <= b <= 0x7E or b in REALTIME for b in raw):
        raise FrameError(
            f"a relay frame body is at most {MAX_BODY} bytes of printable ASCII other than "
            f"the real-time bytes ! and ?, got {body!r}."
        )
    return raw + b"*" + f"{crc8(raw):02x}".encode() + b"\n"


@dataclass(frozen=True)
class Reply:
    """A decoded frame: ``kind`` is its first word (``OK``, ``ERR``, ``FAULT``, ``WARN``, ``T``,
    ``DONE``, ``S``, ``STOPPED``), ``words`` the rest."""

    kind: str
    words: tuple[str, ...]

    @property
    def ints(self) -> list[int]:
        return [int(w) for w in self.words if w.lstrip("-").isdigit()]

    @property
    def code(self) -> Code | None:
        """The Code of an ERR, FAULT or WARN frame (None for other frames or unknown codes)."""
        return _CODES.get((self.kind, self.words[0])) if self.words else None

    @property
    def joint(self) -> int | None:
        """The 1-based joint an ERR LIMIT, a FAULT (LIMIT, SERVO, FOLLOW, JUMP, LATE, SHORT) or WARN SERVO names."""
        code = self.code
        if code is not None and code.value[2].startswith("joint") and len(self.words) > 1 and self.words[1].isdigit():
            return int(self.words[1])
        return None

    def __str__(self) -> str:
        return " ".join((self.kind,) + self.words)


def decode(line: bytes) -> Reply:
    """A Reply from one line (with or without its newline); FrameError if it does not check."""
    text = line.rstrip(b"\r\n")
    star = text.rfind(b"*")
    if star < 0 or len(text) - star != 3:
        raise FrameError(f"no CRC in {line!r}")
    body, crc = text[:star], text[star + 1 :]
    if any(c not in b"0123456789abcdef" for c in crc):
        raise FrameError(f"bad CRC digits in {line!r} (two lowercase hex digits)")
    if crc8(body) != int(crc, 16):
        raise FrameError(f"CRC mismatch in {line!r}: computed {crc8(body):02x}")
    if any(not 0x20 <= b <= 0x7E for b in body):
        raise FrameError(f"a byte outside printable ASCII in {line!r}")
    words = body.decode("ascii").split(" ")
    if not words[0] or any(not w for w in words):
        raise FrameError(f"empty word in {line!r}")
    return Reply(words[0], tuple(words[1:]))


_HELLO_FORMAT = "OK HELLO morolab-relay <version> <servos> <rx_buffer>"
_STATUS_FORMAT = "S <state> <buffered> <free> <ms> <fault>"


@dataclass(frozen=True)
class Hello:
    """The relay's answer to HELLO."""

    name: str
    version: int
    servos: int
    rx_buffer: int

    @classmethod
    def parse(cls, reply: Reply) -> "Hello":
        """From ``OK HELLO name version servos rx_buffer`` (a version 1 relay sends no
        rx_buffer: 64 then); FrameError saying what is wrong otherwise.

        >>> Hello.parse(decode(encode("OK HELLO morolab-relay 5 3 128")))
        Hello(name='morolab-relay', version=5, servos=3, rx_buffer=128)
        """
        w = reply.words
        numbers = w[2:5]
        if reply.kind != "OK" or len(w) < 4 or not all(x.isdigit() for x in numbers) or (int(w[2]) >= 2 and len(w) < 5):
            raise FrameError(f"the relay's handshake {str(reply)!r} is not {_HELLO_FORMAT!r}.")
        return cls(w[1], int(w[2]), int(w[3]), int(w[4]) if len(w) > 4 else 64)


@dataclass(frozen=True)
class Status:
    """The relay's answer to ``?``: its state, setpoints (in TRACK: a plan's segments) buffered
    and free, ms since GO, MOVE, PWM or RUN, and the latched fault (None when there is none)."""

    state: str
    buffered: int
    free: int
    ms: int
    fault: Code | None

    @classmethod
    def parse(cls, reply: Reply) -> "Status":
        """From ``S state buffered free ms fault``; FrameError saying what is wrong otherwise.

        >>> Status.parse(decode(encode("S FAULT 0 32 0 LIMIT"))).fault
        <Code.FAULT_LIMIT: ('FAULT', 'LIMIT', 'joint')>
        """
        w = reply.words
        if reply.kind != "S" or len(w) < 5 or not all(x.isdigit() for x in w[1:4]):
            raise FrameError(f"the relay's status report {str(reply)!r} is not {_STATUS_FORMAT!r}.")
        fault = None if w[4] == "-" else _CODES.get(("FAULT", w[4]))
        return cls(w[0], int(w[1]), int(w[2]), int(w[3]), fault)


class LineReader:
    """Splits the relay's byte stream into lines."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        self._buf.extend(data)
        lines = []
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                break
            lines.append(bytes(self._buf[: i + 1]))
            del self._buf[: i + 1]
        if len(self._buf) > 256:  # noise without newlines: drop it
            self._buf.clear()
        return lines
