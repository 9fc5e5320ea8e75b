"""The Makeblock Smart Servo bus protocol: frames, 7-bit packing, checksums.

``F0 | id | service | payload... | checksum | F7``, every byte between the markers below 0x80,
``checksum = (id + service + sum(payload)) & 0x7F``. Values travel 7 bits at a time,
little-endian. Used by the servo-bus emulator (and its tests hold it to the protocol's test
vectors byte for byte).

>>> pwm_move(1, 100).hex(" ")
'f0 01 60 35 64 00 00 7a f7'
>>> parse(bytes.fromhex("F0 01 60 36 53 7F 7F 7F 0F 76 F7"))
Frame(device=1, service=96, payload=b'6S\\x7f\\x7f\\x7f\\x0f')
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from ..errors import InvalidInputError

__all__ = [
    "START", "END", "BROADCAST", "SERVICE_ASSIGN_ID", "SERVICE_ACK", "SERVICE_SERVO",
    "CMD_MOVE_TO", "CMD_MOVE_BY", "CMD_PWM", "CMD_READ_ANGLE", "CMD_INIT_ANGLE", "CMD_SET_ZERO",
    "CMD_BRAKE", "CMD_HANDSHAKE", "ACK_SUCCESS",
    "Frame", "checksum", "frame", "parse", "FrameReader",
    "pack_byte", "pack_short", "pack_long", "unpack_short", "unpack_long",
    "pwm_move", "move_to", "read_angle_request", "angle_reply", "ack",
]

START, END, BROADCAST = 0xF0, 0xF7, 0xFF
SERVICE_ASSIGN_ID, SERVICE_ACK, SERVICE_SERVO = 0x10, 0x15, 0x60
CMD_MOVE_TO, CMD_MOVE_BY, CMD_PWM, CMD_READ_ANGLE = 0x33, 0x34, 0x35, 0x36
CMD_INIT_ANGLE, CMD_SET_ZERO, CMD_BRAKE, CMD_HANDSHAKE = 0x37, 0x30, 0x16, 0x18
ACK_SUCCESS = 0x0F


def checksum(device: int, service: int, payload: bytes) -> int:
    return (device + service + sum(payload)) & 0x7F


def frame(device: int, service: int, payload: bytes = b"") -> bytes:
    """A whole frame with its start, checksum and end bytes."""
    if not 0 <= device <= 0xFF or not 0 <= service < 0x80 or any(b >= 0x80 for b in payload):
        raise InvalidInputError("a Smart Servo frame carries 7-bit bytes only (device 0..255, the rest below 0x80).")
    return bytes([START, device, service, *payload, checksum(device, service, payload), END])


@dataclass(frozen=True)
class Frame:
    """A received frame: device id, service and payload (without checksum)."""

    device: int
    service: int
    payload: bytes

    @property
    def command(self) -> int | None:
        return self.payload[0] if self.service == SERVICE_SERVO and self.payload else None


def parse(data: bytes) -> Frame:
    """One frame from its bytes; a wrong checksum or shape raises InvalidInputError."""
    if len(data) < 5 or data[0] != START or data[-1] != END:
        raise InvalidInputError(f"not a Smart Servo frame: {data.hex(' ')}")
    device, service, payload, check = data[1], data[2], bytes(data[3:-2]), data[-2]
    if checksum(device, service, payload) != check:
        raise InvalidInputError(f"bad checksum in frame {data.hex(' ')}: expected {checksum(device, service, payload):02x}")
    return Frame(device, service, payload)


class FrameReader:
    """Splits a byte stream into frames, dropping noise and frames with bad checksums.

    >>> reader = FrameReader()
    >>> [f.device for f in reader.feed(b"\\x00" + ack(1) + ack(2)[:3])]
    [1]
    >>> [f.device for f in reader.feed(ack(2)[3:])]
    [2]
    >>> reader.rejected
    0
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.rejected = 0

    def feed(self, data: bytes) -> list[Frame]:
        out = []
        for byte in data:
            if byte == START:
                self._buf = bytearray([byte])
            elif self._buf:
                self._buf.append(byte)
                if byte == END:
                    try:
                        out.append(parse(bytes(self._buf)))
                    except InvalidInputError:
                        self.rejected += 1
                    self._buf = bytearray()
                elif len(self._buf) > 64:
                    self._buf = bytearray()
                    self.rejected += 1
        return out


# ---- 7-bit packing (little-endian) -----------------------------------------------------------
def pack_byte(value: int) -> bytes:
    value &= 0xFF
    return bytes([value & 0x7F, (value >> 7) & 0x7F])


def pack_short(value: int) -> bytes:
    b0, b1 = struct.pack("<h", value)
    return bytes([b0 & 0x7F, ((b1 << 1) | (b0 >> 7)) & 0x7F, (b1 >> 6) & 0x7F])


def unpack_short(data: bytes) -> int:
    a0, a1, a2 = data[:3]
    b0 = (a0 | (a1 << 7)) & 0xFF
    b1 = ((a1 >> 1) | (a2 << 6)) & 0xFF
    return struct.unpack("<h", bytes([b0, b1]))[0]


def pack_long(value: int) -> bytes:
    b0, b1, b2, b3 = struct.pack("<i", value)
    return bytes([
        b0 & 0x7F,
        ((b1 << 1) | (b0 >> 7)) & 0x7F,
        ((b2 << 2) | (b1 >> 6)) & 0x7F,
        ((b3 << 3) | (b2 >> 5)) & 0x7F,
        (b3 >> 4) & 0x7F,
    ])


def unpack_long(data: bytes) -> int:
    a0, a1, a2, a3, a4 = data[:5]
    b = bytes([
        (a0 | (a1 << 7)) & 0xFF,
        ((a1 >> 1) | (a2 << 6)) & 0xFF,
        ((a2 >> 2) | (a3 << 5)) & 0xFF,
        ((a3 >> 3) | (a4 << 4)) & 0xFF,
    ])
    return struct.unpack("<i", b)[0]


# ---- the frames the relay and the servos exchange --------------------------------------------
def pwm_move(device: int, pwm: int) -> bytes:
    """setPwmMove: run at a PWM (-255..255) until told otherwise (command 0x35)."""
    return frame(device, SERVICE_SERVO, bytes([CMD_PWM]) + pack_short(pwm))


def move_to(device: int, angle: int, speed_rpm: int) -> bytes:
    """moveTo: absolute angle (whole degrees) at a speed (rpm) with the servo's regulation."""
    return frame(device, SERVICE_SERVO, bytes([CMD_MOVE_TO]) + pack_long(angle) + pack_short(speed_rpm)[:2])


def read_angle_request(device: int) -> bytes:
    return frame(device, SERVICE_SERVO, bytes([CMD_READ_ANGLE, 0x00]))


def angle_reply(device: int, angle: int) -> bytes:
    return frame(device, SERVICE_SERVO, bytes([CMD_READ_ANGLE]) + pack_long(angle))


def ack(device: int, code: int = ACK_SUCCESS) -> bytes:
    """The servo's acknowledgement of a set-command (service 0x15)."""
    return frame(device, SERVICE_ACK, bytes([code]))
