"""The on-board tracking controller (issue 13's last part): the firmware's C
(arduino/morolab_relay/track_core.cpp) held to its Python mirror (morolab.control.onboard) decision
for decision, the mirror's goals on the simulator, the relay's new commands, and the real firmware
tracking in simavr, within twice the host-side controller's figures.

benchmarks/bench_onboard.py prints the whole table (every move, servo set and implementation).
"""

import re
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

import morolab as ml
from morolab.control import onboard as ob
from morolab.control.onboard_loop import HostTracker, OnBoardLoop
from morolab.relay import protocol as proto

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_control  # noqa: E402
import bench_onboard  # noqa: E402

REPLAY = ROOT / "build" / "sim"
CONFIG = ROOT / "arduino" / "morolab_relay" / "relay_config.h"


# ---- one algorithm: the constants, and the C against the mirror on the same readouts -----------

def _config() -> dict[str, str]:
    return dict(re.findall(r"^#define RELAY_(TRACK_\w+) (\S+)", CONFIG.read_text(), flags=re.M))


def test_the_firmware_and_the_mirror_share_their_constants():
    header = _config()
    for name, value in ob.TRACK_CONSTANTS.items():
        assert int(header["TRACK_" + name].rstrip("L")) == value, name
    assert int(header["TRACK_COMMAND_DELAY_MS"]) == ob.COMMAND_DELAY_MS
    assert int(header["TRACK_SEGMENTS"]) == proto.TRACK_SEGMENTS
    assert int(header["TRACK_SLOPE_MICRO"].rstrip("L")) == round(proto.TRACK_SLOPE * 1e6)
    assert int(header["TRACK_INTERCEPT_MICRO"].rstrip("L")) == round(proto.TRACK_INTERCEPT * 1e6)
    assert (proto.TRACK_SLOPE, proto.TRACK_INTERCEPT) == (ml.PAPER.forward.slope, ml.PAPER.forward.intercept)


def _true_models(servos) -> tuple[ob.MotorModel, ...]:
    """What a perfect calibration would give: each simulated servo's own parameters."""
    return tuple(ob.MotorModel(pwm_min=s.pwm_min, v_min=s.v_min, gain_forward=s.gain,
                               gain_reverse=s.gain * s.reverse_gain, tau_driver=s.tau_driver, tau_rotor=s.tau_rotor,
                               tau_coast=s.tau_coast, coast_decel=s.coast_decel) for s in servos)


def _models_off(servos, k: float, error: float) -> tuple[ob.MotorModel, ...]:
    """Each servo's own parameters with both gains k times theirs, stating ``error``."""
    return tuple(replace(m, gain_forward=m.gain_forward * k, gain_reverse=m.gain_reverse * k, error=error)
                 for m in _true_models(servos))


def _replay_input(plan: ob.BoardProgram, tracker: HostTracker) -> str:
    rows = [str(len(plan.durations_ms))]
    rows += [" ".join(m.frame(1).split()[2:11]) for m in plan.models]  # the MOT frame's numbers
    rows += [f"{ms} " + " ".join(str(int(x)) for x in c.reshape(-1)) for ms, c in zip(plan.durations_ms, plan.coefficients)]
    rows.append(plan.run_frame().split(" ", 1)[1])  # mono_ms, -1 for an idle joint
    rows.append(" ".join(str(int(x)) for x in plan.coefficients[-1].sum(axis=1)))  # GOAL, millidegrees
    rows.append(" ".join(str(int(x)) for x in tracker.first))
    rows.append(str(tracker.age_ms))
    for now, readout, applied, _, _ in tracker.log:
        rows.append(f"{now} " + " ".join(map(str, readout)) + f" {len(applied)} " + " ".join(f"{j} {ms} {p}" for j, ms, p in applied))
    rows.append("-1")
    return "\n".join(rows) + "\n"


def _agreement(real: str, plan: ob.BoardProgram, tracker: HostTracker) -> tuple[int, int]:
    """(ticks decided alike, ticks) when the C replays what the mirror saw."""
    alike, ticks, _ = _replay(real, plan, tracker)
    return alike, ticks


def _replay(real: str, plan: ob.BoardProgram, tracker: HostTracker) -> tuple[int, int, tuple[int, int]]:
    """(ticks decided alike, ticks, (the tick the C ends on, the tick the mirror ends on)) when
    the C replays what the mirror saw."""
    out = subprocess.run([str(REPLAY / f"track-replay-{real}")], input=_replay_input(plan, tracker),
                         capture_output=True, text=True, check=True, timeout=60).stdout
    lines = [line.split() for line in out.splitlines() if line[:1] in ("D", "F")]
    assert len(lines) == len(tracker.log)
    J = plan.joints
    alike = 0
    ends = (next((i for i, w in enumerate(lines) if w[0] == "F"), len(lines)),
            next((i for i, row in enumerate(tracker.log) if row[3] is None), len(lines)))
    for words, (now, _, _, pwm, writes) in zip(lines, tracker.log):
        assert int(words[1]) == now
        if words[0] == "F":
            alike += pwm is None
            continue
        timed = [writes[j][0] if j in writes else -1 for j in range(J)] if writes is not None else None
        alike += pwm == [int(x) for x in words[2:2 + J]] and timed == [int(x) for x in words[2 + J:2 + 2 * J]]
    return alike, len(lines), ends


#: Tick spacings as the firmware's bus gives them while it tracks (three reads and up to three PWM
#: writes a tick: 13.25 ms on average in simavr, where the period asks for 10).
BOARD_TICKS_MS = (13, 13, 14, 13)


def _mirror_runs():
    """Mirror runs on the simulator: PTP moves and a line, nominal and true motor models."""
    robot = ml.robot("rrr-scara")
    loop = OnBoardLoop(calibrate=False)
    cases = [(ml.servo_set(3, seed=0), None), (bench_control.perturbed_servos(3), "true")]
    for servos, models in cases:
        sim = ml.SimBackend(robot, servos=servos)
        chosen = _true_models(servos) if models else tuple(ob.MotorModel.nominal() for _ in servos)
        plans = [loop.program(ml.ptp(a, b, robot=robot), chosen) for a, b in bench_control.PTP_MOVES[:3]]
        plans.append(loop.line_program(robot, *bench_control.LINES[0], chosen))
        for plan in plans:
            sim.reset(plan.at(0.0)[0])
            tracker = HostTracker(plan, sim)
            tracker.run()
            yield plan, tracker
        # the board's ticks, as its bus spaces them (about 13 ms)
        sim.reset(plans[-1].at(0.0)[0])
        tracker = HostTracker(plans[-1], sim, ticks_ms=BOARD_TICKS_MS)
        tracker.run()
        yield plans[-1], tracker


@pytest.fixture(scope="module")
def mirror_runs():
    return list(_mirror_runs())


def test_the_firmware_controller_decides_exactly_as_its_mirror(firmware, mirror_runs):
    """Built with double, the firmware's controller makes every decision of the mirror, tick for
    tick, on the readouts the mirror saw (PTP and a line; nominal and a perturbed set's models)."""
    for plan, tracker in mirror_runs:
        alike, ticks = _agreement("double", plan, tracker)
        assert alike == ticks > 50


def test_in_the_megas_float_the_controller_still_decides_as_its_mirror(firmware, mirror_runs):
    """In the Mega's 32-bit float a sigma-delta now and then tips the other way: at least 97 % of
    the ticks are decided alike, and no run ends more than a few ticks apart."""
    total = same = 0
    for plan, tracker in mirror_runs:
        alike, ticks, (c_end, mirror_end) = _replay("float", plan, tracker)
        same, total = same + alike, total + ticks
        assert abs(c_end - mirror_end) <= 3, (c_end, mirror_end)  # the run ends within 3 ticks of the mirror's
    assert same >= 0.97 * total


def test_the_estimate_is_whole_units_and_pinned_by_the_readout():
    """The estimator counts in 1e-6 degree and 0.001 deg/s; a readout that leaves its cell pins
    the angle to the cell's edge within one period's travel."""
    joint = ob.TrackJoint(ob.MotorModel.nominal(), readout=0, goal=10.0, active=True, mono_ms=0)
    assert isinstance(joint.xu, int) and joint.x == 0.0
    joint.apply(20)
    for _ in range(40):
        joint.step()
    assert 50 < joint.v < 80 and isinstance(joint.vu, int)
    joint.observe(3)  # the readout has moved on to 3: the angle is just past 2.5°
    assert 2.5 < joint.x < 2.5 + abs(joint.v) * 0.01 + 0.06


def test_a_reading_off_the_estimate_but_not_ahead_of_the_motion_waits_for_a_second():
    """Issue 25: a reading whose cell misses the interval behind a moving joint, or at rest, is set
    aside as an outlier and counted; the next reading back in the interval keeps the estimate where
    it was. Two such readings in a row pin it (the joint really is there), and a reading ahead of a
    moving model is believed at once (the motor runs faster than its model)."""
    joint = ob.TrackJoint(ob.MotorModel.nominal(), readout=10, goal=20.0, active=True, mono_ms=0)
    joint.lo, joint.hi = 9_900_000, 10_100_000  # at rest, its estimate pinned to 10.0 ± 0.1° by earlier readings
    x0 = joint.x
    joint.observe(11)  # a degree up: an outlier until the next reading says so too
    assert joint.x == x0 and joint.outliers == 1 and joint.suspect == 1
    joint.observe(10)  # it was one
    assert joint.x == x0 and joint.outliers == 1 and joint.suspect == 0
    joint.observe(9)
    joint.observe(9)  # twice: the joint is at 9
    assert 8.5 - ob.READ_NOISE <= joint.x <= 9.6 and joint.outliers == 1
    moving = ob.TrackJoint(ob.MotorModel.nominal(), readout=0, goal=10.0, active=True, mono_ms=0)
    moving.apply(20)
    for _ in range(40):
        moving.step()
    before = moving.x
    moving.observe(-2)  # behind a joint moving up: set aside
    assert moving.x == before and moving.outliers == 1


def test_the_ratio_trusts_its_evidence_in_proportion_and_stays_bounded():
    """The feedforward's ratio (motor speed against model speed, per direction): 1 with no
    evidence, the evidence over at least ADAPT_TRAVEL of travel, within twice the model's stated
    error and RATIO_MIN..RATIO_MAX, and the evidence halved once the travel passes FORGET_TRAVEL."""
    joint = ob.TrackJoint(ob.MotorModel(error=0.3), readout=0, goal=10.0, active=True, mono_ms=0)
    assert joint.ratio(1) == joint.ratio(-1) == 1.0
    unit = ob.ANGLE_UNIT
    joint.travel, joint.gap = [unit, 10 * unit], [-unit // 2, 2 * unit]  # 1° run half a degree short; 10° 2° long
    assert joint.ratio(1) == pytest.approx(1 - 0.5 / ob.ADAPT_TRAVEL)  # 1° of travel: a third of the trust
    assert joint.ratio(-1) == pytest.approx(1.2)
    nominal = ob.TrackJoint(ob.MotorModel.nominal(), readout=0, goal=10.0, active=True, mono_ms=0)
    nominal.travel, nominal.gap = list(joint.travel), list(joint.gap)
    assert nominal.ratio(-1) == pytest.approx(1 + 2 * ob.NOMINAL_ERROR)  # a model that claims 2 %: 4 % at most
    joint.gap = [0, 10 * unit]  # as far past the model as it went: bounded
    assert joint.ratio(-1) == ob.RATIO_MAX
    joint.travel, joint.gap = [int(ob.FORGET_TRAVEL * unit), 0], [int(0.1 * ob.FORGET_TRAVEL * unit), 0]
    joint.apply(20)
    for _ in range(20):
        joint.step()
    assert joint.travel[0] < 0.6 * ob.FORGET_TRAVEL * unit  # halved on the way...
    assert joint.ratio(1) == pytest.approx(1.1, abs=0.01)  # ...and the ratio with it


@pytest.mark.parametrize("k", [1.25, 0.8])
def test_the_feedforward_learns_how_fast_each_motor_runs_against_its_model(k):
    """With every model k times too fast, the ratio each joint finds in the direction it travels
    most comes out within 3 % of 1 / k by the end of a line (the estimate's cuts are its evidence)."""
    robot = ml.robot("rrr-scara")
    servos = bench_control.perturbed_servos(3)
    models = _models_off(servos, k, error=0.3)  # (a model that far off says so)
    sim = ml.SimBackend(robot, servos=servos)
    plan = OnBoardLoop(calibrate=False).line_program(robot, *bench_control.LINES[0], models)
    sim.reset(plan.at(0.0)[0])
    tracker = HostTracker(plan, sim)
    tracker.run()
    for j, joint in enumerate(tracker.core.joints):
        sign = 1 if joint.travel[0] > joint.travel[1] else -1
        assert joint.ratio(sign) == pytest.approx(1 / k, rel=0.03), (j, joint.travel, joint.gap)


def test_lines_stay_within_1_mm_with_a_model_20_percent_slow_as_they_did_not_without_the_ratio(monkeypatch):
    """Every line of bench_control on two perturbed sets whose models all believe the motors 20 %
    slower than they are (and state a self-calibrated model's error), tracked by the mirror on the
    ideal readout (the ratio's claim; what a noisy readout costs the mirror is bench_control's
    readout sets): within 1 mm of the line with the learnt ratio; held at 1 (the controller before
    it), the same lines went further than 1 mm off."""
    robot = ml.robot("rrr-scara")
    loop = OnBoardLoop(calibrate=False)

    def worst():
        out = 0.0
        for index in (0, 3):
            servos = bench_control.perturbed_servos(index)
            models = _models_off(servos, 0.8, error=ob.CALIBRATED_ERROR)
            sim = ml.SimBackend(robot, servos=servos, readout_model=ml.ReadoutModel.ideal())
            out = max([out] + [loop.linear(sim, a, b, models=models).metrics()["max_line_deviation_mm"]
                               for a, b in bench_control.LINES])
        return out

    assert worst() <= 1.0
    monkeypatch.setattr(ob, "RATIO_MIN_PERCENT", 100)
    monkeypatch.setattr(ob, "RATIO_MAX_PERCENT", 100)
    assert worst() > 1.0

# ---- the mirror on the simulator ------------------------------------------------------------------

def _measure_mirror(readout_model):
    return bench_control.measure(2, 2, ptp_moves=[bench_control.PTP_MOVES[i] for i in (0, 1, 5)],
                                 lines=[bench_control.LINES[i] for i in (0, 3)], controller=OnBoardLoop(),
                                 readout_model=readout_model)


@pytest.fixture(scope="module")
def measured():
    return _measure_mirror(ml.ReadoutModel.ideal())


def test_the_on_board_algorithm_meets_the_goals_on_the_simulator(measured):
    """The issue's goals for the mirror (the on-board algorithm run from Python) on 2 motor seeds
    and 2 perturbed sets, self-calibrated, on the ideal readout (the algorithm's own figures; the
    readout sets' are bench_control's, and the next test's)."""
    missed = [f"{what}: {value:.3f} (goal {limit:g})" for what, value, limit, met in bench_control.goals(measured) if not met]
    assert not missed, missed


def test_on_the_noisiest_readout_the_mirror_stays_within_twice_the_goals():
    """Issue 25: on a readout with noise of sd 0.2°, 30 ms of age and one reading in ten a degree
    off, the same moves end within twice the accuracy goals (the host side's figures are the goals
    themselves): PTP median 0.6 mm, worst 2 mm, lines within 2 mm of the line."""
    rows = _measure_mirror(bench_control.READOUT_SETS["all of them"])
    got = {what: value for what, value, _, _ in bench_control.goals(rows)}
    assert got["PTP final TCP error, median (mm)"] <= 0.6, got
    assert got["PTP final TCP error, worst (mm)"] <= 2.0, got
    assert got["line max deviation, worst (mm)"] <= 2.0, got


# ---- the relay's new commands, in the firmware --------------------------------------------------

def _kinds(replies):
    return [str(r) for r in replies]


@pytest.fixture
def mega(relay):
    relay.configure()
    return relay


def _upload(mega, frames):
    for body in frames:
        assert _kinds(mega.command(body))[-1].startswith("OK"), body


def test_track_commands_are_checked_before_anything_moves(mega):
    plan = OnBoardLoop(calibrate=False).program(ml.ptp([0, 0, 0], [20, -10, 5]), [ob.MotorModel.nominal()] * 3)
    assert _kinds(mega.command("RUN 0 0 0")) == ["ERR CONFIG"]  # no models, no goal, no segments
    assert _kinds(mega.command("MOT 1 8 2759 1000 1000 80 250 500 400")) == ["ERR PARSE"]  # protocol 5: and its error
    assert _kinds(mega.command("MOT 4 8 2759 1000 1000 80 250 500 400 2")) == ["ERR RANGE"]
    assert _kinds(mega.command("MOT 1 8 2759 1000 1000 80 250 500 0 2")) == ["ERR RANGE"]
    assert _kinds(mega.command("MOT 1 8 2759 1000 1000 80 250 500 400 0")) == ["ERR RANGE"]
    assert _kinds(mega.command("MOT 1 8 2759 1000 1000 80 250 500 400 51")) == ["ERR RANGE"]
    assert _kinds(mega.command("CO 1 3 1 2 3 4")) == ["ERR RANGE"]  # past the sixth coefficient
    assert _kinds(mega.command("CO 1 0 10000000")) == ["ERR RANGE"]
    assert _kinds(mega.command("SEG 0 500")) == ["ERR PARSE"]  # protocol 4: seq, ms and whether it is the last
    assert _kinds(mega.command("SEG 0 500 2")) == ["ERR RANGE"]
    assert _kinds(mega.command("SEG 0 500 0")) == ["ERR CONFIG"]  # no joint has coefficients
    _upload(mega, plan.frames()[:3])
    assert _kinds(mega.command("RUN 0 0 0")) == ["ERR CONFIG"]  # models but no goal, no segment
    assert _kinds(mega.command("GOAL 0 0 200000")) == ["ERR LIMIT 3"]  # 200° is past joint 3's 180°
    assert _kinds(mega.command("GOAL 0 0 1800001")) == ["ERR RANGE"]
    assert _kinds(mega.command("CO 1 0 0 0 0 0")) == ["OK CO 1"]
    assert _kinds(mega.command("SEG 0 500 0")) == ["ERR CONFIG"]  # joints 2 and 3 have none
    assert _kinds(mega.command("CO 2 0 0 0 0 0")) == ["OK CO 2"]
    assert _kinds(mega.command("CO 3 0 0 200000 0 0")) == ["OK CO 3"]
    assert _kinds(mega.command("SEG 0 500 0")) == ["ERR LIMIT 3"]  # joint 3's segment ends at 200°
    assert _kinds(mega.command("CO 3 0 0 0 1500000 -1500000")) == ["OK CO 3"]
    assert _kinds(mega.command("SEG 0 500 0")) == ["ERR LIMIT 3"]  # it peaks at 222° (tau 2/3) and ends at 0
    assert _kinds(mega.command("CO 3 0 0 0 600000 -600000")) == ["OK CO 3"]  # peaks at 89°: inside
    assert _kinds(mega.command("SEG 1 500 0")) == ["ERR SEQ 0"]
    assert _kinds(mega.command("SEG 0 500 1")) == ["ERR CONFIG"]  # the last segment needs the goal
    assert _kinds(mega.command("GOAL 0 0 5000")) == ["OK GOAL"]
    assert _kinds(mega.command("SEG 0 500 1")) == ["OK SEG 0 0"]  # the plan's last: no more room
    assert _kinds(mega.command("CO 1 0 0 0 0 0")) == ["ERR FULL"]
    assert _kinds(mega.command("SEG 1 500 0")) == ["ERR CONFIG"]  # nothing staged
    assert _kinds(mega.command("RUN 0 0 600001")) == ["ERR RANGE"]
    assert _kinds(mega.command("RUN 0 0 -2")) == ["ERR RANGE"]
    assert not mega.bus.pwm_frames() or all(p == 0 for _, p in mega.bus.pwm_frames()), "nothing may move"


def test_the_segments_are_bounded_and_a_stop_clears_them(mega):
    _upload(mega, [m.frame(j + 1) for j, m in enumerate([ob.MotorModel.nominal()] * 3)])
    for seq in range(proto.TRACK_SEGMENTS):
        for j in (1, 2, 3):
            mega.send(proto.encode(f"CO {j} 0 0"))
        mega.send(proto.encode(f"SEG {seq} 10 0"))
        mega.replies(0.02)
    mega.send(proto.encode("CO 1 0 0"))
    assert _kinds(mega.replies(0.3, until=lambda r: r.kind == "ERR"))[-1] == "ERR FULL"
    assert _kinds(mega.command("GOAL 0 0 0")) == ["OK GOAL"]
    mega.send(b"!")
    assert "STOPPED" in _kinds(mega.replies(0.3, until=lambda r: r.kind == "STOPPED"))
    assert _kinds(mega.command("RUN 0 0 0")) == ["ERR CONFIG"]  # the goal and the segments are gone


def test_a_pwm_sent_before_a_stop_is_refused_after_it(mega):
    """A PWM frame the relay had not taken when a stop came cannot start the robot again: one that
    the stop cut (it arrives before the frame's end) loses the part before it, and what is left
    fails its CRC; a whole one taken after the stop carries the wrong number of stops (ERR SEQ)."""
    assert _kinds(mega.command("PWM 0 20 0 0")) == ["OK PWM"]
    mega.send(proto.encode("PWM 0 30 0 0")[:-1] + b"!\n")  # the stop arrives before the frame is complete
    replies = []
    for _ in range(20):  # the stop and the refusal, in either order
        replies += _kinds(mega.replies(0.05))
        if "STOPPED" in replies and "ERR CRC" in replies:
            break
    assert "STOPPED" in replies and "ERR CRC" in replies and "OK PWM" not in replies
    assert _kinds(mega.command("PWM 0 30 0 0")) == ["ERR SEQ 1"]   # sent as if before the stop
    mega.replies(0.1)
    mega.sync()
    assert [p for _, p in mega.bus.pwm_frames()[-3:]] == [0, 0, 0]
    assert _kinds(mega.command("PWM 1 20 0 0")) == ["OK PWM"]


def test_a_pwm_refused_for_a_latched_fault_reports_the_fault(relay):
    """A PWM sent while driving goes out without waiting for its reply; if the relay has latched
    a fault meanwhile it answers ERR BUSY FAULT, and the next call names the fault itself."""
    mega = relay
    backend = mega.backend()
    backend.send([10, 0, 0])
    time.sleep(0.3)  # the host goes quiet: FAULT TIMEOUT
    backend.send([12, 0, 0])  # in flight when the fault's report arrives
    with pytest.raises(ml.relay.RelayError, match="^FAULT TIMEOUT: the host sent nothing"):
        backend.wait(0.2)


def test_an_old_host_is_told_to_upload_this_firmware(relay, monkeypatch):
    """A host of protocol 4 (the check it has always made, with its version) refuses a relay of
    protocol 5 with a sentence that says what to do."""
    monkeypatch.setattr(proto, "VERSION", 4)
    mega = relay
    with pytest.raises(ml.relay.RelayError,
                       match=r"protocol 5; this morolab speaks 'morolab-relay' protocol 4: upload the relay firmware"):
        mega.backend()


def test_a_silent_host_stops_an_on_board_move(relay):
    """On board, the loop does not need the host; the watchdog still does: a host that goes
    quiet for 100 ms during RUN gets every servo stopped."""
    plan = OnBoardLoop(calibrate=False).program(ml.ptp([0, 0, 0], [60, -40, 30]), [ob.MotorModel.nominal()] * 3)
    mega = relay
    mega.configure()
    _upload(mega, plan.frames())
    assert _kinds(mega.command("RUN " + " ".join(map(str, plan.mono_ms)))) == ["OK RUN"]
    replies = _kinds(mega.replies(0.5, until=lambda r: r.kind == "FAULT"))
    assert "FAULT TIMEOUT" in replies
    mega.sync()
    lines = mega.bus.host_lines()
    t_fault = next(t for t, text in lines if text.startswith("FAULT TIMEOUT"))
    t_run = next(t for t, text in lines if text.startswith("OK RUN"))
    assert 0.09 < t_fault - t_run < 0.13
    # (the stop goes out before the fault's report: the report's line ends up to some 3 ms after the
    # first PWM 0 frame, which bus frame was going out when the fault came deciding which servo is first)
    zeros = {dev for t, dev, p in mega.bus.pwm_frames(with_times=True) if t >= t_fault - 0.005 and p == 0}
    assert zeros == {1, 2, 3}


# ---- the real firmware tracking in simavr -------------------------------------------------------

@pytest.fixture(scope="module")
def on_board(firmware):
    """The firmware tracking on board: seed 0 (nominal models) and a perturbed set (self-calibrated
    through the relay), bench_control's 8 PTP moves and the Fig. 10 line each (a median over 16 PTP
    moves: one on-board run's final error spreads by some 0.2 mm with the phase of its readings,
    and a median of six had come out at the 0.3 mm limit), and the mirror on the simulator on the
    same moves (the mirror from the host through the relay, which runs at the host's pace, is
    bench_onboard.py's to print)."""
    return bench_onboard.measure(sets=[("seed 0", ml.servo_set(3, seed=0), False),
                                       ("perturbed 1", bench_control.perturbed_servos(1), True)],
                                 lines=bench_control.LINES[:1], host_via_relay=False)


def test_on_board_tracking_is_within_twice_the_host_side_figures(on_board):
    """The issue's check on the firmware: its figures within 2x of the host-side controller's on
    the simulator (bench_control: PTP 0.15 mm median / 0.77 mm worst, lines 0.91 mm deviation)."""
    missed = [f"{what}: {value:.3f} (limit {limit:g})" for what, value, limit, met in bench_onboard.goals(on_board) if not met]
    assert not missed, missed


def test_host_side_and_on_board_agree_in_the_harness(on_board):
    """The two implementations on the same moves and servos: each on-board run's final TCP error
    within the stated tolerance of the mirror's (the same algorithm in Python) on the simulator.
    (The mirror driving the firmware from the host, "host via relay", runs at the host's pace: on
    a busy machine it misses ticks, so bench_onboard.py prints that agreement rather than a test
    asserting it.)"""
    for row in bench_onboard.agreement(on_board, against="mirror on sim"):
        assert row["within"], row


# ---- the command line ---------------------------------------------------------------------------

def _cli(*args):
    return subprocess.run([sys.executable, "-m", "morolab", "run", *args], capture_output=True, text=True, timeout=300)


def test_cli_runs_the_on_board_controller_on_the_simulator_and_in_the_firmware(firmware):
    import json

    common = ["--robot", "rrr-scara", "--from", "209,0,0", "--to", "150,-100,0", "--control", "onboard", "--json"]
    for backend in ("sim", "simavr"):
        proc = _cli(*common, "--backend", backend)
        assert proc.returncode == 0, proc.stderr
        out = json.loads(proc.stdout)
        assert out["control"] == "onboard" and out["mode"] == "on-board closed loop", out
        # the relay's recording holds the whole-degree readout, so its metrics carry up to half a
        # degree of rounding per joint (2.6 mm per degree of joint 1 at the TCP)
        assert out["metrics"]["final_tcp_error_mm"] < (1.0 if backend == "sim" else 2.5), (backend, out["metrics"])
    proc = _cli(*common, "--group-a")
    assert proc.returncode == 2 and "--group-a is one of the paper's open-loop moves, which --control onboard replaces" in proc.stderr


# ---- what a student might pass ------------------------------------------------------------------

def test_bad_input_is_refused_with_a_reason():
    sim = ml.SimBackend("rrr-scara", seed=0)
    move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara")
    with pytest.raises(ml.InvalidInputError, match="OnBoardLoop.where must be 'board'"):
        OnBoardLoop(where="usb")
    with pytest.raises(ml.InvalidInputError, match="OnBoardLoop.decel_limit must be a positive number"):
        OnBoardLoop(decel_limit=0)
    with pytest.raises(ml.InvalidInputError, match="run\\(\\) plays a Trajectory"):
        OnBoardLoop(calibrate=False).run(sim, ml.schedule(move, 10))
    with pytest.raises(ml.InvalidInputError, match="models needs one MotorModel per joint \\(3\\)"):
        OnBoardLoop().run(sim, move, models=[ob.MotorModel.nominal()])
    with pytest.raises(ml.InvalidInputError, match="MotorModel.pwm_min must lie within 1..40"):
        ob.MotorModel(pwm_min=0)
    with pytest.raises(ml.InvalidInputError, match="nothing to plot"):
        OnBoardLoop().plot()
    program = OnBoardLoop(calibrate=False).program(move, [ob.MotorModel.nominal()] * 3)
    with pytest.raises(ml.InvalidInputError, match="ticks_ms must be tick spacings of 10..30 ms"):
        HostTracker(program, sim, ticks_ms=(5,))


def test_the_relay_refuses_a_plan_it_cannot_take(relay):
    """(A plan of more segments than the relay holds plays: tests/test_firmware_plans.py.)"""
    loop = OnBoardLoop(calibrate=False)
    mega = relay
    relay = mega.backend()
    with pytest.raises(ml.InvalidInputError, match="track\\(\\) takes a BoardProgram"):
        relay.track(ml.ptp([0, 0, 0], [10, 0, 0]))
    other = ob.MotorModel(slope=3.0)
    with pytest.raises(ml.InvalidInputError, match="tracker uses the paper's eq 17"):
        relay.track(loop.program(ml.ptp([0, 0, 0], [10, 0, 0]), [other] * 3))
    with pytest.raises(ml.relay.RelayError, match=r"the robot stands at \[0, 0, 0\]° but the plan starts at \[30.0, 0.0, 0.0\]°"):
        relay.track(loop.program(ml.ptp([30, 0, 0], [40, 0, 0]), [ob.MotorModel.nominal()] * 3), start=[30, 0, 0])
    assert not any(p for _, p in mega.bus.pwm_frames()), "nothing may move"


def test_the_plan_and_the_trace_plot():
    sim = ml.SimBackend("rrr-scara", seed=0)
    loop = OnBoardLoop(calibrate=False)
    move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara")
    loop.run(sim, move)
    assert repr(loop.trace).startswith("Trace(") and loop.trace.spread.max() <= ob.CELL + ob.READ_NOISE + 1e-9
    assert len(loop.plot().axes) == 6
    plan = loop.program(move, [ob.MotorModel.nominal()] * 3)
    assert len(plan.plot().axes) == 2
    assert repr(loop).startswith("OnBoardLoop(readout every 10 ms on board")
