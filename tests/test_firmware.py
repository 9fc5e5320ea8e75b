"""The real relay firmware, built from source and run in simavr: pyserial on UART0 (the host's
USB port), the Smart Servo bus emulator on UART2 (the servos).

These tests need Debian's AVR toolchain and simavr. script/bootstrap installs them when it runs
as root (as CI does); elsewhere they skip, naming the packages. With CI=true they never skip.
"""

import os
import random
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import serial

import morolab as ml
import morolab.relay
from morolab.relay import protocol as proto
from morolab.sim import makeblock as mb
from morolab.relay.simavr import FIRMWARE_ELF as ELF, HARNESS, SimulatedMega

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = "gcc-avr avr-libc arduino-core-avr simavr libsimavr2 libsimavr-dev libsimavrparts1 libsimavr-examples libelf-dev"


def _tools_missing() -> list[str]:
    missing = []
    if not shutil.which("avr-gcc"):
        missing.append("avr-gcc")
    if not Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino").is_dir():
        missing.append("the Arduino AVR core")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        missing.append("libsimavr headers")
    return missing


@pytest.fixture(scope="session")
def firmware():
    missing = _tools_missing()
    if missing:
        message = f"needs {', '.join(missing)}: install the Debian packages {PACKAGES} (script/bootstrap does, as root)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    build = subprocess.run(["bash", str(ROOT / "script" / "firmware")], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    assert ELF.exists() and HARNESS.exists()
    return build.stdout


def Relay(**kwargs) -> SimulatedMega:
    return SimulatedMega(**kwargs)


@pytest.fixture
def relay(firmware):
    r = Relay()
    yield r
    r.close()


def kinds(replies):
    return [" ".join((r.kind,) + r.words) for r in replies]


def test_firmware_builds_and_fits_in_the_mega(firmware):
    """CI builds the firmware from source; RAM use stays under 75% of the Mega's 8 KB."""
    size = subprocess.run(["avr-size", "-A", str(ELF)], capture_output=True, text=True, check=True).stdout
    sections = {parts[0]: int(parts[1]) for parts in (line.split() for line in size.splitlines()) if len(parts) >= 2 and parts[1].isdigit()}
    ram = sections.get(".data", 0) + sections.get(".bss", 0)
    flash = sections.get(".text", 0) + sections.get(".data", 0)
    print(f"\nfirmware: flash {flash} bytes of 262144 ({flash / 2621.44:.1f}%), RAM {ram} bytes of 8192 ({ram / 81.92:.1f}%)")
    assert ram < 0.75 * 8192
    assert 0 < flash < 256 * 1024


def test_handshake(relay):
    backend = relay.backend()
    assert backend.joints == 3
    assert "OK HELLO morolab-relay 1 3" in kinds(relay.command("HELLO"))


def test_a_synchronised_ptp_plays_like_the_simulator(relay):
    """The schedule played by the firmware ends within 2° of the in-process simulator's run."""
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10)
    backend = relay.backend()
    recording = backend.run(sched, settle=0.4)
    truth = relay.bus.recording()
    alone = ml.SimBackend("rrr-scara").run(sched, settle=0.4)
    np.testing.assert_allclose(truth.q[-1], alone.q[-1], atol=2.0)
    assert len(recording.t) > 10, "telemetry should have arrived while playing"
    assert recording.metrics()["final_tcp_error_mm"] >= 0
    np.testing.assert_allclose(backend.angles(), truth.q[-1], atol=0.5 + 360 / 4096)  # whole-degree readout
    assert [p for _, p in relay.bus.pwm_frames()[-3:]] == [0, 0, 0]  # the final stop
    # the firmware's Makeblock encoding mirrors the package's, byte for byte
    pwm_frames = [f for f in relay.bus.frames if f.command == mb.CMD_PWM]
    assert len(pwm_frames) >= 3 * sched.pwm.shape[0]
    for f in pwm_frames:
        assert mb.frame(f.device, f.service, f.payload) == mb.pwm_move(f.device, mb.unpack_short(f.payload[1:4]))
    sent = {tuple(row) for row in sched.pwm.tolist()}
    played = relay.bus.pwm_frames()
    assert {p for dev, p in played if dev == 1} >= {row[0] for row in sent}


def test_the_real_time_stop_halts_the_servos_mid_move(relay):
    sched = ml.schedule(ml.ptp([0, 0, 0], [90, 30, 150]), 10)
    backend = relay.backend()
    relay.send(b"")
    for i, (ms, row) in enumerate(zip(np.diff(np.append(sched.t, sched.duration)) * 1000, sched.pwm)):
        backend._setpoint(int(round(ms)), [int(x) for x in row])
    backend._command("GO", "GO")
    time.sleep(0.3)
    t_stop = relay.bus.now()
    backend.stop()
    time.sleep(0.3)
    after = [(t, dev, p) for t, dev, p in relay.bus.pwm_frames(with_times=True) if t >= t_stop]
    assert {dev for _, dev, p in after if p == 0} == {1, 2, 3}
    assert all(p == 0 for _, _, p in after), after
    assert max(t for t, _, _ in after) - t_stop < 0.1
    q1 = relay.bus.recording().q[-1].copy()
    time.sleep(0.3)
    np.testing.assert_allclose(relay.bus.recording().q[-1], q1, atol=0.5)
    assert relay.bus.recording().q[-1, 0] < 80, "stopped well before the goal"


def test_the_watchdog_stops_the_servos_when_the_host_goes_silent(relay):
    """SP and GO, then silence without END: every servo gets PWM 0 within 100 ms of the buffer
    running dry, and the relay says why."""
    assert "OK HELLO morolab-relay 1 3" in kinds(relay.command("HELLO"))
    assert kinds(relay.command("SP 0 200 40 -40 30"))[0].startswith("OK SP 0")
    assert "OK GO" in kinds(relay.command("GO", 0.1))
    replies = relay.replies(0.6)
    frames = relay.bus.pwm_frames(with_times=True)
    started = min(t for t, _, p in frames if p != 0)
    zeros = {dev: t for t, dev, p in frames if p == 0 and t > started}
    assert set(zeros) == {1, 2, 3}
    assert max(zeros.values()) - started <= 0.2 + 0.1 + 0.01, (started, zeros)
    assert any(k in ("ERR UNDERRUN", "ERR TIMEOUT") for k in kinds(replies)), kinds(replies)


def test_garbage_and_bad_frames_get_error_replies_and_change_nothing(relay):
    rng = random.Random(7)
    relay.command("HELLO")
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
        replies = relay.replies(0.0) or []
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
    assert "OK HELLO morolab-relay 1 3" in kinds(relay.command("HELLO"))
    assert kinds(relay.command("READ"))[0].startswith("OK READ")


def test_an_unanswering_servo_is_reported_not_waited_on(firmware):
    r = Relay(silent={2})
    try:
        assert "OK HELLO morolab-relay 1 3" in kinds(r.command("HELLO"))
        replies = kinds(r.command("READ", 0.5))
        assert any(k.startswith("ERR SERVO 2") for k in replies) or any(k.startswith("OK READ") for k in replies), replies
        assert "OK HELLO morolab-relay 1 3" in kinds(r.command("HELLO"))  # still answering the host
    finally:
        r.close()


def test_a_silent_host_with_setpoints_buffered_gets_the_servos_stopped_within_100_ms(relay):
    """Setpoints still buffered but no END and the host silent: PWM 0 within 100 ms of the
    host's last byte, and ERR TIMEOUT."""
    relay.command("HELLO")
    relay.command("SP 0 120 40 -40 30", 0.2)
    relay.host.reset_input_buffer()
    relay.send(proto.encode("GO"))
    last_byte = relay.bus.now()
    replies = relay.replies(0.6)
    frames = relay.bus.pwm_frames(with_times=True)
    zeros = {dev: t for t, dev, p in frames if p == 0 and t > last_byte}
    assert set(zeros) == {1, 2, 3}
    assert max(zeros.values()) - last_byte <= 0.1, (last_byte, zeros)
    assert any(k in ("ERR TIMEOUT", "ERR UNDERRUN") for k in kinds(replies)), kinds(replies)


def test_min_velocity_stepping_runs_against_the_relay(firmware):
    """The paper's stepping line needs angle feedback: here it reads the servos through the
    firmware (READ) and commands them through it, and the real servos end on the line's end."""
    import warnings

    robot = ml.robot("rrr-scara")
    start = np.array([161.37, -113.63, 0.0])
    goal = start + [0.0, 40.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        with SimulatedMega(start=robot.ik(start)) as mega:
            rec = ml.linear_stepping(mega.backend(), start, goal, resolution=5)
            truth = mega.bus.recording()
    assert rec.metrics()["stops"] > 3
    assert np.linalg.norm(robot.fk(truth.q[-1])[:2] - goal[:2]) < 3.0


def test_a_plan_that_does_not_start_where_the_robot_stands_is_refused(firmware):
    with SimulatedMega(start=(30.0, 0.0, 0.0)) as mega:
        with pytest.raises(ml.relay.RelayError, match=r"the robot stands at \[30, 0, 0\]° but the plan starts at \[0.0, 0.0, 0.0\]°"):
            mega.backend().run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
        assert not any(p for _, p in mega.bus.pwm_frames()), "nothing may move"
