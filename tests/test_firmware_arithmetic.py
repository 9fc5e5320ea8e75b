"""Every number the relay's parser accepts fits the arithmetic that uses it (issue 19: limits
beyond +-2147 deg overflowed the estimate): each command's ranges at their extremes, accepted,
and one past them, refused; a plan and motor models at the accepted extremes tracked without a
wrong number; readings at the readout's reach; and the tracker's arithmetic, built for the host,
run on inputs at the extremes in double and in the Mega's float.
"""

import subprocess
from pathlib import Path

import numpy as np
import pytest

from morolab.control import onboard as ob

ROOT = Path(__file__).resolve().parents[1]
REPLAY = ROOT / "build" / "sim"
WIDE = ((-1800, 1800),) * 3  # the widest limits the relay takes (RELAY_ANGLE_MAX)


def kinds(replies):
    return [str(r) for r in replies]


def first(mega, body):
    return kinds(mega.command(body, 0.3))[-1]


#: (a command accepted at the edge of its ranges, the same one past them)
EDGES = [
    ("LIM 1 -1800 1800", "LIM 1 -1801 1800"), ("LIM 2 -1800 1800", "LIM 2 -1800 1801"),
    ("SUM 2 3 -3600 3600", "SUM 2 3 -3601 3600"), ("WD 20", "WD 19"), ("WD 100", "WD 101"),
    ("TEL 10", "TEL 9"), ("TEL 1000", "TEL 1001"),
    ("MOT 1 40 20000 5000 5000 5000 5000 5000 20000 50", "MOT 1 41 20000 5000 5000 5000 5000 5000 20000 50"),
    ("MOT 2 1 100 200 200 5 5 5 10 1", "MOT 2 1 99 200 200 5 5 5 10 1"),
    ("MOT 3 1 100 200 200 5 5 5 10 1", "MOT 3 1 100 200 200 5 5 4 10 1"),
    ("MOT 3 1 100 200 200 5 5 5 10 50", "MOT 3 1 100 200 200 5 5 5 10 51"),
    ("GOAL 1800000 -1800000 0", "GOAL 1800001 -1800000 0"),
    ("CO 1 2 9999999 -9999999 9999999", "CO 1 2 10000000 0 0"),
]


def test_each_command_takes_its_extremes_and_refuses_one_past(relay):
    relay.configure(WIDE)
    for good, bad in EDGES:
        assert first(relay, good).startswith("OK"), good
        assert first(relay, bad) == "ERR RANGE", bad
    assert first(relay, "SEG 0 30001 0") == "ERR RANGE"
    assert first(relay, "RUN 600001 0 0") == "ERR RANGE" and first(relay, "RUN -2 0 0") == "ERR RANGE"
    assert first(relay, "MOVE 1801 0 0 25") == "ERR RANGE"
    assert first(relay, "LIM 3 -3000 3000") == "ERR RANGE", "issue 19: beyond the estimate's 32 bits"
    assert not any(p for _, p in relay.bus.pwm_frames()), "nothing may move"


def test_a_plan_and_models_at_the_extremes_track_without_a_wrong_number(relay):
    """Motor models at the far ends of MOT's ranges, a 1-ms segment whose coefficients are the
    largest CO takes (a bump to 312 deg and back, inside the widest limits), then a 500-ms hold:
    the relay keeps answering, its estimates stay within the readings' reach, and the move ends
    (DONE or a named fault) with no joint past the limits."""
    relay.configure(WIDE)
    frames = ["MOT 1 40 20000 5000 5000 5000 5000 5000 20000 50", "MOT 2 1 100 200 200 5 5 5 10 1",
              "MOT 3 8 2759 1000 1000 80 250 500 400 2", "GOAL 0 0 0",
              "CO 1 0 0 0 4999999 -9999998", "CO 1 4 4999999 0", "CO 2 0 0 0 0 0", "CO 3 0 0 0 0 0", "SEG 0 1 0",
              "CO 1 0 0 0 0 0", "CO 2 0 0 0 0 0", "CO 3 0 0 0 0 0", "SEG 1 500 1"]
    for body in frames:
        assert first(relay, body).startswith("OK"), body
    assert first(relay, "RUN 0 0 -1") == "OK RUN"
    t_run = relay.bus.now()
    replies = []
    # until the end, or well past the time-out the relay keeps (3 x the plan + 4 s), by the simulated clock
    while relay.bus.now() - t_run < 3 * 0.501 + 4.0 + 1.0:
        relay.send(b"?")
        replies += relay.replies(0.02)
        if any(r.kind in ("DONE", "FAULT") for r in replies):
            break
    estimates = [r.ints for r in replies if r.kind == "E"]
    assert estimates and all(abs(x) <= 2100 * 100 for e in estimates for x in e[1:-1]), estimates[:3]
    assert any(r.kind in ("DONE", "FAULT") for r in replies), kinds(replies)[-3:]
    assert "OK HELLO" in first(relay, "HELLO")
    assert np.abs(relay.bus.recording().q).max() <= 1800


def test_readings_at_the_readouts_reach(relay):
    """A servo reporting an angle beyond any limit (2500 deg, and 2^31 - 1 once) is taken as
    RELAY_READ_MAX (2100 deg) and never reaches the arithmetic as it is; a jump to it is a JUMP."""
    relay.reset(start=(2500, 0, 0))
    relay.configure(WIDE)
    assert first(relay, "READ") == "OK READ 2100 0 0"
    relay.reset(start=(0, 0, 0))
    relay.configure(WIDE)
    relay.glitch(2, relay.bus.now() + 0.2, 2**31 - 1)
    assert first(relay, "PWM 0 0 20 0") == "OK PWM"
    got = []
    for _ in range(40):  # the watchdog fed
        relay.send(b"?")
        got += relay.replies(0.02)
        if any(r.kind == "FAULT" for r in got):
            break
    assert "FAULT JUMP 2" in kinds(got)


# ---- the tracker's arithmetic built for the host, at the extremes ---------------------------------

def _extreme_input(ticks: int = 200) -> str:
    models = ["40 20000 5000 5000 5000 5000 5000 20000 50", "1 100 200 200 5 5 5 10 1", "8 2759 5000 200 5 5000 5 10 50"]
    bump = [0, 0, 4999999, -9999998, 4999999, 0]
    rows = ["2", *models,
            "1 " + " ".join(map(str, bump + [0, 9999999, -9999999, 0, 0, 0] + [1800000, 0, 0, 0, 0, 0])),
            "30000 " + " ".join(map(str, [0] * 6 + [0] * 6 + [1800000] + [0] * 5)),
            "0 0 600000", "0 0 1800000", "0 -2100 2100",
            "50"]  # every reading as old as the tracker takes one (tracker.cpp kMaxAgeMs)
    rng = np.random.default_rng(0)
    for k in range(ticks):
        readout = rng.choice([-2100, 0, 2100], size=3)
        rows.append(f"{10 * k + 2} " + " ".join(map(str, readout)) + " 0")
    rows.append("-1")
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("real", ["double", "float"])
def test_the_trackers_arithmetic_at_the_extremes(firmware, real):
    """The firmware's controller (track_core.cpp) on models, coefficients and readings at the
    far ends of what the relay accepts (readings jumping between -2100, 0 and 2100 deg): every
    decision is a PWM within +-255 and a write within the period, every estimate within reach."""
    out = subprocess.run([str(REPLAY / f"track-replay-{real}")], input=_extreme_input(), capture_output=True, text=True,
                         check=True, timeout=60).stdout
    decisions = [line.split() for line in out.splitlines() if line.startswith("D")]
    estimates = [line.split()[1:] for line in out.splitlines() if line.startswith("X")]
    assert len(decisions) > 100
    for words in decisions:
        pwm, after = [int(x) for x in words[2:5]], [int(x) for x in words[5:8]]
        assert all(abs(p) <= 255 for p in pwm) and all(a == -1 or 1 <= a <= ob.MAX_PULSE_MS for a in after), words
    assert all(abs(int(x)) <= 2150 * ob.ANGLE_UNIT for row in estimates for x in row)
