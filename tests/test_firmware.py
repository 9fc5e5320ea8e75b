"""The real relay firmware, built from source and run in simavr: pyserial on UART0 (the host's
USB port), emulated Smart Servos on UART2 (the servo bus), every event stamped in simulated time.

These tests need Debian's AVR toolchain and simavr. script/bootstrap installs them when it runs
as root (as CI does); elsewhere they skip, naming the packages. With CI=true they never skip.

To see a defect test fail on another build of the firmware, point MOROLAB_RELAY_ELF at its ELF.
"""

import gc
import random
import subprocess
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest

import morolab as ml
import morolab.relay
from morolab.relay import protocol as proto
from morolab.relay.simavr import FIRMWARE_ELF as ELF, SimulatedMega
from morolab.sim import makeblock as mb

ROOT = Path(__file__).resolve().parents[1]
SCARA_LIMITS = ((-100, 100), (-100, 100), (-180, 180))


def kinds(replies):
    return [str(r) for r in replies]


def stream(mega, rows, *, end=True, window=4, go_after=None, keep_alive=0.0, stop_on=("FAULT",), seconds=10.0,
           first_seq=0):
    """Stream raw ``SP`` rows (ms, pwm...) numbered from ``first_seq`` (a play after another
    since the last HELLO goes on from its numbers) with GO after ``go_after`` of them (default:
    once 200 ms are buffered), counting frames in flight as a host must; '?' every 25 ms while
    nothing else goes out. After the last frame, keeps the link alive for ``keep_alive`` s (or
    until DONE). Returns every reply."""
    if go_after is None:
        go_after = min(28, 1 + int(np.searchsorted(np.cumsum([r[0] for r in rows]), 200)))
    frames = []
    for i, (ms, *pwm) in enumerate(rows):
        frames.append(("SP", proto.encode(f"SP {first_seq + i} {ms} " + " ".join(map(str, pwm)))))
        if i + 1 == min(go_after, len(rows)):
            frames.append(("GO", proto.encode("GO")))
    if end:
        frames.append(("END", proto.encode("END")))
    collecting = gc.isenabled()
    gc.disable()  # as RelayBackend.run does: no collection may silence the host for 100 ms
    try:
        return _stream(mega, frames, end, window, keep_alive, stop_on, seconds)
    finally:
        if collecting:
            gc.enable()


def _stream(mega, frames, end, window, keep_alive, stop_on, seconds):
    replies, in_flight, free, sent = [], deque(), 32, 0
    last = time.monotonic()
    deadline = time.monotonic() + seconds
    tail_until = None
    while time.monotonic() < deadline:
        while sent < len(frames) and len(in_flight) < window:
            what, frame = frames[sent]
            if what == "SP" and free - sum(1 for w in in_flight if w == "SP") <= 0:
                break
            mega.send(frame)
            in_flight.append(what)
            sent += 1
            last = time.monotonic()
        if time.monotonic() - last >= 0.025:
            mega.send(b"?")
            last = time.monotonic()
        got = mega.replies(0.003)
        replies += got
        for r in got:
            if r.kind in ("OK", "ERR") and in_flight:
                what = in_flight.popleft()
                if what == "SP" and r.kind == "OK" and len(r.words) > 2:
                    free = int(r.words[2])
            if r.kind == "S" and len(r.words) > 2 and not any(w == "SP" for w in in_flight):
                free = int(r.words[2])
        if any(r.kind in stop_on for r in got) or any(r.kind == "DONE" for r in got):
            break
        if sent == len(frames) and not in_flight and not end:
            tail_until = tail_until or time.monotonic() + keep_alive
            if time.monotonic() >= tail_until:
                break
    return replies


def first_zero_after(mega, t0):
    """{bus id: simulated time of the first PWM 0 frame at or after t0}."""
    if mega.host.is_open:
        mega.replies(0.05)
    out = {}
    for t, dev, p in mega.bus.pwm_frames(with_times=True):
        if t >= t0 and p == 0 and dev not in out:
            out[dev] = t
    return out


# ---- build, handshake, playing like the simulator ---------------------------------------------

def test_firmware_builds_and_fits_in_the_mega(firmware):
    """CI builds the firmware from source; RAM use stays under 75% of the Mega's 8 KB."""
    size = subprocess.run(["avr-size", "-A", str(ELF)], capture_output=True, text=True, check=True).stdout
    sections = {parts[0]: int(parts[1]) for parts in (line.split() for line in size.splitlines()) if len(parts) >= 2 and parts[1].isdigit()}
    ram = sections.get(".data", 0) + sections.get(".bss", 0)
    flash = sections.get(".text", 0) + sections.get(".data", 0)
    print(f"\nfirmware: flash {flash} bytes of 262144 ({flash / 2621.44:.1f}%), RAM {ram} bytes of 8192 ({ram / 81.92:.1f}%)")
    assert ram < 0.75 * 8192
    assert 0 < flash < 256 * 1024


def test_handshake_and_configuration(relay):
    backend = relay.backend()
    assert (backend.joints, backend.rx_buffer) == (3, 128)
    assert "OK HELLO morolab-relay 5 3 128" in kinds(relay.command("HELLO"))
    # a fresh HELLO forgets the limits: no motion until the host sends them again
    assert kinds(relay.command("SP 0 20 10 10 10")) == ["ERR CONFIG"]
    assert kinds(relay.command("GO")) == ["ERR CONFIG"]
    assert kinds(relay.command("LIM 1 50 -50")) == ["ERR RANGE"]
    assert kinds(relay.command("LIM 4 -50 50")) == ["ERR RANGE"]
    assert kinds(relay.command("WD 150")) == ["ERR RANGE"]
    assert kinds(relay.command("WD 50")) == ["OK WD 50"]


def test_a_synchronised_ptp_plays_like_the_simulator(firmware):
    """The schedule played by the firmware ends within 2° of the in-process simulator's run, on
    servos with the same parameters: the harness's servo model mirrors SimBackend's."""
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10)
    alone = ml.SimBackend("rrr-scara")
    with SimulatedMega(servos=alone.servos) as relay:
        relay.log_frames()
        backend = relay.backend()
        recording = backend.run(sched, settle=0.4)
        truth = relay.bus.recording()
        expected = alone.run(sched, settle=0.4)
        np.testing.assert_allclose(truth.q[-1], expected.q[-1], atol=2.0)
        assert len(recording.t) > 10, "telemetry should have arrived while playing"
        assert recording.metrics()["final_tcp_error_mm"] >= 0
        np.testing.assert_allclose(backend.angles(), truth.q[-1], atol=0.5 + 360 / 4096)  # whole-degree readout
        assert [p for _, p in relay.bus.pwm_frames()[-3:]] == [0, 0, 0]  # the final stop
        # the firmware's Makeblock encoding mirrors the package's, byte for byte
        pwm_frames = [mb.parse(f) for f in relay.bus.frames() if f[3] == mb.CMD_PWM]
        assert len(pwm_frames) >= 3 * sched.pwm.shape[0]
        for f in pwm_frames:
            assert mb.frame(f.device, f.service, f.payload) == mb.pwm_move(f.device, mb.unpack_short(f.payload[1:4]))
        played = {(dev, p) for dev, p in relay.bus.pwm_frames()}
        assert {(j + 1, int(p)) for row in sched.pwm for j, p in enumerate(row)} <= played


def test_the_harness_servo_model_steps_like_the_simulator(firmware):
    """Group A moves and PWM runs of the emulated servos track SimBackend's within a degree."""
    alone = ml.SimBackend("rrr-scara")
    with SimulatedMega(servos=alone.servos) as relay:
        backend = relay.backend()
        backend.move_to([40, -30, 60], 20)
        backend.wait(2.0)
        alone.move_to([40, -30, 60], 20)
        alone.wait(2.0)
        np.testing.assert_allclose(relay.bus.angles(), alone._pos, atol=1.0)
        assert relay.bus.moves()[-3:] and {m[1:] for m in relay.bus.moves()[-3:]} == {(1, 40, 20), (2, -30, 20), (3, 60, 20)}


# ---- the defects of protocol 1, each shown fixed ---------------------------------------------

def test_a_silent_servo_stops_every_servo_within_50_ms(relay):
    """Streaming SP n 20 40 -40 40, signs flipping every 400 ms: servo 1 falls silent at 0.6 s.
    Every servo gets PWM 0 within 50 ms, nothing moves after, and FAULT SERVO 1 says why."""
    relay.configure(SCARA_LIMITS)
    rows = [(20, *(s * np.array([40, -40, 40]))) for s in np.repeat([1, -1] * 4, 20)]
    quiet_at = relay.bus.now() + 0.7
    relay.silence(1, quiet_at)
    replies = stream(relay, rows, end=True)
    zeros = first_zero_after(relay, quiet_at)
    assert set(zeros) == {1, 2, 3}, (zeros, kinds(replies)[-5:])
    assert max(zeros.values()) - quiet_at <= 0.050, zeros
    after = [p for t, _, p in relay.bus.pwm_frames(with_times=True) if t > max(zeros.values())]
    assert not any(after), "nothing may move after the fault"
    assert "FAULT SERVO 1" in kinds(replies)
    print(f"\nsilent servo: every servo at PWM 0 {1000 * (max(zeros.values()) - quiet_at):.1f} ms after it fell silent")
    relay.replies(0.1)
    assert [k for k in kinds(relay.command("GO")) if k.startswith("ERR")] == ["ERR BUSY FAULT"], "the fault is latched"


def test_every_servo_gets_every_setpoint_at_10_ms(relay):
    """Round robin on the bus: with 10 ms setpoints every servo receives every one (protocol 1
    delivered 399/140/96 of 400: the lowest id always went first)."""
    relay.configure(SCARA_LIMITS)
    rows = [(10, *(((-1) ** i) * np.array([20 + i % 7, 30 + i % 5, 25 + i % 3]))) for i in range(300)]
    replies = stream(relay, rows, window=6, seconds=30)
    assert "DONE" in kinds(replies), kinds(replies)[-5:]
    for dev in (1, 2, 3):
        got = [p for d, p in relay.bus.pwm_frames() if d == dev and p]
        assert got == [int(row[dev]) for row in rows], (dev, len(got), len(rows))


def test_beyond_the_bus_limit_the_servos_share_the_bus_evenly(relay):
    """With 4 ms setpoints (more than the bus carries) every servo still gets the same share,
    each the latest value: none is starved (protocol 1 at 5 ms: 477/26/6 of 800). Wide limits:
    the servos drift as only some setpoints reach them."""
    relay.configure(((-1800, 1800),) * 3)
    rows = [(4, *(((-1) ** (i // 3)) * np.array([20 + i % 7, 30 + i % 5, 25 + i % 3]))) for i in range(500)]
    replies = stream(relay, rows, window=6, seconds=30)
    assert "DONE" in kinds(replies), kinds(replies)[-5:]
    counts = []
    for dev in (1, 2, 3):
        got = [p for d, p in relay.bus.pwm_frames() if d == dev and p]
        sent = iter(int(row[dev]) for row in rows)
        assert all(any(p == s for s in sent) for p in got), "each frame carries a setpoint, in order"
        counts.append(len(got))
    print(f"\n4 ms setpoints: servos 1/2/3 received {counts[0]}/{counts[1]}/{counts[2]} of {len(rows)}")
    assert min(counts) >= 0.95 * max(counts), counts


def test_a_stop_after_300_status_requests_acts_within_10_ms(relay):
    """'!' after 300 '?' in one write, while playing: PWM 0 reaches every servo within 10 ms of
    the '!', STOPPED follows, and the '?'s coalesce into a few status reports."""
    relay.configure(SCARA_LIMITS)
    stream(relay, [(1000, 15, -15, 15)] * 3, end=False, go_after=3, keep_alive=0.3)
    relay.send(b"?" * 300 + b"!")
    replies = relay.replies(0.3)
    bang = relay.bus.host_bytes(b"!")
    assert len(bang) == 1, bang
    zeros = first_zero_after(relay, bang[0])
    assert set(zeros) == {1, 2, 3}, zeros
    assert max(zeros.values()) - bang[0] <= 0.010, (bang, zeros)
    print(f"\nstop after 300 '?': every servo at PWM 0 {1000 * (max(zeros.values()) - bang[0]):.2f} ms after the '!'")
    assert "STOPPED" in kinds(replies)
    assert 1 <= sum(r.kind == "S" for r in replies) <= 60, "the '?'s coalesce"


def test_closing_the_host_port_with_1_s_buffered_stops_within_150_ms(relay):
    """The heartbeat watchdog does not wait for the buffer: the host port closed mid-stream with
    a second of setpoints buffered, every servo gets PWM 0 within 150 ms of the host's last byte."""
    relay.configure(SCARA_LIMITS)
    stream(relay, [(200, 15, -15, 15)] * 6, end=False, go_after=6)
    relay.host.close()
    time.sleep(0.6)
    last_byte = max(relay.bus.host_bytes())
    zeros = first_zero_after(relay, last_byte)
    assert set(zeros) == {1, 2, 3}, zeros
    assert max(zeros.values()) - last_byte <= 0.150, (last_byte, zeros)
    print(f"\nhost port closed: every servo at PWM 0 {1000 * (max(zeros.values()) - last_byte):.1f} ms after the last byte")
    assert any(text.startswith("FAULT TIMEOUT") for _, text in relay.bus.host_lines())


@pytest.mark.parametrize("pwm", [60, 120, 255])
def test_a_setpoint_toward_a_limit_never_passes_it_by_more_than_3_deg(relay, pwm):
    """Joint 1 driven toward +100° at full PWM for 2 s: the relay's prediction (angle, speed,
    braking distance) stops every servo before the limit, and FAULT LIMIT 1 says why.
    (Protocol 1 checked limits after the fact: 117°, 141°, 140° at PWM 60, 120, 255.)"""
    relay.configure(SCARA_LIMITS)
    replies = stream(relay, [(1000, pwm, 0, 0)] * 2, end=False, go_after=2, keep_alive=2.0)
    replies += relay.replies(0.3)
    q = relay.bus.recording().q
    print(f"\nPWM {pwm} toward +100°: joint 1 peaked at {q[:, 0].max():.1f}°")
    assert q[:, 0].max() <= 100 + 3, q[:, 0].max()
    assert "FAULT LIMIT 1" in kinds(replies)
    assert [p for _, p in relay.bus.pwm_frames()[-3:]] == [0, 0, 0]


def test_frames_with_nul_or_other_bytes_get_err_parse(relay):
    """The CRC covers the bytes as sent, and so does the parser: a NUL or any byte outside
    printable ASCII in a body is ERR PARSE; CRC digits are lowercase only."""
    relay.configure(SCARA_LIMITS)

    def framed(body: bytes) -> bytes:
        return body + b"*" + f"{proto.crc8(body):02x}".encode() + b"\n"

    assert framed(b"HELLO\x00junk") == b"HELLO\x00junk*e0\n" and framed(b"GO\x00GO") == b"GO\x00GO*72\n"
    for body in (b"HELLO\x00junk", b"GO\x00GO", b"READ\x01", b"READ\x7f", b"TEL \xb220", b"HELLO\t"):
        relay.send(framed(body))
        assert kinds(relay.replies(0.2)) == ["ERR PARSE"], body
    upper = framed(b"SP 0 20 10 -8 0").replace(b"*b7", b"*B7")
    relay.send(upper)
    assert kinds(relay.replies(0.2)) == ["ERR CRC"]
    assert not any(p for _, p in relay.bus.pwm_frames()), "no bad frame may move a servo"
    assert kinds(relay.command("READ"))[0].startswith("OK READ")


# ---- safety and errors the host must say right ------------------------------------------------

def test_an_underrun_stops_every_servo_at_once(relay):
    """SP and GO, the host alive but no END: when the buffer runs dry every servo gets PWM 0 at
    once and FAULT UNDERRUN is latched."""
    relay.configure(SCARA_LIMITS)
    replies = stream(relay, [(200, 40, -40, 30)], end=False, go_after=1, keep_alive=0.6)
    frames = relay.bus.pwm_frames(with_times=True)
    started = min(t for t, _, p in frames if p != 0)
    zeros = first_zero_after(relay, started)
    assert set(zeros) == {1, 2, 3}
    assert max(zeros.values()) - started <= 0.2 + 0.01, (started, zeros)
    assert "FAULT UNDERRUN" in kinds(replies), kinds(replies)


def test_garbage_and_bad_frames_get_error_replies_and_change_nothing(relay):
    rng = random.Random(7)
    relay.configure(SCARA_LIMITS)
    bad = [
        b"HELLO*36\n",  # wrong CRC
        b"HELLO\n",  # no CRC
        b"SP 0 20 10 -8*" + f"{proto.crc8(b'SP 0 20 10 -8'):02x}".encode() + b"\n",  # too few PWMs
        proto.encode("SP 0 20 999 0 0"),  # PWM out of range
        proto.encode("JUMP 1 2 3"),  # unknown command
        proto.encode("MOVE 500 0 0 25"),  # beyond joint 1's limit
        b"X" * 80 + b"\n",  # too long
    ]
    for frame in bad:
        relay.send(frame)
        replies = relay.replies(0.3)
        assert replies and all(r.kind == "ERR" for r in replies), (frame, kinds(replies))
    noise = bytes(rng.randrange(256) for _ in range(300)).replace(b"!", b".").replace(b"?", b".")
    relay.send(noise + b"\n")
    relay.replies(0.5)
    relay.send(b"SP 0 2")  # truncated: no end of line
    time.sleep(0.1)
    relay.send(b"\n")
    assert all(r.kind in ("ERR", "UNREADABLE") for r in relay.replies(0.3))
    assert not any(p for _, p in relay.bus.pwm_frames()), "no bad frame may move a servo"
    assert "OK HELLO morolab-relay 5 3 128" in kinds(relay.command("HELLO"))
    assert kinds(relay.command("READ"))[0].startswith("OK READ")


def test_an_unanswering_servo_is_reported_while_idle(firmware):
    with SimulatedMega(silent={2}) as r:
        r.configure(SCARA_LIMITS)
        replies = kinds(r.command("READ", 0.5))
        assert "WARN SERVO 2" in replies and any(k.startswith("OK READ") for k in replies), replies
        assert "OK HELLO morolab-relay 5 3 128" in kinds(r.command("HELLO"))  # still answering the host


def test_move_to_beyond_a_limit_is_said_at_once(relay):
    backend = relay.backend()
    with pytest.raises(ml.relay.RelayError, match=r"joint 1's target is outside its limits \[-100, 100\]°") as err:
        backend.move_to([150, 0, 0])
    assert err.value.code is proto.Code.ERR_LIMIT
    assert not relay.bus.moves(), "nothing may move"


def test_the_palletisers_rule_is_sent_and_enforced(booted):
    booted.reset(start=(0, 75, -25), robot="palletiser")
    relay = booted
    backend = relay.backend()
    relay.sync()
    lines = [text for _, text in relay.bus.host_lines()]
    assert any(t.startswith("OK LIM 2 0 115") for t in lines) and any(t.startswith("OK SUM 2 3 -45 70") for t in lines)
    with pytest.raises(ml.relay.RelayError, match="joint 3's target is outside"):
        backend.move_to([0, 100, 20])  # each joint inside its limits, but 90 - q2 - q3 = -30 breaks the rule
    backend.move_to([10, 80, -30], 20)
    backend.wait(1.5)
    np.testing.assert_allclose(backend.angles(), [10, 80, -30], atol=1.5)


def test_reconnecting_while_the_relay_plays_stops_it_and_says_so(relay):
    backend = relay.backend()
    backend.send([20, -20, 20])
    with pytest.raises(ml.relay.RelayError, match=r"was in state DRIVE when morolab connected.*every servo got PWM 0"):
        relay.backend()
    relay.replies(0.2)
    relay.sync()
    assert [p for _, p in relay.bus.pwm_frames()[-3:]] == [0, 0, 0]
    assert relay.backend().joints == 3  # and the next connection works


def test_a_servo_lost_during_run_raises_with_the_recording(relay):
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 20)
    backend = relay.backend()
    relay.silence(2, relay.bus.now() + 0.4)
    with pytest.raises(ml.relay.RelayError, match="FAULT SERVO 2: servo 2 stopped answering") as err:
        backend.run(sched)
    assert err.value.code is proto.Code.FAULT_SERVO
    assert err.value.recording is not None and len(err.value.recording.t) > 5
    relay.sync()
    assert [p for _, p in relay.bus.pwm_frames()[-3:]] == [0, 0, 0]


def test_a_held_pwm_holds_while_the_host_waits_and_stops_when_it_goes_quiet(relay):
    backend = relay.backend()
    backend.send([10, 0, 0])
    t_start = next(t for t, text in reversed(relay.bus.host_lines()) if text.startswith("OK PWM"))
    backend.wait(1.0)
    q, t_end = relay.bus.angles()[0], relay.bus.now()
    assert not any(p == 0 for t, dev, p in relay.bus.pwm_frames(with_times=True) if t > t_start and dev == 1)
    assert q > 30 * (t_end - t_start - 0.1), "the PWM held for the whole wait (the relay's watchdog was fed)"
    time.sleep(0.5)  # the program goes quiet
    with pytest.raises(ml.relay.RelayError, match="FAULT TIMEOUT: the host sent nothing"):
        backend.wait(0.1)
    backend.stop()
    assert backend.is_still()
    backend.close()
    backend.close()  # idempotent
    assert "closed" in repr(backend)


def test_a_pwm_right_after_our_own_pwm_0_is_never_refused(relay):
    """Stepping's rhythm: drive, PWM 0, and at once the next drive, twenty times. The PWM 0 went
    out without waiting for its OK, and the stop the next send begins with overtook it, so the
    relay refused it as sent before a stop (ERR SEQ); the backend now takes its answer first."""
    backend = relay.backend()
    for k in range(20):
        backend.send([10 * (-1) ** k, 0, 0])
        backend.wait(0.03)
        backend.send([0, 0, 0])
    backend.wait(0.1)
    backend.stop()
    relay.sync()
    refused = [text for _, text in relay.bus.host_lines() if text.startswith("ERR")]
    assert not refused, refused
    assert len([t for t, text in relay.bus.host_lines() if text.startswith("OK PWM")]) == 40


def test_min_velocity_stepping_runs_against_the_relay(booted):
    """The paper's stepping line needs angle feedback: here it reads the servos through the
    firmware (READ) and commands them through it, and the real servos end on the line's end: each
    joint within 2.5 deg of its goal, what the method allows (a reading's whole-degree cell, and
    v_min's travel, about 37 deg/s at PWM 8, over the 40 ms from a reading past the target to its
    PWM 0 on the bus: a telemetry period, a poll, a frame). (The TCP had been held within 3 mm,
    tighter than that allows: runs on the simulator end 2.0-2.7 mm off, through the relay 1.4-4.3.)"""
    import warnings

    robot = ml.robot("rrr-scara")
    start = np.array([161.37, -113.63, 0.0])
    goal = start + [0.0, 40.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        booted.reset(start=robot.ik(start), robot="rrr-scara")
        rec = ml.linear_stepping(booted.backend(), start, goal, resolution=5)
        truth = booted.bus.recording()
    assert rec.metrics()["stops"] > 3
    assert np.abs(truth.q[-1] - robot.ik(goal)).max() <= 2.5, (truth.q[-1], robot.ik(goal))


def test_a_plan_that_does_not_start_where_the_robot_stands_is_refused(booted):
    booted.reset(start=(30.0, 0.0, 0.0), robot="rrr-scara")
    mega = booted
    with pytest.raises(ml.relay.RelayError, match=r"the robot stands at \[30, 0, 0\]° but the plan starts at \[0.0, 0.0, 0.0\]°"):
        mega.backend().run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
    assert not any(p for _, p in mega.bus.pwm_frames()), "nothing may move"


# ---- fuzzing -----------------------------------------------------------------------------------

def test_fuzz_10000_frames(firmware):
    """10,000 random and mutated frames (seed 2026, the relay in free-running simulation): every
    line gets exactly one reply, no bad frame moves a servo, and the relay answers after."""
    from fuzz_relay import fuzz

    report = fuzz(frames=10_000, seed=2026, budget_s=60.0)
    print(f"\n{report}")
    assert report.frames >= 10_000
    assert report.replies == report.lines, report
    assert report.nonzero_pwm == 0, report
    assert report.answers_after, report
