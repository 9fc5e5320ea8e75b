"""PLAY, the relay playing a schedule the host streams as setpoints (SP rows), checked as it is
checked in TRACK and DRIVE: an honest schedule that reverses its joints again and again never trips
the following check, and a joint blocked while the setpoints stream in is a fault within 1 s.

In PLAY every setpoint sends its PWMs again, however long they have held, and the relay's dead
reckoning runs on a clock of its own that may lag the bus's by a millisecond. Both once broke the
following check: a PWM sent after the reckoning's last step counted as held for 49 days (an
unsigned difference), so at a reversal the slowest motor's speed the new way was taken at once
while the joint still coasted the old way (FAULT FOLLOW on about one reversal in four); and every
resend restarted the PWM's hold, so with setpoints shorter than 150 ms a blocked joint was never
seen by it.

Times are the harness's simulated time.
"""

import time

import numpy as np
import pytest

import morolab as ml

from morolab.relay import protocol as proto
from test_firmware import kinds, stream
from test_firmware_faults import SCARA, drive, outcome, past_limit

WIDE = ((-1800, 1800),) * 3


def reversals(ms: int, pwm, legs: int, leg_ms: int):
    """SP rows of ``ms`` each: the PWMs ``pwm`` (one per joint), their signs flipping every
    ``leg_ms``, ``legs`` legs."""
    per_leg = leg_ms // ms
    return [(ms, *(int(s) * np.asarray(pwm))) for s in np.repeat([1, -1] * (legs // 2), per_leg)]


@pytest.mark.parametrize("ms, pwm, leg_ms", [
    (20, (40, -40, 40), 300),
    (10, (60, 25, -50), 250),
    (30, (-30, 70, 15), 360),
])
def test_honest_reversals_streamed_as_setpoints_never_trip_a_check(relay, ms, pwm, leg_ms):
    """Twelve reversals of every joint, the setpoints streamed at 10-30 ms: the play ends DONE,
    with no fault. (Before the fix, each of the three failed with FAULT FOLLOW.)"""
    relay.configure(WIDE)
    replies = stream(relay, reversals(ms, pwm, 12, leg_ms), end=True, seconds=20)
    said = kinds(replies)
    assert not [k for k in said if k.startswith(("FAULT", "ERR"))], said[-5:]
    assert "DONE" in said, said[-5:]


@pytest.mark.parametrize("joint, pwm, ms, after", [(1, (40, 0, 0), 20, 0.5), (2, (0, -60, 0), 10, 0.4),
                                                   (3, (0, 0, 25), 30, 0.6), (1, (50, -30, 30), 20, 0.35)])
def test_a_joint_blocked_while_setpoints_stream_is_a_fault_within_1_s(relay, joint, pwm, ms, after):
    """Setpoints of 10-30 ms, all the same PWM (the steady part of a schedule), the joint's shaft
    held ``after`` s into the play: FAULT FOLLOW names it, and every servo is at PWM 0 within 1 s
    of the block. (Wide limits: the limit checks are not what is tried. Before the fix, two of
    the four ended DONE, the joint held all along.)"""
    relay.configure(WIDE)
    rows = [(ms, *pwm)] * (2500 // ms)
    onset = relay.bus.now() + 0.1 + after  # (the play starts some 0.05-0.1 s from now)
    relay.block(joint, onset)
    replies = stream(relay, rows, end=True, seconds=10)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    faults = [r for r in replies if r.kind == "FAULT"]
    assert faults and faults[0].code is proto.Code.FAULT_FOLLOW and faults[0].joint == joint, kinds(replies)[-5:]
    print(f"\nPLAY {pwm} at {ms} ms setpoints, joint {joint} blocked: {end} {1000 * (t_end - onset):.0f} ms after")
    assert stopped is not None and stopped - onset <= 1.0, (stopped, onset)
    assert past_limit(peak, low, WIDE) <= 3.0


# ---- a readout that sticks while the setpoints stream: no joint past its limit ---------------------


@pytest.mark.parametrize("rows", [
    [(40, 40, 0, 0), (40, 0, 0, 0)] * 40,    # pulses at PWM 40 with PWM 0 between (was 219 deg past)
    [(40, 40, 0, 0), (40, 5, 0, 0)] * 40,    # ... a dead-band PWM between (was 334 deg past)
    [(60, 14, 0, 0), (60, 0, 0, 0)] * 30,    # ... at PWM 14 (was 18 deg past)
], ids=["40-0", "40-5", "14-0"])
def test_a_readout_that_sticks_under_a_pulsed_drive_stops_the_joint_before_its_limit(relay, rows):
    """Joint 1 from 40 deg toward its +100 deg limit in pulses, its readout stuck 0.2 s into the
    play: the fast reckoning, no longer pulled back by a reading that repeats the last, meets the
    limit first, and every servo stops with no joint more than 3 deg past its limit (the first
    three went on to 434, 319 and 118 deg when every reading pulled it back)."""
    relay.reset(start=(40, 0, 0))
    relay.configure(SCARA)
    onset = relay.bus.now() + 0.1 + 0.2  # (the play starts some 0.05-0.1 s from now)
    relay.stick(1, onset)
    replies = stream(relay, rows, end=True, seconds=15)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    faults = [r for r in replies if r.kind == "FAULT"]
    print(f"\nstuck under pulses {rows[0][1]}/{rows[1][1]}: {end}, joint 1 peaked at {peak[0]:.1f} deg")
    assert faults and faults[0].joint == 1, kinds(replies)[-5:]
    assert past_limit(peak, low, SCARA) <= 3.0, peak


@pytest.mark.parametrize("after", [0.95, 1.0, 1.05])
def test_a_readout_that_sticks_near_the_limit_under_a_steady_stream_stops_the_joint_before_it(relay, after):
    """PWM 30 streamed from -40 deg toward +100, the readout stuck some 15-20 deg short of the
    limit: every servo stops with no joint more than 3 deg past it (it went 4-7 deg past when a
    repeated reading pulled the fast reckoning back)."""
    relay.reset(start=(-40, 0, 0))
    relay.configure(SCARA)
    onset = relay.bus.now() + 0.1 + after
    relay.stick(1, onset)
    replies = stream(relay, [(20, 30, 0, 0)] * 150, end=True, seconds=15)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    print(f"\nPWM 30, stuck {after:g} s in: {end}, joint 1 peaked at {peak[0]:.1f} deg")
    assert any(r.kind == "FAULT" for r in replies), kinds(replies)[-5:]
    assert past_limit(peak, low, SCARA) <= 3.0, peak


def flicker(mega, joint, at, seconds, step=0.02):
    """From ``at``, servo ``joint``'s readings ``+1, -1, 0`` deg off in turn, ``step`` s each (a
    stuck readout whose last digit still flickers, as a noisy encoder's does at a degree's edge)."""
    for i in range(int(seconds / step)):
        a = at + i * step
        mega.offset(joint, a, (1, -1, 0)[i % 3], until=a + step)


@pytest.mark.parametrize("back, flickers", [(-12, False), (-12, True), (-6, False), (-6, True)],
                         ids=["-12", "-12 flickering", "-6", "-6 flickering"])
def test_a_readout_that_sticks_under_a_dither_biased_toward_the_limit_stops_the_joint_before_it(relay, back,
                                                                                               flickers):
    """Joint 1 from 0 deg toward +100 in a dither biased toward the limit, PWM 30 for 20 ms and
    ``back`` for 10 ms (-6: inside the dead band), its readout stuck 0.35 s in (and flickering by a
    degree): every servo stops with no joint more than 3 deg past its limit. (It went on to
    234-290 deg, DONE: any PWM against the fast reckoning let a repeated reading pull it back, and
    a reading a degree up counted as news of the joint.)"""
    relay.configure(SCARA)
    onset = relay.bus.now() + 0.1 + 0.35
    relay.stick(1, onset)
    if flickers:
        flicker(relay, 1, onset, 3.0)
    replies = stream(relay, [(20, 30, 0, 0), (10, back, 0, 0)] * 100, end=True, seconds=15)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    print(f"\nstuck under a dither 30/{back}{' flickering' if flickers else ''}: {end}, "
          f"joint 1 peaked at {peak[0]:.1f} deg")
    assert any(r.kind == "FAULT" for r in replies), kinds(replies)[-5:]
    assert past_limit(peak, low, SCARA) <= 3.0, peak


def test_a_readout_that_sticks_under_a_biased_dither_in_drive_stops_the_joint_before_its_limit(relay):
    """The same in DRIVE, the host sending PWM 30 and -12 in turn (20 and 10 ms of wall time), the
    readout stuck 0.35 s in: a fault, and no joint more than 3 deg past its limit."""
    relay.configure(SCARA)
    backend = relay.backend()
    backend.send([30, 0, 0])
    t_start = next(t for t, text in reversed(relay.bus.host_lines()) if text.startswith("OK PWM"))
    relay.stick(1, t_start + 0.35)
    err = None
    try:
        for _ in range(100):
            backend.send([30, 0, 0])
            backend.wait(0.02)
            backend.send([-12, 0, 0])
            backend.wait(0.01)
    except ml.relay.RelayError as caught:
        err = caught
    else:
        backend.stop()
    end, t_end, stopped, peak, low = outcome(relay, t_start)
    print(f"\nDRIVE dither 30/-12, stuck: {end}, joint 1 peaked at {peak[0]:.1f} deg")
    assert err is not None and err.code in (proto.Code.FAULT_LIMIT, proto.Code.FAULT_FOLLOW), err
    assert past_limit(peak, low, SCARA) <= 3.0, peak


@pytest.mark.parametrize("rows", [
    [(10, 30, 0, 0), (10, -30, 0, 0)] * 150,
    [(20, 14, 0, 0), (20, -14, 0, 0)] * 75,
    [(30, 9, 0, 0), (30, -9, 0, 0)] * 50,
], ids=["30", "14", "9"])
def test_a_balanced_dither_about_a_goal_near_the_limit_is_no_fault(relay, rows):
    """A host loop dithering about a goal 30 deg short of the limit, the PWM flipping every 10-30
    ms: DONE, no fault (the fast reckoning, which leads the way it last went, is pulled back by
    the readings, the drive netting nothing either way)."""
    relay.reset(start=(70, 0, 0))
    relay.configure(SCARA)
    said = kinds(stream(relay, rows + [(200, 0, 0, 0)], end=True, seconds=10))
    assert "DONE" in said and not [k for k in said if k.startswith("FAULT")], said[-4:]


@pytest.mark.parametrize("on_s, halt", [(0.045, "stop"), (0.045, "pwm 0"), (0.03, "stop")])
def test_a_readout_stuck_across_many_short_drives_stops_the_joint_before_its_limit(relay, on_s, halt):
    """Joint 1 from 40 deg toward +100 in sixty DRIVEs of 30-45 ms at PWM 30, each ended by '!'
    (or PWM 0) and the next begun at once, its readout stuck from the start: a fault, and no joint
    more than 3 deg past its limit. (Each new motion started the fast reckoning afresh at the stuck
    reading: 238 deg past, no fault.)"""
    relay.reset(start=(40, 0, 0))
    relay.configure(SCARA)
    relay.stick(1, relay.bus.now())
    backend = relay.backend()
    t_start = relay.bus.now()
    err = None
    try:
        for _ in range(60):
            backend.send([30, 0, 0])
            backend.wait(on_s)
            if halt == "stop":
                backend.stop()
            else:
                backend.send([0, 0, 0])
    except ml.relay.RelayError as caught:
        err = caught
    backend.stop()
    end, t_end, stopped, peak, low = outcome(relay, t_start)
    print(f"\nsixty drives of {1000 * on_s:.0f} ms, {halt} between, stuck: {end}, joint 1 peaked at {peak[0]:.1f}")
    assert err is not None and err.code in (proto.Code.FAULT_LIMIT, proto.Code.FAULT_FOLLOW), err
    assert past_limit(peak, low, SCARA) <= 3.0, peak


def test_after_a_limit_fault_on_a_stuck_readout_the_joint_may_still_be_driven_away(relay):
    """The fast reckoning carried over a stop keeps the joint where it may have gone: after a fault
    on a stuck readout, driving on toward the limit faults again within 0.1 s (FAULT LIMIT), and
    driving away from it is allowed."""
    relay.reset(start=(40, 0, 0))
    relay.configure(SCARA)
    relay.stick(1, relay.bus.now())
    backend = relay.backend()
    with pytest.raises(ml.relay.RelayError, match="FAULT"):
        backend.send([30, 0, 0])
        backend.wait(5.0)
    backend.stop()
    again = relay.bus.now()
    with pytest.raises(ml.relay.RelayError, match="FAULT LIMIT 1"):
        backend.send([30, 0, 0])
        backend.wait(1.0)
    t_go = next(t for t, text in relay.bus.host_lines() if t > again and text.startswith("OK PWM"))
    t_fault = next(t for t, text in relay.bus.host_lines() if t > again and text.startswith("FAULT"))
    assert t_fault - t_go <= 0.1, t_fault - t_go
    backend.stop()
    backend.send([-30, 0, 0])
    backend.wait(0.3)
    backend.stop()
    relay.sync()
    assert not [t for t, text in relay.bus.host_lines() if t > t_fault + 0.05 and text.startswith("FAULT")]


@pytest.mark.parametrize("pwm", [6, 7])
def test_a_readout_that_sticks_at_a_pwm_a_low_dead_band_servo_turns_at_stops_the_joint(firmware, pwm):
    """Perturbed set 5, whose joint 2 turns from PWM 6: held at PWM 6 or 7 toward its +100 deg
    limit from 60 deg, its readout stuck from the start: a fault, and no joint more than 3 deg past
    its limit. (The relay took PWMs below 8 for standing: 74 deg past, no fault.)"""
    from morolab.relay.simavr import SimulatedMega
    from morolab.sim.servo import perturbed_servo_set

    with SimulatedMega(start=(0, 60, 0), servos=perturbed_servo_set(5)) as mega:
        mega.configure(SCARA)
        mega.stick(2, 0.0)
        err, t_start = drive(mega, [0, pwm, 0], lambda t: None, seconds=6.0)
        end, t_end, stopped, peak, low = outcome(mega, t_start)
    print(f"\nPWM {pwm} on a dead band of 6, stuck: {end}, joint 2 peaked at {peak[1]:.1f}")
    assert err is not None, "the drive ran on"
    assert past_limit(peak, low, SCARA) <= 3.0, peak


def pulses_in_drive(mega, on_s, off_s, pulses, pwm=30):
    """DRIVE joint 1 at ``pwm`` for ``on_s``, then PWM 0 (every joint: the relay goes IDLE) for
    ``off_s``, ``pulses`` times, as raw PWM frames right after the handshake (no stop between, so
    the rests can be as short as 10 ms; '?' every 20 ms feeds the watchdog): the first FAULT or
    ERR reply (or None) and the start's time."""
    t_start = mega.bus.now()
    for _ in range(pulses):
        for p, seconds in ((pwm, on_s), (0, off_s)):
            mega.send(proto.encode(f"PWM 0 {p} 0 0"))
            until = time.monotonic() + seconds
            while time.monotonic() < until:
                for reply in mega.replies(min(0.02, max(0.001, until - time.monotonic()))):
                    if reply.kind in ("FAULT", "ERR"):
                        mega.send(b"!")
                        return reply, t_start
                mega.send(b"?")
    mega.send(b"!")
    return None, t_start


@pytest.mark.parametrize("fault, value", [("scale", 0.2), ("scale", 0.25), ("drift", -80)])
def test_a_readout_that_under_reads_under_pulses_with_short_rests_stops_the_joint_before_its_limit(relay, fault,
                                                                                                  value):
    """Joint 1 from 0 deg toward +100 in DRIVEs of 140 ms at PWM 30 with 10 ms rests at PWM 0
    between, its readout showing a fifth (or 0.35) of the travel, or drifting back at 80 deg/s: a
    fault, and no joint more than 3 deg past its limit. (Each rest began the slowest motor's hold
    afresh, so it never moved, and every reading, creeping on, was news: 348 and 153 deg past.)"""
    relay.configure(SCARA)
    getattr(relay, fault)(1, relay.bus.now() + 0.3, value)
    err, t_start = pulses_in_drive(relay, 0.14, 0.01, 40)
    assert err is None or err.kind == "FAULT", err
    end, t_end, stopped, peak, low = outcome(relay, t_start)
    print(f"\n{fault} {value} under 140/10 ms pulses: {end}, joint 1 peaked at {peak[0]:.1f}")
    assert err is not None, "the drive ran on"
    assert past_limit(peak, low, SCARA) <= 3.0, peak


def test_a_readout_that_under_reads_under_streamed_pulses_stops_the_joint_before_its_limit(relay):
    """The same streamed as a PLAY (joint 1's PWM 0 between pulses, the others idle): a fault, and
    no joint more than 3 deg past its limit."""
    relay.configure(SCARA)
    relay.scale(1, relay.bus.now() + 0.3, 0.2)
    onset = relay.bus.now()
    replies = stream(relay, [(140, 30, 0, 0), (10, 0, 0, 0)] * 40, end=True, seconds=15)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    print(f"\nscale 0.2 under streamed 140/10 ms pulses: {end}, joint 1 peaked at {peak[0]:.1f}")
    assert any(r.kind == "FAULT" for r in replies), kinds(replies)[-5:]
    assert past_limit(peak, low, SCARA) <= 3.0, peak


@pytest.mark.parametrize("on_s, off_s", [(0.14, 0.01), (0.08, 0.01), (0.3, 0.02)])
def test_honest_pulses_with_short_rests_are_no_fault(relay, on_s, off_s):
    """Pulses at PWM 20 on an honest readout, from -90 deg for 1.2 s: no fault (the drive's hold
    goes on across each rest, and the joint does turn)."""
    relay.reset(start=(-90, 0, 0))
    relay.configure(SCARA)
    err, t_start = pulses_in_drive(relay, on_s, off_s, int(1.2 / (on_s + off_s)), pwm=20)
    relay.sync()
    assert err is None, err
    assert relay.bus.angles()[0] > -60, relay.bus.angles()


@pytest.mark.xfail(strict=True, reason="known limit: without a motor model (PLAY and DRIVE have none) the relay "
                   "weighs a dither by the eq 17 line, which overrates the PWMs near the dead band (PWM 8: 39 "
                   "deg/s, the nominal servo 26); a dither it reckons balanced lets every reading pull the fast "
                   "reckoning back, and a stuck readout hides the servo's drift (PROTOCOL.md, Safety on board)")
def test_a_readout_stuck_under_a_dither_the_line_reckons_balanced_hides_the_drift(relay):
    """The red team's case: PWM 30 for 10 ms and -8 for 31 ms (nothing net by the line; some 8
    deg/s up on the nominal servo), joint 1's readout stuck at 60 deg: it went 68 deg past its
    +100 limit, DONE. Left: see the reason."""
    relay.reset(start=(60, 0, 0))
    relay.configure(SCARA)
    relay.stick(1, relay.bus.now())
    onset = relay.bus.now()
    replies = stream(relay, [(10, 30, 0, 0), (31, -8, 0, 0)] * 250, end=True, seconds=15)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    assert any(r.kind == "FAULT" for r in replies) and past_limit(peak, low, SCARA) <= 3.0, (end, peak)


@pytest.mark.parametrize("wait_s", [0.2, 1.5])
def test_after_an_honest_limit_fault_the_joint_can_be_backed_off(relay, wait_s):
    """PWM 60 toward joint 1's +100 deg limit until FAULT LIMIT, '!', a wait, then PWM -30 for
    0.5 s: no fault while it backs off. (It was FAULT LIMIT, or FAULT FOLLOW before the carried
    reckonings, 2 ms after the PWM back: the stop's braking still counted as the joint's measured
    speed, and a reckoning left past the limit faulted even a drive back in.)"""
    relay.configure(SCARA)
    backend = relay.backend()
    with pytest.raises(ml.relay.RelayError, match="FAULT LIMIT 1"):
        backend.send([60, 0, 0])
        backend.wait(3.0)
    backend.stop()
    backend.wait(wait_s)
    back = relay.bus.now()
    backend.send([-30, 0, 0])
    backend.wait(0.5)
    backend.stop()
    relay.sync()
    faults = [text for t, text in relay.bus.host_lines() if t > back and text.startswith("FAULT")]
    assert not faults, faults
    assert relay.bus.angles()[0] < 80, relay.bus.angles()


def test_plays_at_a_pwm_inside_a_slow_servos_dead_band_one_after_another_are_no_fault(firmware):
    """Perturbed set 7, whose joint 2 turns only from PWM 10: eight DRIVEs of 0.6 s at PWM -8, a
    stop between, the readout honest: no fault (the joint stands; the fast reckoning, which runs
    on at PWM 8's line speed, starts afresh at each motion: carried from one to the next, its lead
    added up to FAULT LIMIT on a joint 100 deg inside its limit)."""
    from morolab.relay.simavr import SimulatedMega
    from morolab.sim.servo import perturbed_servo_set

    with SimulatedMega(start=(0, 0, 0), servos=perturbed_servo_set(7)) as mega:
        mega.noise(2, sd=0.2, age_ms=30, outliers=0.1)
        mega.seed(7)
        backend = mega.backend()
        for _ in range(8):
            backend.send([0, -8, 0])
            backend.wait(0.6)
            backend.stop()
        mega.sync()
        faults = [text for _, text in mega.bus.host_lines() if text.startswith("FAULT")]
    assert not faults, faults


# ---- a new motion while a joint still brakes from the last: no fault ---------------------------------

def test_a_new_play_at_once_after_a_play_ends_at_speed_is_no_fault(relay):
    """A play that ends with joint 1 at PWM 60 and, at its DONE, another that leaves joint 1 at
    PWM 0 while it still brakes: both end DONE (the second was FAULT FOLLOW 1, the checks taking
    the braking joint for one at rest)."""
    relay.reset(start=(-60, 0, 0))
    relay.configure(SCARA)
    first = kinds(stream(relay, [(20, 60, 0, 0)] * 20, end=True))
    second = kinds(stream(relay, [(20, 0, 30, 0)] * 20 + [(100, 0, 0, 0)], end=True, first_seq=20))
    assert "DONE" in first and "DONE" in second, (first[-3:], second[-3:])
    assert not [k for k in first + second if k.startswith("FAULT")]


@pytest.mark.parametrize("halt", ["stop", "pwm 0"])
def test_driving_back_at_once_after_a_stop_is_no_fault(relay, halt):
    """DRIVE joint 1 at PWM 60 for 0.4 s, then '!' (or PWM 0) and at once PWM -30 (backing off,
    as an operator does): no fault while the joint brakes and turns (it was FAULT FOLLOW 1 42 ms
    after the new PWM)."""
    relay.reset(start=(-60, 0, 0))
    relay.configure(SCARA)
    backend = relay.backend()
    backend.send([60, 0, 0])
    backend.wait(0.4)
    if halt == "stop":
        backend.stop()
    else:
        backend.send([0, 0, 0])
    backend.send([-30, 0, 0])
    backend.wait(0.6)
    backend.stop()
    relay.sync()
    faults = [text for _, text in relay.bus.host_lines() if text.startswith("FAULT")]
    assert not faults, faults


# ---- the direction check: armed only once no joint can still turn the other way ---------------------

@pytest.mark.parametrize("rows", [
    [(10, 80, 0, 0), (100, -150, 0, 0), (300, 12, 0, 0)],
    [(20, 150, 0, 0), (100, -150, 0, 0), (300, 20, 0, 0)],
    [(5, 40, 0, 0), (80, -60, 0, 0), (300, 30, 0, 0)],
], ids=["80-150-12", "150-150-20", "40-60-30"])
def test_a_short_pulse_one_way_then_a_strong_drive_back_is_no_fault(relay, rows):
    """A pulse of 5-20 ms one way, 80-100 ms hard the other, then a weak PWM back: honest, DONE.
    (The direction check took the fast reckoning's sign, still "up" from the pulse's instant answer
    for 145 ms, for a joint turned up, and faulted the joint still running down.)"""
    relay.reset(start=(0, 0, 0))
    relay.configure(WIDE)
    said = kinds(stream(relay, rows + [(200, 0, 0, 0)], end=True))
    assert "DONE" in said and not [k for k in said if k.startswith("FAULT")], said[-4:]


@pytest.mark.parametrize("set_index, joint, low, high", [(1, 2, 8, 40), (1, 2, 8, 25), (7, 2, 9, 40)])
def test_a_reversal_onto_a_pwm_inside_a_slow_motors_dead_band_is_no_fault(firmware, set_index, joint, low, high):
    """Perturbed servos whose joint 2 turns only from PWM 9 or 10: PWM -40 (or -25) for 0.5 s, then
    +8 or +9 for 0.5 s, which that motor's dead band holds, so it only coasts: DONE, no fault
    (the fast reckoning "reversed" at 2000 deg/s^2 and armed the direction check while the joint
    still coasted on some 6 deg)."""
    from morolab.relay.simavr import SimulatedMega
    from morolab.sim.servo import perturbed_servo_set

    pwm = lambda p: tuple(p if k == joint else 0 for k in (1, 2, 3))  # noqa: E731
    rows = [(20, *pwm(-high))] * 25 + [(20, *pwm(low))] * 25 + [(200, 0, 0, 0)]
    with SimulatedMega(start=(0, 60, 0), servos=perturbed_servo_set(set_index)) as mega:
        mega.configure(SCARA)
        said = kinds(stream(mega, rows, end=True))
    assert "DONE" in said and not [k for k in said if k.startswith("FAULT")], said[-4:]


@pytest.mark.parametrize("pwm, ms", [(10, 20), (11, 20), (10, 1000)])
def test_a_joint_blocked_at_pwm_10_or_11_is_a_fault_within_1_s(relay, pwm, ms):
    """Held from the start at the lowest PWMs every servo turns at (the creep the relay counts on,
    8 deg/s): FAULT FOLLOW within 1 s (it came at 1.10 s at 7 deg/s)."""
    relay.configure(WIDE)
    onset = relay.bus.now()
    relay.block(1, onset)
    replies = stream(relay, [(ms, pwm, 0, 0)] * (2500 // ms), end=True, seconds=10)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    faults = [r for r in replies if r.kind == "FAULT"]
    assert faults and faults[0].code is proto.Code.FAULT_FOLLOW and faults[0].joint == 1, kinds(replies)[-4:]
    t_go = next(t for t, text in relay.bus.host_lines() if text.startswith("OK GO"))
    print(f"\nblocked at PWM {pwm}: {end} {1000 * (t_end - t_go):.0f} ms after GO")
    assert stopped is not None and stopped - t_go <= 1.0, (stopped, t_go)


@pytest.mark.parametrize("rows", [[(20, 30, 0, 0)] * 150, [(20, 12, 0, 0)] * 150, [(20, 9, 0, 0)] * 150,
                                  [(20, 30, 0, 0), (20, 0, 0, 0)] * 75],
                         ids=["30", "12", "9", "pulses 30-0"])
def test_a_motor_wired_in_reverse_mid_stream_is_a_fault_within_its_bounds(relay, rows):
    """Joint 1 streamed at PWM 30, 12 or 9 (or in pulses of 30 with rests between), its motor wired
    in reverse 0.5 s in: FAULT FOLLOW 1 once the joint is back from the furthest it reached by the
    band (6 deg) and what readings up to 35 ms apart in age differ by at its speed, 10 deg at PWM 30,
    with a reading's period and a stop's latency to spare: within 12 deg; and it comes to rest
    within 18 deg. (At PWM 9 it went 22.8 deg, the check looking back to where the drive began;
    under pulses 80 deg, DONE, each rest starting the check afresh.)"""
    relay.configure(WIDE)
    onset = relay.bus.now() + 0.1 + 0.5
    relay.reverse(1, onset)
    replies = stream(relay, rows, end=True, seconds=10)
    end, t_end, stopped, peak, low = outcome(relay, onset)
    faults = [r for r in replies if r.kind == "FAULT"]
    assert faults and faults[0].code is proto.Code.FAULT_FOLLOW and faults[0].joint == 1, kinds(replies)[-4:]
    motion = relay.bus.recording()
    after = motion.t >= onset
    t, q = motion.t[after], motion.q[after, 0]
    furthest = q.max()
    at_fault = furthest - float(np.interp(t_end, t, q))
    print(f"\nreversed under {rows[0][1]}/{rows[-1][1]}: {end}, {at_fault:.1f} deg the wrong way at the fault, "
          f"{furthest - q[-1]:.1f} at rest")
    assert at_fault <= 12.0 and furthest - q[-1] <= 18.0, (at_fault, furthest - q[-1])


# ---- honest schedules drawn at random: no check trips ------------------------------------------------

def random_schedule(rng, seconds: float = 4.0, low_pwms: bool = False):
    """SP rows of an honest schedule: every 5-1000 ms a PWM per joint from rest to 150 either way
    (near the dead band too: 10-14, and 8-9 with ``low_pwms``), a third of the parts a ramp on
    joint 1; a rest at the end."""
    levels = [0, 10, 11, 12, 13, 14, 20, 40, 80, 150] + ([8, 9] if low_pwms else [])
    lengths = [5, 10, 20, 50, 100, 150, 160, 200, 300, 500, 1000]
    rows, t = [], 0
    while t < seconds * 1000:
        part = rng.choice(lengths)
        pwm = [rng.choice(levels) * rng.choice((-1, 1)) for _ in range(3)]
        if rng.random() < 0.3:
            a, b = pwm[0], rng.choice(levels) * rng.choice((-1, 1))
            n = max(1, part // 20)
            rows += [(max(1, part // n), int(a + (b - a) * i / n), pwm[1], pwm[2]) for i in range(n)]
        else:
            rows.append((part, *pwm))
        t += part
    return rows + [(300, 0, 0, 0)]


@pytest.mark.parametrize("index, low_pwms", [(0, True), (3, False), (15, False), (6, True)])
def test_honest_random_schedules_on_perturbed_servos_with_a_noisy_readout_never_trip(firmware, index, low_pwms):
    """A random honest schedule (reversals at any part length, PWMs near the dead band, ramps) on a
    perturbed servo set whose readouts have noise sd 0.2 deg, age up to 30 ms and one in ten a
    degree off: DONE, no fault. (Sets 0 and 15 tripped FAULT FOLLOW before the direction check
    waited for every joint to have turned.)"""
    import random

    from morolab.relay.simavr import SimulatedMega
    from morolab.sim.servo import perturbed_servo_set

    rows = random_schedule(random.Random(1000 + index), low_pwms=low_pwms)
    with SimulatedMega(start=(0, 0, 0), servos=perturbed_servo_set(index)) as mega:
        for j in (1, 2, 3):
            mega.noise(j, sd=0.2, age_ms=30, outliers=0.1)
        mega.seed(index)
        mega.configure(WIDE)
        said = kinds(stream(mega, rows, end=True, seconds=12))
    assert "DONE" in said and not [k for k in said if k.startswith("FAULT")], said[-4:]
