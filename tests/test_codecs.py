"""Both wire codecs against their test vectors, and the servo-bus emulator on a real pty."""

import os
import re
import time

import pytest
import serial

import morolab as ml
from morolab.relay import protocol as proto
from morolab.sim import makeblock as mb
from morolab.sim.bus import ServoBusEmulator

# ---- the Makeblock Smart Servo bus (shared/reference/smart-servo-protocol.md) ----------------
VECTORS = {
    "assign device ids": (mb.frame(0xFF, 0x10, b"\x00"), "F0 FF 10 00 0F F7"),
    "setPwmMove(1, 100)": (mb.pwm_move(1, 100), "F0 01 60 35 64 00 00 7A F7"),
    "setPwmMove(1, -100)": (mb.pwm_move(1, -100), "F0 01 60 35 1C 7F 03 34 F7"),
    "moveTo(1, 90, 25 rpm)": (mb.move_to(1, 90, 25), "F0 01 60 33 5A 00 00 00 00 19 00 07 F7"),
    "setZero(1)": (mb.frame(1, 0x60, bytes([mb.CMD_SET_ZERO])), "F0 01 60 30 11 F7"),
    "setBreak(1, release)": (mb.frame(1, 0x60, bytes([mb.CMD_BRAKE, 0x01])), "F0 01 60 16 01 78 F7"),
    "setInitAngle(1, 0, 15)": (mb.frame(1, 0x60, bytes([mb.CMD_INIT_ANGLE, 0x00]) + mb.pack_short(15)[:2]), "F0 01 60 37 00 0F 00 27 F7"),
    "getAngleRequest(1)": (mb.read_angle_request(1), "F0 01 60 36 00 17 F7"),
    "reply: angle = -45": (mb.angle_reply(1, -45), "F0 01 60 36 53 7F 7F 7F 0F 76 F7"),
    "ACK success from id 1": (mb.ack(1), "F0 01 15 0F 25 F7"),
}


@pytest.mark.parametrize("name", VECTORS)
def test_makeblock_frames_are_byte_exact(name):
    ours, reference = VECTORS[name]
    assert ours == bytes.fromhex(reference), f"{name}: {ours.hex(' ')}"


def test_makeblock_decoding_round_trips():
    for v in (-32768, -255, -100, -1, 0, 1, 100, 255, 32767):
        assert mb.unpack_short(mb.pack_short(v)) == v
    for v in (-2**31, -45, -1, 0, 90, 4096, 2**31 - 1):
        assert mb.unpack_long(mb.pack_long(v)) == v
    reply = mb.parse(bytes.fromhex("F0 01 60 36 53 7F 7F 7F 0F 76 F7"))
    assert mb.unpack_long(reply.payload[1:6]) == -45
    assert all(b < 0x80 for b in mb.pack_long(-2**31) + mb.pack_short(-32768))


def test_makeblock_reader_rejects_bad_checksums_and_noise():
    reader = mb.FrameReader()
    bad = bytearray(mb.ack(1))
    bad[-2] ^= 0x01
    frames = reader.feed(b"\x13\x37" + bytes(bad) + mb.ack(2) + b"\xf7\x00")
    assert [f.device for f in frames] == [2]
    assert reader.rejected == 1
    with pytest.raises(ml.InvalidInputError, match="bad checksum"):
        mb.parse(bytes(bad))


# ---- the relay's host protocol (arduino/PROTOCOL.md) ------------------------------------------
HOST_VECTORS = [
    ("HELLO", "HELLO*35"), ("OK HELLO morolab-relay 3 3 128", "OK HELLO morolab-relay 3 3 128*05"),
    ("LIM 1 -100 100", "LIM 1 -100 100*96"), ("OK LIM 1 -100 100", "OK LIM 1 -100 100*11"),
    ("SUM 2 3 -45 70", "SUM 2 3 -45 70*d0"), ("WD 100", "WD 100*5d"),
    ("SP 0 20 10 -8 0", "SP 0 20 10 -8 0*b7"), ("OK SP 0 31", "OK SP 0 31*e9"), ("READ", "READ*03"),
    ("OK READ 53 19 -34", "OK READ 53 19 -34*34"), ("GO", "GO*da"), ("END", "END*10"),
    ("MOVE 53 18 30 25", "MOVE 53 18 30 25*1f"), ("ERR CRC", "ERR CRC*76"), ("ERR BUSY PLAY", "ERR BUSY PLAY*5a"),
    ("FAULT LIMIT 1", "FAULT LIMIT 1*74"), ("WARN SERVO 2", "WARN SERVO 2*5c"),
    ("S PLAY 12 20 840 -", "S PLAY 12 20 840 -*b5"), ("T 120 12 5 -3", "T 120 12 5 -3*89"),
    ("STOPPED", "STOPPED*5d"), ("DONE", "DONE*53"),
    ("PWM 0 20 -8 0", "PWM 0 20 -8 0*c1"), ("OK PWM", "OK PWM*f8"),
    ("MOT 1 8 2759 1000 1000 80 250 500 400", "MOT 1 8 2759 1000 1000 80 250 500 400*f9"),
    ("MOT 1 8 2759 1000 1000 80 250 500 400 2", "MOT 1 8 2759 1000 1000 80 250 500 400 2*99"),
    ("CO 1 0 53000 0 159000 -106000", "CO 1 0 53000 0 159000 -106000*f2"), ("SEG 0 1000", "SEG 0 1000*1e"),
    ("OK SEG 0 39", "OK SEG 0 39*b5"), ("RUN 0 0 0", "RUN 0 0 0*c6"), ("OK RUN", "OK RUN*0d"),
    ("E 120 5312 1900 -3400 1850", "E 120 5312 1900 -3400 1850*0f"), ("S TRACK 0 32 120 -", "S TRACK 0 32 120 -*1c"),
    ("OK HELLO morolab-relay 4 3 128", "OK HELLO morolab-relay 4 3 128*16"), ("SEG 0 1000 1", "SEG 0 1000 1*b8"),
    ("OK HELLO morolab-relay 5 3 128", "OK HELLO morolab-relay 5 3 128*c9"),
    ("GOAL 53000 18000 30000", "GOAL 53000 18000 30000*e6"), ("OK GOAL", "OK GOAL*0f"), ("RUN 0 -1 0", "RUN 0 -1 0*cb"),
    ("S TRACK 12 28 120 -", "S TRACK 12 28 120 -*8b"), ("FAULT FOLLOW 1", "FAULT FOLLOW 1*b4"),
    ("FAULT JUMP 2", "FAULT JUMP 2*0e"), ("FAULT LATE 1 -360", "FAULT LATE 1 -360*14"),
    ("FAULT SHORT 1 -156", "FAULT SHORT 1 -156*4c"),
]


def test_crc8_check_value():
    assert proto.crc8(b"123456789") == 0xF4


@pytest.mark.parametrize("body, frame", HOST_VECTORS)
def test_host_frames_match_the_protocol_document(body, frame):
    assert proto.encode(body) == frame.encode() + b"\n"
    reply = proto.decode(frame.encode() + b"\n")
    assert " ".join((reply.kind,) + reply.words) == body


def test_protocol_document_lists_the_same_vectors():
    doc = open(os.path.join(os.path.dirname(__file__), "..", "arduino", "PROTOCOL.md"), encoding="utf-8").read()
    for body, frame in HOST_VECTORS:
        assert f"| `{body}` | `{frame}` |" in doc


@pytest.mark.parametrize("line", [b"HELLO*36\n", b"HELLO\n", b"HELLO*zz\n", b"*00\n", b"OK \xff*00\n",
                                  b"SP 0 20 10 -8 0*B7\n", b"HELLO\x00junk*e0\n", b"OK  GO*00\n"])
def test_host_decoder_refuses_bad_frames(line):
    with pytest.raises(proto.FrameError):
        proto.decode(line)


def test_host_encoder_refuses_long_or_binary_bodies():
    with pytest.raises(proto.FrameError, match="at most 48"):
        proto.encode("SP " + "1" * 60)
    with pytest.raises(proto.FrameError):
        proto.encode("HELLO\n")
    for body in ("GO!", "S?", "HELLO\x00"):
        with pytest.raises(proto.FrameError, match="other than the real-time bytes"):
            proto.encode(body)


CODES_H = os.path.join(os.path.dirname(__file__), "..", "arduino", "morolab_relay", "relay_codes.h")


def _firmware_table(name: str) -> list[tuple[str, ...]]:
    """The X(...) entries of one table macro in relay_codes.h, as tuples of their arguments."""
    text = open(CODES_H, encoding="utf-8").read()
    start = text.index(f"#define {name}(X)")
    end = text.index("\n\n", start)
    body = text[start:end]
    return [tuple(part.strip().strip('"') for part in re.split(r",\s*(?=(?:[^\"]*\"[^\"]*\")*[^\"]*$)", args))
            for args in re.findall(r"X\(([^)]*)\)", body.split("\n", 1)[1])]


def test_the_host_enums_mirror_the_firmware_table():
    """Commands, frame kinds and codes: the host's enums list what relay_codes.h lists, in its
    order, with the same fields."""
    assert _firmware_table("RELAY_COMMANDS") == [c.value for c in proto.Command]
    assert _firmware_table("RELAY_KINDS") == [k.value for k in proto.Kind]
    assert _firmware_table("RELAY_CODES") == [c.value for c in proto.Code]
    assert {c.kind for c in proto.Code} <= {k.name for k in proto.Kind}
    assert all(c.meaning for c in proto.Code)


def test_decoded_frames_name_their_code_and_joint():
    reply = proto.decode(b"FAULT SERVO 2*" + f"{proto.crc8(b'FAULT SERVO 2'):02x}".encode() + b"\n")
    assert reply.code is proto.Code.FAULT_SERVO and reply.joint == 2
    assert proto.decode(proto.encode("ERR BUSY PLAY")).code is proto.Code.ERR_BUSY
    assert proto.decode(proto.encode("ERR NONSENSE")).code is None
    status = proto.Status.parse(proto.decode(proto.encode("S PLAY 12 20 840 -")))
    assert (status.state, status.buffered, status.free, status.ms, status.fault) == ("PLAY", 12, 20, 840, None)
    with pytest.raises(proto.FrameError, match="is not 'S <state>"):
        proto.Status.parse(proto.decode(proto.encode("S")))


# ---- the servo-bus emulator on a real pty ----------------------------------------------------
class _FdPort:
    """The emulator's end of a pty (its master fd) as a minimal serial-like object."""

    def __init__(self, fd):
        os.set_blocking(fd, False)
        self.fd = fd

    def read(self, n):
        try:
            return os.read(self.fd, n)
        except (BlockingIOError, OSError):
            return b""

    def write(self, data):
        return os.write(self.fd, data)

    def close(self):
        try:
            os.close(self.fd)
        except OSError:
            pass


@pytest.fixture
def pty_bus():
    """A pty pair: the emulator on the master, pyserial (standing in for the Mega) on the slave."""
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    host = serial.Serial(os.ttyname(slave), 115200, timeout=0.3)
    yield _FdPort(master), host
    host.close()
    os.close(slave)


def _exchange(port, frame, expect_len):
    port.reset_input_buffer()
    port.write(frame)
    data = b""
    deadline = time.monotonic() + 1.0
    while len(data) < expect_len and time.monotonic() < deadline:
        data += port.read(expect_len - len(data))
    return data


def test_emulator_acks_pwm_and_moves_like_the_simulator(pty_bus):
    port, host = pty_bus
    with ServoBusEmulator(port, robot="rrr-scara") as emu:
        assert _exchange(host, mb.pwm_move(1, 40), 6) == mb.ack(1)
        time.sleep(0.5)
        reply = mb.parse(_exchange(host, mb.read_angle_request(1), 11))
        angle = mb.unpack_long(reply.payload[1:6])
        expected = 0.5 * emu.sim.servos[0].steady_speed(40)
        assert angle == pytest.approx(expected, abs=8)  # real time, lag and whole degrees
        assert _exchange(host, mb.pwm_move(1, 0), 6) == mb.ack(1)
        assert emu.pwm_frames() == [(1, 40), (1, 0)]
        assert emu.error is None


def test_emulator_group_a_move_and_a_silent_servo(pty_bus):
    port, host = pty_bus
    with ServoBusEmulator(port, robot="rrr-scara", silent={2}) as emu:
        assert _exchange(host, mb.move_to(1, 20, 25), 6) == mb.ack(1)
        assert _exchange(host, mb.pwm_move(2, 50), 6) == b""  # servo 2 never answers
        time.sleep(0.6)
        assert emu.angles()[0] == pytest.approx(20, abs=1)
        assert emu.angles()[1] == 0


def test_emulator_answers_the_id_broadcast(pty_bus):
    port, host = pty_bus
    with ServoBusEmulator(port, robot="rrr-scara"):
        data = _exchange(host, mb.frame(0xFF, 0x10, b"\x00"), 18)
    assert [f.device for f in mb.FrameReader().feed(data)] == [1, 2, 3]
