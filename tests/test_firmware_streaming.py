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

import numpy as np
import pytest

from morolab.relay import protocol as proto
from test_firmware import kinds, stream
from test_firmware_faults import outcome, past_limit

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
