"""The relay's red team (issue 19): the faults an independent attacker who knew PROTOCOL.md and the
firmware found unsafe, each now a test on the real firmware in simavr, with the harness's fault
kinds (arduino/sim): a readout that drifts or under-reads its travel, in TRACK and in DRIVE (below
PWM 12 too), a re-zero smaller than the plausibility gate, a motor wired in reverse, a joint
standing outside its limits at RUN, and '!' in the middle of a frame. Every one ends with every
servo at PWM 0, no joint more than 3 degrees past its limit, and the fault named; the refusals
change nothing. Times are the harness's simulated time.
"""

import numpy as np
import pytest

import morolab as ml
from morolab.control import onboard as ob
from morolab.control.onboard_loop import OnBoardLoop
from morolab.relay import protocol as proto

from test_firmware_faults import SCARA, drive, outcome, past_limit

#: A program whose MOT frames carry the nominal motor model for every joint.
MODELS = OnBoardLoop(calibrate=False).program(ml.ptp([0, 0, 0], [10, 10, 10]), (ob.MotorModel.nominal(),) * 3)
#: Every servo at PWM 0 within this of the fault's report (s): the stop reaches three servos in a
#: few ms; issue 19 asks a fault of a readout within 100 ms.
STOP_S = 0.1


def kinds(replies):
    """The replies as text, without the reports that stream meanwhile (E, T, S)."""
    return [str(r) for r in replies if r.kind not in ("E", "T", "S")]


def cubic(q0, q1):
    """CO words (millidegrees) of the cubic from q0 to q1 with zero end speeds, powers of tau."""
    d = q1 - q0
    return [round(q0 * 1000), 0, round(3 * d * 1000), round(-2 * d * 1000)]


def track(mega, q0, q1, ms, run="0 -1 -1", limits=SCARA, models=MODELS):
    """Configure, upload the motor models (``models``' MOT frames: the nominal ones), GOAL q1 and
    one cubic segment q0 -> q1 of ``ms``, then RUN; the replies to RUN and its simulated time."""
    assert all(r.kind == "OK" for r in mega.configure(limits))
    for body in models.frames():
        if body.startswith("MOT"):
            assert kinds(mega.command(body))[-1].startswith("OK"), body
    assert kinds(mega.command("GOAL " + " ".join(str(round(q * 1000)) for q in q1))) == ["OK GOAL"]
    for j, (a, b) in enumerate(zip(q0, q1), start=1):
        assert kinds(mega.command(f"CO {j} 0 " + " ".join(map(str, cubic(a, b)))))[-1].startswith("OK")
    seg = kinds(mega.command(f"SEG 0 {ms} 1"))
    if seg != ["OK SEG 0 0"]:
        return seg, None
    replies = kinds(mega.command("RUN " + run))
    t_run = next((t for t, text in reversed(mega.bus.host_lines()) if text.startswith("OK RUN")), None)
    return replies, t_run


def watch(mega, t_run, seconds):
    """Keep the watchdog fed until DONE or a FAULT, or ``seconds`` of simulated time after RUN."""
    replies = []
    while not any(r.kind in ("DONE", "FAULT") for r in replies) and mega.bus.now() - t_run < seconds:
        mega.send(b"?")
        replies += mega.replies(0.02)
    return replies


def safe(mega, since, joint, names=("FOLLOW", "LIMIT")):
    """Asserts the run since ``since`` ended in a fault naming ``joint`` (one of ``names``), every
    servo at PWM 0 within STOP_S of it, and no joint more than 3 degrees past its limit; the
    outcome's figures for the report."""
    end, t_end, stopped, peak, low = outcome(mega, since)
    over = past_limit(peak, low)
    assert end is not None and end.startswith("FAULT"), end
    assert end.split()[1] in names and end.split()[2] == str(joint), end
    assert stopped is not None and stopped - t_end <= STOP_S, (stopped, t_end)
    assert over <= 3.0, over
    return end, t_end, over, peak, low


# ---- F1, F2: TRACK, a readout that drifts or under-reads its travel -----------------------------

@pytest.mark.parametrize("kind, value", [("drift", -15), ("drift", -5), ("drift", -30), ("scale", 0.6),
                                         ("scale", 0.8), ("scale", 0.9)])
def test_a_readout_that_drifts_or_under_reads_in_track_is_stopped_at_the_limit(relay, kind, value):
    """Joint 1 alone, 0 -> 95 deg over 1.5 s (its limit 100): the readout drifts (deg/s) from 100 ms
    in, or shows a fraction of the travel. The dead reckoning runs from RUN and no reading moves it,
    so the following error, or the limit check on the worse of the readout and it, stops the joint.
    Red team: -15 deg/s took joint 1 to 216 deg; 0.8x to 118 deg, then DONE."""
    replies, t_run = track(relay, (0, 0, 0), (95, 0, 0), 1500)
    assert replies == ["OK RUN"], replies
    getattr(relay, kind)(1, t_run + 0.1, value)
    watch(relay, t_run, 10)
    end, t_end, over, peak, _ = safe(relay, t_run, 1)
    print(f"\nTRACK 0 -> 95, readout {kind} {value:g}: {end} after {t_end - t_run:.2f} s, joint 1 peaked at "
          f"{peak[0]:.1f} deg ({over:+.1f} past a limit)")


# ---- F3, F4: DRIVE, a readout that under-reads or drifts, below PWM 12 too ----------------------

@pytest.mark.parametrize("pwm, kind, value", [(100, "scale", 0.65), (30, "drift", -12), (60, "scale", 0.8),
                                              (150, "scale", 0.5), (11, "scale", 0.0), (11, "drift", -60),
                                              (9, "drift", -50)])
def test_a_readout_that_under_reads_in_drive_is_stopped_at_the_limit(relay, pwm, kind, value):
    """PWM held toward joint 1's +100 deg limit from 0, the readout wrong from the start: the fast
    reckoning (the fastest motor the relay allows) leads the readout by up to 60 ms of its speed
    once the PWM has held 150 ms, and is not pulled back further, so the limit check sees the joint
    coming though the readout lags; below PWM 12 (PWM 8-11 turns the servo at up to some 45 deg/s), a readout that stands
    while the PWM drives, or goes back against it, is a following error. Red team: PWM 100 and
    0.65x took joint 1 to 107 deg."""
    err, t_start = drive(relay, [pwm, 0, 0], lambda t: getattr(relay, kind)(1, t, value), seconds=8.0)
    assert err is not None, "the drive ran on"
    end, t_end, over, peak, _ = safe(relay, t_start, 1)
    print(f"\nDRIVE PWM {pwm}, readout {kind} {value:g}: {end} after {t_end - t_start:.2f} s, joint 1 peaked at "
          f"{peak[0]:.1f} deg ({over:+.1f} past a limit)")


@pytest.mark.xfail(strict=True, reason="without a motor model (DRIVE has none) a readout that shows half "
                   "the travel at PWM 11 is what the slowest honest servo shows (a dead band of 10, gains a "
                   "quarter low): the relay cannot tell them apart; in TRACK the host's model does")
def test_a_readout_at_half_the_travel_at_pwm_11_in_drive_is_not_told_from_a_slow_servo(relay):
    """The red team's PWM 11 and 0.5x: joint 1 to 195 deg. Left: see the reason."""
    err, t_start = drive(relay, [11, 0, 0], lambda t: relay.scale(1, t, 0.5), seconds=8.0)
    assert err is not None
    safe(relay, t_start, 1)


# ---- F6: a re-zero smaller than the gate -----------------------------------------------------

@pytest.mark.parametrize("offset, at", [(-8, 0.7), (-12, 0.5), (-5, 0.9), (-15, 0.3)])
def test_a_re_zero_smaller_than_the_gate_is_stopped_at_the_limit(relay, offset, at):
    """0 -> 98 deg (limit 100), the readout re-zeroed by a few degrees mid-move (under the gate's
    20.9 deg and under the band): the dead reckoning from RUN does not follow it, so the limit check
    stops the joint at its limit. Red team: -8 deg took joint 1 to 106 deg, then DONE."""
    replies, t_run = track(relay, (0, 0, 0), (98, 0, 0), 1000)
    assert replies == ["OK RUN"], replies
    relay.offset(1, t_run + at, offset)
    watch(relay, t_run, 8)
    end, t_end, over, peak, _ = safe(relay, t_run, 1)
    print(f"\nre-zero {offset:+d} deg at {at:.0%}: {end} after {t_end - t_run:.2f} s, "
          f"joint 1 peaked at {peak[0]:.1f} deg")


# ---- F9, F10: a motor wired in reverse ---------------------------------------------------------

@pytest.mark.parametrize("pwm", [150, 40, 255, 11])
def test_a_reversed_motor_in_drive_is_a_following_error_before_its_limit(relay, pwm):
    """From -60 deg, the host drives joint 1 up; wired in reverse it runs down toward -100. Once the
    fastest motor turns the way the PWM drives, a reading more than the band back is FAULT FOLLOW
    at once. Red team: PWM 150 took joint 1 to -129 deg (FAULT LIMIT at 184 ms)."""
    relay.reset(start=(-60, 0, 0), robot="rrr-scara")
    err, t_start = drive(relay, [pwm, 0, 0], lambda t: relay.reverse(1, t), seconds=3.0)
    assert err is not None
    end, t_end, over, _, low = safe(relay, t_start, 1)
    assert end == "FAULT FOLLOW 1", end
    print(f"\nDRIVE PWM {pwm} reversed: {end} after {1000 * (t_end - t_start):.0f} ms, joint 1 down to "
          f"{low[0]:.1f} deg")


@pytest.mark.parametrize("q0, q1, ms", [(80, 50, 600), (-60, -95, 600), (90, 40, 1000), (20, -20, 400)])
def test_a_reversed_motor_in_track_is_a_following_error_quickly(relay, q0, q1, ms):
    """The plan heads one way and the reversed joint runs the other: the readout and the model moving
    opposite ways is a disagreement, FAULT FOLLOW within 300 ms of RUN (the plan starts slowly),
    the joint no more than 10 deg the wrong way and 3 deg past its limit. Red team: 80 -> 50 took
    joint 1 to 106.8 deg, FAULT FOLLOW only after 412 ms."""
    relay.reset(start=(q0, 0, 0), robot="rrr-scara")
    relay.reverse(1, 0.0)
    replies, t_run = track(relay, (q0, 0, 0), (q1, 0, 0), ms)
    assert replies == ["OK RUN"], replies
    watch(relay, t_run, 5)
    end, t_end, over, peak, low = safe(relay, t_run, 1, names=("FOLLOW",))
    wrong_way = max(peak[0] - q0, 0) if q1 < q0 else max(q0 - low[0], 0)
    print(f"\nTRACK {q0} -> {q1} reversed: {end} after {1000 * (t_end - t_run):.0f} ms, {wrong_way:.1f} deg the "
          f"wrong way")
    assert t_end - t_run <= 0.300 and wrong_way <= 10.0


# ---- F13: RUN with a joint outside its limits, or away from the plan's start -------------------

@pytest.mark.parametrize("stands, limits, q0, q1", [
    (50, ((-10, 10), (-100, 100), (-180, 180)), 0, 5),     # outside its (narrowed) limits
    (30, SCARA, 0, 5),                                     # inside, but 30 deg from the plan's start
    (-8, SCARA, 0, 40),                                    # 8 deg from it
])
def test_run_is_refused_with_a_joint_outside_its_limits_or_away_from_the_plans_start(relay, stands, limits, q0, q1):
    """The segments' peaks lie inside the limits, but the joint stands elsewhere: the first SEG is
    refused (ERR LIMIT naming the joint) and nothing moves; so is a RUN after the joint was moved
    there once the plan was in. Red team: joint at 50 deg, limits +-10, was slammed to -2 deg."""
    relay.reset(start=(stands, 0, 0), robot="rrr-scara")
    replies, t_run = track(relay, (q0, 0, 0), (q1, 0, 0), 500, limits=limits)
    assert replies == ["ERR LIMIT 1"] and t_run is None, replies
    assert not [p for _, _, p in relay.bus.pwm_frames(with_times=True) if p != 0]
    relay.reset(start=(q0, 0, 0), robot="rrr-scara")   # the plan goes in from its start ...
    replies, t_run = track(relay, (q0, 0, 0), (q1, 0, 0), 500, limits=limits)
    assert replies == ["OK RUN"], replies
    relay.send(b"!")
    relay.replies(0.3, until=lambda r: r.kind == "STOPPED")
    relay.reset(start=(q0, 0, 0), robot="rrr-scara")
    replies, _ = track(relay, (q0, 0, 0), (q1, 0, 0), 500, limits=limits)
    assert replies == ["OK RUN"]
    relay.send(b"!")
    relay.replies(0.3, until=lambda r: r.kind == "STOPPED")


def test_run_is_refused_when_the_joint_was_moved_after_the_plan_went_in(relay):
    """The plan is checked where the joint stood at its first SEG; a joint moved (by a MOVE here)
    before RUN is away from the plan's start, and RUN is refused."""
    assert all(r.kind == "OK" for r in relay.configure(SCARA))
    for body in MODELS.frames():
        if body.startswith("MOT"):
            relay.command(body)
    relay.command("GOAL 40000 0 0")
    for j, (a, b) in enumerate(zip((0, 0, 0), (40, 0, 0)), start=1):
        relay.command(f"CO {j} 0 " + " ".join(map(str, cubic(a, b))))
    assert kinds(relay.command("SEG 0 800 1")) == ["OK SEG 0 0"]
    relay.command("MOVE 30 0 0 40")
    relay.replies(2.0, until=lambda r: r.kind == "DONE")
    assert kinds(relay.command("RUN 0 -1 -1")) == ["ERR LIMIT 1"]
    relay.sync()
    assert abs(relay.bus.angles()[0] - 30) <= 1.5


# ---- F14: '!' in the middle of a frame --------------------------------------------------------

@pytest.mark.parametrize("body, cut", [("MOVE 90 0 0 30", 7), ("MOVE 90 0 0 30", 1), ("SP 0 500 80 0 0", 5),
                                       ("PWM 1 60 0 0", 6)])
def test_a_stop_inside_a_frame_drops_the_frame(relay, body, cut):
    """A stop button racing the host's writer: '!' arrives after ``cut`` bytes of a frame. The
    part before the stop is dropped, so what follows it fails its CRC: nothing the frame asked for
    happens after STOPPED, and every servo stays at PWM 0. Red team: 'MOVE 90 0 0 30' cut by '!'
    was STOPPED, then OK MOVE, and joint 1 moved 50 -> 90 deg."""
    relay.reset(start=(50, 0, 0), robot="rrr-scara")
    assert all(r.kind == "OK" for r in relay.configure(SCARA))
    relay.bus.forget()
    frame = proto.encode(body)
    relay.send(frame[:cut])
    got = kinds(relay.replies(0.02))
    relay.send(b"!")
    got += kinds(relay.replies(0.05))
    relay.send(frame[cut:])
    got += kinds(relay.replies(0.6))
    assert "STOPPED" in got and not [g for g in got if g.startswith("OK")], got
    assert any(g.startswith("ERR") for g in got), got   # one reply for the frame sent: refused
    relay.sync()
    assert not relay.bus.moves() and not [p for _, _, p in relay.bus.pwm_frames(with_times=True) if p != 0]
    np.testing.assert_allclose(relay.bus.angles(), (50, 0, 0), atol=0.5)
    assert kinds(relay.command("READ"))[0].startswith("OK READ")   # the link goes on as before


# ---- F15: the SEG peak check during TRACK --------------------------------------------------------

#: A segment whose peaks take the deepest check the relay accepts (some 16 ms of the loop): it
#: starts at 99.985 deg and stays within 100 deg by a hair.
PEAKY = [99985, 1675, -13759, 39040, -44351, 17035]


@pytest.mark.parametrize("delay", [0.002, 0.006, 0.010])
def test_a_stop_inside_a_refill_segments_peak_check_is_no_limit_error(relay, delay):
    """A refill SEG during TRACK whose peak check runs some 16 ms, '!' arriving during it: every
    servo at PWM 0 within 10 ms of the '!', and the SEG is refused as cut short (ERR BUSY), never
    answered ERR LIMIT for a segment inside the limits (the red team's "misleading" reply). Between
    the check's steps the relay serves the bus, the stop and its per-millisecond checks."""
    import time

    assert all(r.kind == "OK" for r in relay.configure(SCARA))
    for body in MODELS.frames():
        if body.startswith("MOT"):
            relay.command(body)
    for body in ("GOAL 0 0 30000", "CO 1 0 0", "CO 2 0 0", "CO 3 0 0 0 90000 -60000", "SEG 0 3000 0"):
        assert kinds(relay.command(body))[-1].startswith("OK"), body
    assert kinds(relay.command("RUN -1 -1 0")) == ["OK RUN"]
    for j in (1, 2):
        relay.command(f"CO {j} 0 " + " ".join(map(str, PEAKY[:4])))
        relay.command(f"CO {j} 4 " + " ".join(map(str, PEAKY[4:])))
    assert kinds(relay.command("CO 3 0 30000")) == ["OK CO 3"]
    relay.send(proto.encode("SEG 1 500 0"))
    time.sleep(delay)
    relay.send(b"!")
    got = kinds(relay.replies(0.5, until=lambda r: r.kind == "STOPPED"))
    got += kinds(relay.replies(0.1))
    relay.sync()
    bang = relay.bus.host_bytes(b"!")[-1]
    frames = relay.bus.pwm_frames(with_times=True)
    stopped = max(min((t for t, d, p in frames if d == dev and p == 0 and t >= bang), default=np.inf)
                  for dev in (1, 2, 3))
    seg = [g for g in got if g.startswith(("OK SEG", "ERR"))]
    print(f"\n'!' {1000 * delay:.0f} ms after a deep refill SEG: {seg}, every servo at PWM 0 after "
          f"{1000 * (stopped - bang):.2f} ms")
    assert stopped - bang <= 0.010
    assert seg and not seg[0].startswith("ERR LIMIT"), got


# ---- the third red team: lies within what the model states (known limits) ---------------------------
# A readout that miscounts at speed by no more than the model's stated error is what an honest motor
# that far off its model shows: the relay's limit checks take the joint to be at least where the
# model, within its stated error, or the readings put it, so such a lie carries a joint that share
# of its travel past a limit (PROTOCOL.md, "Safety on board"). These tests keep the figures in
# view; each fails the day the relay holds the joint within 3 degrees.

@pytest.mark.xfail(strict=True, reason="known limit: a readout that shows 0.75 of the travel while the model "
                   "states 30 % error cannot be told from an honest motor 25 % slow; it carries the joint "
                   "about a quarter of its travel past the limit (PROTOCOL.md, Safety on board)")
def test_a_lie_within_the_stated_error_carries_a_joint_past_its_limit(relay):
    """The red team's A01: joint 1 from 0 to 90 deg in 1 s on a model stating 30 % error, its
    readout showing 0.75 of the travel made faster than 3 deg/s: DONE with the joint near 120 deg
    (limit 100)."""
    import dataclasses

    loose = OnBoardLoop(calibrate=False).program(ml.ptp([0, 0, 0], [10, 10, 10]),
                                                 (dataclasses.replace(ob.MotorModel.nominal(), error=0.3),) * 3)
    replies, t_run = track(relay, [0, 0, 0], [90, 0, 0], 1000, models=loose)
    assert replies == ["OK RUN"], replies
    relay.miscount(1, t_run, 0.75, 0.75, above_dps=3.0)
    watch(relay, t_run, 8.0)
    end, _, _, peak, low = outcome(relay, t_run)
    print(f"\nreadout at 0.75 of the travel, model stating 30 %: {end}, joint 1 peaked at {peak[0]:.1f} deg")
    safe(relay, t_run, 1)


@pytest.mark.xfail(strict=True, reason="known limit: the limit band widens by the stated error over all the "
                   "travel since RUN, out and back alike, so a lie that alternates with the direction "
                   "(x1.1 out, x0.9 back) walks a joint past its limit over many legs even at 2 %")
def test_a_lie_that_alternates_with_the_direction_walks_a_joint_past_its_limit(relay):
    """The red team's A09: joint 1 out and back between 0 and 90 deg twelve times in one RUN on the
    nominal model (2 %), its readout showing 1.1 times the travel out and 0.9 times the travel
    back: the joint ends some 7 deg past its limit of -100 deg (legs of 1.5 s; slower legs walk as far)."""
    from test_firmware_faults import run_program

    legs = [[0, 0, 0], [90, 0, 0]] * 6 + [[0, 0, 0]]
    move = ml.continuous_ptp(legs, t1=[1.5] * 12)  # each leg at up to 90 deg/s: the lie is in the travel, not the speed
    prog = OnBoardLoop(calibrate=False).program(move, (ob.MotorModel.nominal(),) * 3)
    replies, t_run = run_program(relay, prog, lambda t: relay.miscount(1, t, 1.1, 0.9, above_dps=3.0))
    end, _, _, peak, low = outcome(relay, t_run)
    print(f"\nreadout x1.1 out, x0.9 back, 12 legs: {end}, joint 1 between {low[0]:.1f} and {peak[0]:.1f} deg")
    safe(relay, t_run, 1)
