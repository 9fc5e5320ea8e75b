"""The relay client's error paths, against a scripted peer on a real pty (the firmware itself is
exercised in test_firmware.py)."""

import os
import threading
import time
import tty

import numpy as np
import pytest
import serial

import morolab as ml
from morolab.relay import RelayBackend, RelayError, find_port
from morolab.relay import protocol as proto


class Peer:
    """The other end of a pty that answers as a relay would, or as told: ``answers`` maps a
    command word to the reply body (None: no reply); ``status`` answers '?'; ``raw`` is written
    as is in answer to HELLO (another firmware's banner)."""

    def __init__(self, *, hello="OK HELLO morolab-relay 5 3 128", answers=None, status="S IDLE 0 32 0 -",
                 raw=None, die_after=None, after_go=None):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = serial.Serial(os.ttyname(self.slave), 115200, timeout=0.02)
        self.hello, self.status, self.raw, self.die_after, self.after_go = hello, status, raw, die_after, after_go
        self.answers = {"TEL": "OK TEL 20", "WD": "OK WD 100", "READ": "OK READ 1 2 3", "GO": "OK GO", "END": "OK END"}
        self.answers.update(answers or {})
        self.seen: list[str] = []
        self._stop = False
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _write(self, body):
        try:
            os.write(self.master, proto.encode(body))
        except OSError:  # closed under us at the end of a test
            pass

    def _answer(self, reply: proto.Reply) -> None:
        word = reply.kind
        if word == "HELLO":
            if self.raw is not None:
                os.write(self.master, self.raw)
            elif self.hello:
                self._write(self.hello)
            return
        if word == "LIM" or word == "SUM":
            self._write("OK " + str(reply))
            return
        if word == "SP":
            body = self.answers.get("SP", "OK SP {seq} 20")
            self._write(body.format(seq=reply.words[0]))
            return
        body = self.answers.get(word)
        if body:
            self._write(body)
        if word == "GO" and self.after_go:
            time.sleep(0.05)
            self._write(self.after_go)

    def _loop(self):
        line = bytearray()
        os.set_blocking(self.master, False)
        while not self._stop:
            try:
                data = os.read(self.master, 256)
            except BlockingIOError:
                time.sleep(0.002)
                continue
            except OSError:
                return
            for byte in data:
                if byte == ord("!"):
                    self.seen.append("!")
                    self._write("STOPPED")
                elif byte == ord("?"):
                    self.seen.append("?")
                    if self.status:
                        self._write(self.status)
                elif byte == ord("\n"):
                    reply = proto.decode(bytes(line) + b"\n")
                    line.clear()
                    self.seen.append(reply.kind)
                    if self.die_after is not None and len([s for s in self.seen if s not in "!?"]) > self.die_after:
                        os.close(self.master)
                        return
                    self._answer(reply)
                else:
                    line.append(byte)

    def close(self):
        self._stop = True
        self.thread.join(timeout=1.0)
        self.port.close()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture
def peer_factory():
    peers = []

    def make(**kwargs):
        peers.append(Peer(**kwargs))
        return peers[-1]

    yield make
    for p in peers:
        p.close()


def test_handshake_sends_the_robots_limits_and_reads(peer_factory):
    peer = peer_factory()
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    assert relay.joints == 3 and relay.rx_buffer == 128
    assert relay.angles().tolist() == [1, 2, 3]
    assert peer.seen[:5] == ["HELLO", "LIM", "LIM", "LIM", "WD"]


def test_the_palletisers_rule_goes_with_its_limits(peer_factory):
    peer = peer_factory()
    RelayBackend(serial_port=peer.port, robot="palletiser", handshake_timeout=1.0)
    assert "SUM" in peer.seen


def test_limits_are_needed_without_a_robot(peer_factory):
    peer = peer_factory()
    with pytest.raises(ml.InvalidInputError, match=r"needs the joints' limits: give robot=\.\.\. or limits="):
        RelayBackend(serial_port=peer.port, robot=None)
    relay = RelayBackend(serial_port=peer.port, robot=None, limits=[(-90, 90)] * 3, handshake_timeout=1.0)
    assert relay.robot is None and relay.joints == 3


def test_no_handshake_says_what_to_check():
    master, slave = os.openpty()
    port = serial.Serial(os.ttyname(slave), 115200, timeout=0.05)
    try:
        with pytest.raises(RelayError, match=r"no handshake .* nothing answered. Is the morolab relay firmware uploaded"):
            RelayBackend(serial_port=port, handshake_timeout=0.6)
    finally:
        port.close()
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("banner, who", [
    (b"\r\nGrbl 1.1h ['$' for help]\r\n", "GRBL"),
    (b"start\necho:Marlin 2.0.9.3\n", "Marlin"),
    (b"hello from something else\n", None),
])
def test_another_firmware_is_named_when_it_answers(peer_factory, banner, who):
    peer = peer_factory(raw=banner)
    expected = f"that is {who}, not the morolab relay" if who else "that is not the morolab relay's handshake"
    with pytest.raises(RelayError, match=rf"it answered .*{banner.split()[-1][:4].decode()}.*; {expected}\. Upload"):
        RelayBackend(serial_port=peer.port, handshake_timeout=0.8)


@pytest.mark.parametrize("hello", ["OK HELLO morolab-relay 1 3", "OK HELLO morolab-relay 2 3 128",
                                   "OK HELLO morolab-relay 3 3 128", "OK HELLO morolab-relay 4 3 128"])
def test_a_relay_of_an_older_protocol_is_refused(peer_factory, hello):
    peer = peer_factory(hello=hello)
    version = hello.split()[3]
    with pytest.raises(RelayError, match=rf"protocol {version}; this morolab speaks 'morolab-relay' protocol 5: upload"):
        RelayBackend(serial_port=peer.port, handshake_timeout=1.0)


@pytest.mark.parametrize("hello", ["OK HELLO morolab-relay 5", "OK HELLO morolab-relay 5 3",
                                   "OK HELLO morolab-relay two 3 128"])
def test_a_handshake_missing_a_field_is_said_plainly(peer_factory, hello):
    peer = peer_factory(hello=hello)
    with pytest.raises(RelayError, match=r"is not 'OK HELLO morolab-relay <version> <servos> <rx_buffer>'"):
        RelayBackend(serial_port=peer.port, handshake_timeout=1.0)


def test_servo_count_must_match_the_robot(peer_factory):
    peer = peer_factory(hello="OK HELLO morolab-relay 5 2 128")
    with pytest.raises(RelayError, match="drives 2 servos but the rrr-scara has 3"):
        RelayBackend(serial_port=peer.port, handshake_timeout=1.0)


def test_a_busy_relay_at_the_handshake_is_stopped_and_said(peer_factory):
    peer = peer_factory(hello="ERR BUSY PLAY")
    with pytest.raises(RelayError, match=r"was in state PLAY when morolab connected.*sent the real-time stop") as err:
        RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    assert err.value.code is proto.Code.ERR_BUSY
    time.sleep(0.05)
    assert "!" in peer.seen


def test_a_bare_status_report_is_a_clear_error(peer_factory):
    peer = peer_factory(status="S")
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    with pytest.raises(RelayError, match=r"status report 'S' is not 'S <state> <buffered> <free> <ms> <fault>'"):
        relay.is_still()


def test_run_has_a_deadline_when_the_buffer_never_drains(peer_factory):
    peer = peer_factory(answers={"SP": "OK SP {seq} 0"}, status="S PLAY 32 0 100 -")
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0, robot=None, limits=[(-360, 360)] * 3)
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30], robot=None), 20)
    t = time.monotonic()
    with pytest.raises(RelayError, match=r"did not take the schedule within 1 s .*stopped every servo") as err:
        relay.run(sched, timeout=1.0)
    assert time.monotonic() - t < 3.0, "the deadline holds"
    assert err.value.recording is not None


def test_an_underrun_during_run_is_said_as_an_underrun(peer_factory):
    peer = peer_factory(after_go="FAULT UNDERRUN", status="S FAULT 0 32 0 UNDERRUN")
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0, robot=None, limits=[(-360, 360)] * 3)
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30], robot=None), 20)
    with pytest.raises(RelayError, match=r"FAULT UNDERRUN: the relay's setpoint buffer ran dry") as err:
        relay.run(sched)
    assert err.value.code is proto.Code.FAULT_UNDERRUN
    assert err.value.recording is not None


def test_run_raises_when_done_never_comes(peer_factory):
    peer = peer_factory(status="S PLAY 1 31 100 -")
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0, robot=None, limits=[(-360, 360)] * 3)
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30], robot=None), 5)
    with pytest.raises(RelayError, match=r"did not report DONE within 1.5 s .*PLAY, 1 setpoints buffered"):
        relay.run(sched, timeout=1.5)


def test_lost_connection_keeps_the_recording(peer_factory):
    peer = peer_factory(die_after=6)
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    time.sleep(0.05)
    with pytest.raises(RelayError) as err:
        relay.angles()
        relay.angles()
    assert "no answer" in str(err.value) or "lost the connection" in str(err.value)
    assert err.value.recording is not None


def test_close_is_idempotent_and_stops_first(peer_factory):
    peer = peer_factory()
    with RelayBackend(serial_port=peer.port, handshake_timeout=1.0) as relay:
        assert "3 servos" in repr(relay)
    time.sleep(0.05)
    assert peer.seen[-1] == "!"
    relay.close()
    assert "closed" in repr(relay)
    with pytest.raises(RelayError, match="is closed: open a new RelayBackend"):
        relay.angles()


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


def test_send_validates_what_it_is_given(peer_factory):
    peer = peer_factory()
    relay = RelayBackend(serial_port=peer.port, handshake_timeout=1.0)
    with pytest.raises(ml.InvalidInputError, match=r"send needs 3 whole PWMs within -255..255"):
        relay.send([300, 0, 0])
    with pytest.raises(ml.InvalidInputError, match="wait needs a time of 0 s or more"):
        relay.wait(-1)
    assert np.isfinite(relay.now())
