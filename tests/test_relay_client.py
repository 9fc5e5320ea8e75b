"""The relay client's error paths, against a scripted peer on a real pty (the firmware itself is
exercised in test_firmware.py)."""

import os
import threading
import time
import tty

import pytest
import serial

from morolab.relay import RelayBackend, RelayError, find_port
from morolab.relay import protocol as proto


class Peer:
    """The other end of a pty that answers HELLO (and TEL, READ) as told."""

    def __init__(self, hello="OK HELLO morolab-relay 1 3", die_after=None):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = serial.Serial(os.ttyname(self.slave), 115200, timeout=0.05)
        self.hello, self.die_after = hello, die_after
        self.seen = []
        self._stop = False
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self):
        reader = proto.LineReader()
        os.set_blocking(self.master, False)
        while not self._stop:
            try:
                data = os.read(self.master, 256)
            except BlockingIOError:
                time.sleep(0.002)
                continue
            except OSError:
                return
            for line in reader.feed(data):
                body = proto.decode(line)
                self.seen.append(body.kind)
                if self.die_after is not None and len(self.seen) > self.die_after:
                    os.close(self.master)
                    return
                answer = {"HELLO": self.hello, "TEL": "OK TEL 20", "READ": "OK READ 1 2 3"}.get(body.kind)
                if answer:
                    os.write(self.master, proto.encode(answer))

    def close(self):
        self._stop = True
        self.port.close()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


def test_handshake_and_read():
    peer = Peer()
    try:
        relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
        assert relay.joints == 3
        assert relay.angles().tolist() == [1, 2, 3]
    finally:
        peer.close()


def test_no_handshake_says_what_to_check():
    master, slave = os.openpty()
    port = serial.Serial(os.ttyname(slave), 115200, timeout=0.05)
    try:
        with pytest.raises(RelayError, match=r"no handshake .* is the morolab relay firmware uploaded"):
            RelayBackend(serial_port=port, handshake_timeout=0.6)
    finally:
        port.close()
        os.close(master)
        os.close(slave)


def test_wrong_firmware_version_is_refused():
    peer = Peer(hello="OK HELLO morolab-relay 2 3")
    try:
        with pytest.raises(RelayError, match=r"protocol '2'; morolab needs 'morolab-relay' protocol 1: upload"):
            RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    finally:
        peer.close()


def test_servo_count_must_match_the_robot():
    peer = Peer(hello="OK HELLO morolab-relay 1 2")
    try:
        with pytest.raises(RelayError, match="drives 2 servos but the rrr-scara has 3"):
            RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    finally:
        peer.close()


def test_lost_connection_keeps_the_recording():
    peer = Peer(die_after=2)
    try:
        relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
        time.sleep(0.05)
        with pytest.raises(RelayError) as err:
            relay.angles()
            relay.angles()
        assert "no answer" in str(err.value) or "lost the connection" in str(err.value)
        assert err.value.recording is not None
    finally:
        peer.close()


def test_hardware_is_off_limits_under_test(monkeypatch):
    monkeypatch.setenv("MOROLAB_TEST", "1")
    with pytest.raises(RelayError, match="off limits while the test suite runs"):
        RelayBackend("/dev/ttyACM0")
    with pytest.raises(RelayError, match="off limits"):
        find_port()


def test_missing_port_and_no_board(monkeypatch):
    monkeypatch.delenv("MOROLAB_TEST", raising=False)
    with pytest.raises(RelayError, match="cannot open /dev/nonexistent-mega"):
        RelayBackend("/dev/nonexistent-mega")
    try:
        port = find_port()
    except RelayError as err:
        assert "no Arduino Mega found" in str(err)
    else:  # pragma: no cover - a Mega is plugged in here
        assert port
