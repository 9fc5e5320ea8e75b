"""The relay fails safe: the faults of issue 19's table, injected by the harness into the real
firmware in simavr (arduino/sim: a readout that jumps, sticks or lags, a blocked shaft, corrupted
replies, lost frames), several variants of each, in TRACK and DRIVE. Every one ends with every
servo at PWM 0 within the time the table asks, no joint more than 3 degrees past its limit, and the
fault named; an honest readout of the noisiest kind the project models never trips a check.

Times are the harness's simulated time: the host's pace on a busy machine does not enter them.
"""

import random
import time

import numpy as np
import pytest

import morolab as ml
from morolab.control import onboard as ob
from morolab.control.onboard_loop import OnBoardLoop
from morolab.relay import protocol as proto
from morolab.relay.simavr import SimulatedMega

SCARA = ((-100, 100), (-100, 100), (-180, 180))
LOOP = OnBoardLoop(calibrate=False)
NOMINAL = (ob.MotorModel.nominal(),) * 3


def kinds(replies):
    return [str(r) for r in replies]


def program(start, goal, models=NOMINAL):
    return LOOP.program(ml.ptp(start, goal), models)


def again_if_host_stalled(mega, attempt: int, since: float, start=(0, 0, 0)) -> bool:
    """After a run from ``since``: True (the Mega started afresh at ``start``, said) when the host
    stalled past the relay's watchdog and this was not the third attempt; the run is then repeated."""
    if attempt >= 2 or not mega.host_fell_silent(since):
        return False
    print("\nthe host stalled past the relay's watchdog on this busy machine (FAULT TIMEOUT): run again")
    mega.reset(start=start)
    return True


def run_program(mega, prog, inject=None, *, limits=SCARA, seconds=None):
    """Upload ``prog`` (raw frames), RUN it, call ``inject(t_run)`` with RUN's simulated time, and
    keep the watchdog fed until DONE or a FAULT; (the relay's frames since RUN, t_run). A run the
    relay stopped because this busy machine stalled the host past the watchdog is run again (at
    most twice, and said): the fault tests are about the relay, not the host's pace."""
    start = np.round(prog.at(0.0)[0]).astype(int).tolist()
    for attempt in range(3):
        replies, t_run = _run_program_once(mega, prog, inject, limits, seconds)
        for _, name, dev, late in mega.bus.late_faults():  # the fault acted from its arrival: say so
            print(f"\nthe {name} of servo {dev} reached the harness {1000 * late:.0f} ms after its time")
        if not again_if_host_stalled(mega, attempt, t_run, start):
            return replies, t_run
    raise AssertionError("unreachable")  # pragma: no cover


def _run_program_once(mega, prog, inject, limits, seconds):
    mega.configure(limits)
    for body in prog.frames():
        assert kinds(mega.command(body, 0.3))[-1].startswith("OK"), body
    assert kinds(mega.command(prog.run_frame())) == ["OK RUN"]
    t_run = next(t for t, text in reversed(mega.bus.host_lines()) if text.startswith("OK RUN"))
    if inject is not None:
        inject(t_run)
    replies = []
    limit = seconds if seconds is not None else 3 * prog.duration + 6
    checked = time.monotonic()
    while not any(r.kind in ("DONE", "FAULT") for r in replies):
        mega.send(b"?")
        replies += mega.replies(0.02)
        if time.monotonic() - checked > 0.5:  # by the simulated clock, which a busy machine slows
            checked = time.monotonic()
            if mega.bus.now() - t_run > limit:
                break
    return replies, t_run


def outcome(mega, since):
    """(the first FAULT or DONE line after ``since``, its time, when every servo had PWM 0 from
    then on, each joint's peak and lowest true angle) from the harness's log."""
    mega.replies(0.05)
    mega.sync()
    ends = [(t, text.split("*")[0]) for t, text in mega.bus.host_lines()
            if t >= since and text.startswith(("FAULT", "DONE"))]
    t_end, end = ends[0] if ends else (None, None)
    zeros = {}
    for t, dev, p in mega.bus.pwm_frames(with_times=True):
        if t_end is not None and t >= t_end - 0.05 and p == 0:
            zeros.setdefault(dev, t)
        elif p != 0 and dev in zeros and t > zeros[dev]:
            del zeros[dev]  # moved again after: not stopped
    motion = mega.bus.recording()
    keep = motion.t >= since
    keep[-1] = True  # a move that ended before ``since``: where it rests
    q = motion.q[keep]
    return end, t_end, (max(zeros.values()) if len(zeros) == 3 else None), q.max(axis=0), q.min(axis=0)


def past_limit(peak, low, limits=SCARA):
    return max(max(p - hi, lo - q) for p, q, (lo, hi) in zip(peak, low, limits))


def injector(fault, joint, after, *values):
    """An ``inject(t_start)`` for run_program and drive: ``fault`` (``relay.stick``, ``.block``,
    ``.offset``) on ``joint``, ``after`` s of simulated time past the start; ``.onset`` is when."""
    def inject(t_start):
        inject.onset = t_start + after
        fault(joint, inject.onset, *values)
    return inject


# ---- readout jumps by -45 deg and stays (a servo that re-zeroed): a fault within 100 ms ------------

@pytest.mark.parametrize("joint, degrees, phase", [(1, -45, 0.4), (2, 45, 0.6), (3, -30, 0.2), (1, 90, 0.9),
                                                   (2, -20, 0.5), (1, 12, 0.3)])
def test_a_servo_that_re_zeroes_is_a_fault_within_100_ms(relay, joint, degrees, phase):
    """The jump itself is more than a servo turns between two readings (FAULT JUMP, which only a
    new HELLO clears), or, smaller, a disagreement with the dead reckoning that lasts (FAULT
    FOLLOW). Issue 19: PWM 254, joint 1 to 139 deg, FAULT LIMIT after 1.1 s."""
    prog = program([0, 0, 0], [60, -40, 70])
    inject = injector(relay.offset, joint, phase * prog.duration, degrees)
    replies, _ = run_program(relay, prog, inject)
    end, t_end, stopped, peak, low = outcome(relay, inject.onset)
    print(f"\nre-zero {degrees:+d} deg, joint {joint}, at {phase:.0%}: {end} after "
          f"{1000 * (t_end - inject.onset):.0f} ms, PWM 0 after {1000 * (stopped - inject.onset):.0f} ms, "
          f"{past_limit(peak, low):+.1f} deg past a limit")
    assert end in (f"FAULT JUMP {joint}", f"FAULT FOLLOW {joint}"), kinds(replies)[-3:]
    assert abs(degrees) < 25 or end == f"FAULT JUMP {joint}", "a jump no servo can make is a JUMP"
    assert stopped is not None and stopped - inject.onset <= 0.100
    assert past_limit(peak, low) <= 3.0
    if end.startswith("FAULT JUMP"):  # only HELLO clears it
        relay.send(b"!")
        assert "STOPPED" in kinds(relay.replies(0.3, until=lambda r: r.kind == "STOPPED"))
        assert kinds(relay.command("PWM 1 10 0 0")) == ["ERR BUSY FAULT"]
        relay.send(b"?")
        assert "S FAULT 0 32 0 JUMP" in kinds(relay.replies(0.3, until=lambda r: r.kind == "S"))
        assert "OK HELLO" in " ".join(kinds(relay.command("HELLO")))


# ---- readout frozen while the motor turns: a fault, no joint past its limit -----------------------

@pytest.mark.parametrize("goal, joint, phase", [
    ([95, 30, 60], 1, 0.2), ([95, 30, 60], 1, 0.5), ([95, 30, 60], 1, 0.8), ([95, 30, 60], 1, 0.9),
    ([20, -97, 40], 2, 0.7), ([-30, 50, 175], 3, 0.85)])
def test_a_readout_that_sticks_is_a_fault_and_no_joint_passes_its_limit(relay, goal, joint, phase):
    """Toward a goal near a limit, the readout sticks at some phase of the move (the fraction of its
    travel the joint had covered when the same move without the fault got there: 0.9 is in its
    last degrees): the dead reckoning runs on, so the limit check (on the worst of the readout and
    the reckonings) and the following error stop every servo. Issue 19: joint 1 to 590 deg, then
    DONE. (The phase used to be one of the time the move took to DONE, which varies by some 300 ms
    with the tracker's top-ups at the end: a quicker second run could be DONE before 0.9 of it.)"""
    prog = program([0, 0, 0], goal)
    _, t_run = run_program(relay, prog)
    motion = relay.bus.recording()
    keep = motion.t >= t_run
    t, q = motion.t[keep] - t_run, motion.q[keep, joint - 1]
    covered = (q - q[0]) / (goal[joint - 1] - q[0])
    reached = t[np.argmax(covered >= phase)]  # when the unfaulted move had covered that much
    relay.reset(start=(0, 0, 0), robot="rrr-scara")
    inject = injector(relay.stick, joint, reached)
    replies, _ = run_program(relay, prog, inject)
    end, t_end, stopped, peak, low = outcome(relay, inject.onset)
    assert end is not None, kinds(replies)[-3:]
    print(f"\nreadout of joint {joint} stuck at {phase:.0%} toward {goal}: {end} after "
          f"{1000 * (t_end - inject.onset):.0f} ms, {past_limit(peak, low):+.1f} deg past a limit, "
          f"joint {joint} {peak[joint - 1]:.1f}/{low[joint - 1]:.1f} deg")
    if end == "DONE":  # it stuck in the last degrees, where no check can tell it from a joint
        # at rest: the tracker's top-ups (at most four short floor pulses) carry it a little on
        np.testing.assert_allclose(relay.bus.angles()[joint - 1], goal[joint - 1], atol=3.0)
    else:
        assert end.startswith("FAULT") and end.endswith(str(joint)), kinds(replies)[-3:]
    assert stopped is not None
    assert past_limit(peak, low) <= 3.0


@pytest.mark.parametrize("goal, joint, short", [([60, -40, 70], 1, 3.0), ([20, 30, -80], 3, 2.0),
                                                 ([-50, 60, 40], 2, 2.5), ([70, 10, 30], 1, 1.5)])
def test_a_readout_that_sticks_in_the_last_degrees_is_a_fault_or_done_within_its_cell(relay, goal, joint, short):
    """The readout sticks ``short`` degrees before the goal, where no following error shows (the
    joint slows to its rest): the tracker's top-ups cannot move the readout, so the move comes to
    rest off its goal by the relay's own account and is FAULT SHORT naming the joint and its error
    (or FOLLOW, should the top-ups' travel show first). DONE only where the stuck readout's cell
    holds an estimate within ARRIVE (2.5 deg) of the goal (the readout within 3 deg of it)."""
    prog = program([0, 0, 0], goal)
    _, t_run = run_program(relay, prog)
    motion = relay.bus.recording()
    sign = np.sign(goal[joint - 1])
    near = (motion.t > t_run) & (sign * (goal[joint - 1] - motion.q[:, joint - 1]) <= short)
    when = motion.t[np.argmax(near)] - t_run  # when the joint came within ``short`` of its goal
    relay.reset(start=(0, 0, 0), robot="rrr-scara")
    inject = injector(relay.stick, joint, when)
    replies, _ = run_program(relay, prog, inject)
    end, t_end, stopped, peak, low = outcome(relay, inject.onset)
    stuck = [r.ints[joint] for r in replies if r.kind == "T"][-1]
    print(f"\nreadout of joint {joint} stuck {short:g} deg short at {when:.2f} s: {end}, readout {stuck}, "
          f"truth {np.round(relay.bus.angles(), 2)}")
    assert end is not None, kinds(replies)[-3:]
    if end == "DONE":
        assert abs(goal[joint - 1] - stuck) <= ob.ARRIVE + 0.5, (end, stuck)
        return
    assert end.split()[:3] in (["FAULT", "SHORT", str(joint)], ["FAULT", "FOLLOW", str(joint)]), end
    if end.startswith("FAULT SHORT"):
        error = proto.decode(proto.encode(end)).ints[1] / 100
        assert abs(error - (goal[joint - 1] - stuck)) <= 0.6, (error, stuck)
    assert stopped is not None and past_limit(peak, low) <= 3.0


# ---- a blocked joint: a fault within 1 s -------------------------------------------------------

@pytest.mark.parametrize("joint, phase, goal", [(1, 0.3, [60, -40, 70]), (2, 0.6, [60, -40, 70]),
                                                (3, 0.0, [10, 20, 90]), (1, 0.85, [80, 10, -30])])
def test_a_blocked_joint_is_a_fault_within_1_s(relay, joint, phase, goal):
    """A joint held by a cable or a hand: its readout stops while its model says it turns (FAULT
    FOLLOW). Issue 19: pushed at PWM 67 for 5.4 s, then DONE 75 deg short."""
    prog = program([0, 0, 0], goal)
    inject = injector(relay.block, joint, max(0.05, phase * prog.duration))
    replies, _ = run_program(relay, prog, inject)
    end, t_end, stopped, peak, low = outcome(relay, inject.onset)
    print(f"\njoint {joint} blocked at {phase:.0%}: {end} after {1000 * (t_end - inject.onset):.0f} ms")
    assert end == f"FAULT FOLLOW {joint}", kinds(replies)[-3:]
    assert stopped is not None and stopped - inject.onset <= 1.0
    assert past_limit(peak, low) <= 3.0


# ---- a motor model from another servo: a fault naming the joint, never DONE off the goal ---------

@pytest.mark.parametrize("gain", [0.2, 5.0])
def test_a_motor_model_far_from_the_servo_is_a_fault(relay, gain):
    """Models at 0.2x and 5x the servos' gains: the move arrives, or ends in a fault that names
    a joint (the following error; a limit the too-fast joint nears; FAULT LATE with the worst
    joint's error at the timeout; or FAULT SHORT, at rest off the goal with the top-ups spent),
    never in a DONE that leaves a joint off its goal by more than the relay can tell: DONE means
    every estimate within ARRIVE (2.5 deg, what an honest noisy readout can leave it off by) of its
    goal, and an estimate lies in its readout's 1-degree cell. Issue 19: DONE at the timeout, 3.6 /
    11.6 deg off."""
    models = (ob.MotorModel(gain_forward=gain, gain_reverse=gain),) * 3
    goal = [60, -40, 30]
    prog = program([0, 0, 0], goal, models)
    replies, t_run = run_program(relay, prog)
    end, t_end, stopped, peak, low = outcome(relay, t_run)
    off = np.abs(relay.bus.angles() - goal).max()
    print(f"\nmodel at {gain:g}x: {end} after {t_end - t_run:.2f} s, the worst joint {off:.2f} deg off its goal")
    assert end is not None, kinds(replies)[-3:]
    if end == "DONE":  # the tracker's own loop made up for the model: the move arrived
        assert off <= ob.ARRIVE + 1.0, off
    else:
        assert end.split()[1] in ("FOLLOW", "LATE", "LIMIT", "SHORT"), end
        assert proto.decode(proto.encode(end)).joint in (1, 2, 3)
    assert stopped is not None and past_limit(peak, low) <= 3.0


def test_a_move_that_times_out_is_fault_late_naming_the_worst_joint(relay):
    """A move the tracker never finishes (here joint 1 is told to head for its goal only after
    10 minutes, so it neither cuts its drive nor stops tracking): at 3 x the plan + 4 s it is
    FAULT LATE, naming the joint furthest from its goal and that error, not DONE."""
    prog = program([0, 0, 0], [30, -20, 25])
    late = ob.BoardProgram(prog.models, prog.durations_ms, prog.coefficients, (600000,) + prog.mono_ms[1:])
    replies, t_run = run_program(relay, late, seconds=3 * prog.duration + 8)
    end, t_end, stopped, _, _ = outcome(relay, t_run)
    print(f"\njoint 1 never cutting: {end} after {t_end - t_run:.2f} s")
    reply = proto.decode(proto.encode(end))
    assert reply.code is proto.Code.FAULT_LATE, kinds(replies)[-3:]
    assert 3 * prog.duration + 4.0 <= t_end - t_run <= 3 * prog.duration + 4.1
    truth_error = np.abs(late.goal - relay.bus.angles())
    assert abs(reply.ints[1] / 100 - (late.goal - relay.bus.angles())[reply.joint - 1]) <= 0.6
    assert truth_error[reply.joint - 1] >= truth_error.max() - 1.0
    assert stopped is not None


# ---- DRIVE: the host sets the PWMs, the relay checks the readout ------------------------------

def drive(mega, pwm, inject, seconds=2.0):
    """Hold ``pwm`` (DRIVE) with the watchdog fed, ``inject(t_start)`` at the simulated start;
    the RelayError that ended it (or None) and the start's simulated time (run again, as
    run_program does, when this busy machine stalled the host past the watchdog)."""
    start = np.round(mega.bus.angles()).tolist()
    for attempt in range(3):
        err, t_start = _drive_once(mega, pwm, inject, seconds)
        if not again_if_host_stalled(mega, attempt, t_start, start):
            return err, t_start
    raise AssertionError("unreachable")  # pragma: no cover


def _drive_once(mega, pwm, inject, seconds):
    backend = mega.backend()
    backend.send(pwm)
    t_start = next(t for t, text in reversed(mega.bus.host_lines()) if text.startswith("OK PWM"))
    inject(t_start)
    try:
        backend.wait(seconds)
    except ml.relay.RelayError as err:
        return err, t_start
    backend.stop()
    return None, t_start


@pytest.mark.parametrize("pwm, delay", [([40, 0, 0], 0.3), ([0, -60, 0], 0.2), ([0, 0, 25], 0.4)])
def test_a_blocked_joint_in_drive_is_a_fault_within_1_s(relay, pwm, delay):
    joint = next(j for j, p in enumerate(pwm, start=1) if p)
    inject = injector(relay.block, joint, delay)
    err, _ = drive(relay, pwm, inject)
    end, t_end, stopped, peak, low = outcome(relay, inject.onset)
    print(f"\nDRIVE {pwm}, joint {joint} blocked: {end} after {1000 * (t_end - inject.onset):.0f} ms")
    assert err is not None and err.code is proto.Code.FAULT_FOLLOW and err.reply.joint == joint
    assert stopped - inject.onset <= 1.0
    assert past_limit(peak, low) <= 3.0


@pytest.mark.parametrize("delay", [0.1, 0.25, 0.33])
def test_a_readout_that_sticks_in_drive_stops_the_joint_before_its_limit(relay, delay):
    """PWM 60 toward joint 1's +100 deg limit, the readout sticking at 20, 50 and 70 deg on the
    way: the dead reckoning of the slowest motor runs on, and the limit check on the worse of the
    readout and it, or the following error, stops every servo before the joint passes its limit."""
    inject = injector(relay.stick, 1, delay)
    err, t_start = drive(relay, [60, 0, 0], inject)
    end, t_end, stopped, peak, low = outcome(relay, inject.onset)
    print(f"\nDRIVE PWM 60, readout stuck after {delay:g} s: {end}, joint 1 peaked at {peak[0]:.1f} deg")
    assert err is not None and err.code in (proto.Code.FAULT_FOLLOW, proto.Code.FAULT_LIMIT) and err.reply.joint == 1
    assert peak[0] <= 100 + 3.0


def test_a_servo_that_re_zeroes_in_drive_is_a_jump(relay):
    inject = injector(relay.offset, 2, 0.3, -45)
    err, _ = drive(relay, [0, 30, 0], inject)
    end, t_end, stopped, _, _ = outcome(relay, inject.onset)
    assert err is not None and err.code is proto.Code.FAULT_JUMP and err.reply.joint == 2
    assert stopped - inject.onset <= 0.100


# ---- an honest readout of the noisiest kind never trips a check ----------------------------------

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_control  # noqa: E402

#: The noisiest honest readout the project models (issue 25): a normal error of 0.2 deg sd before
#: the rounding, readings up to 30 ms old, one reading in ten a degree off.
HONEST = {"sd": 0.2, "age_ms": 30, "outliers": 0.1}


def true_models(servos):
    """What a perfect calibration would give: each simulated servo's own parameters."""
    return tuple(ob.MotorModel(pwm_min=s.pwm_min, v_min=s.v_min, gain_forward=s.gain,
                               gain_reverse=s.gain * s.reverse_gain, tau_driver=s.tau_driver, tau_rotor=s.tau_rotor,
                               tau_coast=s.tau_coast,
                               coast_decel=s.coast_decel) for s in servos)


@pytest.mark.parametrize("label, servos, models", [
    ("seed 0, nominal models", ml.servo_set(3, seed=0), NOMINAL),
    ("seed 3, nominal models", ml.servo_set(3, seed=3), NOMINAL),
    ("perturbed 1, true models", bench_control.perturbed_servos(1), true_models(bench_control.perturbed_servos(1))),
    ("perturbed 2, true models", bench_control.perturbed_servos(2), true_models(bench_control.perturbed_servos(2))),
])
def test_an_honest_noisy_readout_never_trips_a_check(firmware, label, servos, models):
    """On board (TRACK), through the host's closed loop (DRIVE) and as a schedule (PLAY), on
    servos whose readouts have the noise, age and outliers above: every move ends without a fault,
    over PTP moves and lines of bench_control. (A run the relay stopped because this busy machine
    stalled the host past the watchdog is run again, at most twice, and said.)"""
    robot = ml.robot("rrr-scara")
    host = OnBoardLoop(calibrate=False, where="host")
    moves = [(ml.ptp(a, b, robot=robot), LOOP) for a, b in bench_control.PTP_MOVES[:4]]
    moves += [(ml.linear(*bench_control.LINES[0], robot=robot, resolution=10), LOOP), (moves[1][0], host)]
    for k, (traj, loop) in enumerate(moves):
        for attempt in range(3):
            with SimulatedMega(start=traj.waypoints[0], servos=servos) as mega:
                mega.seed(100 + k)
                for j in (1, 2, 3):
                    mega.noise(j, **HONEST)
                backend = mega.backend(telemetry_ms=10)
                try:
                    loop.run(backend, traj, models=models)
                    backend.run(ml.schedule(ml.ptp(np.round(backend.angles()), traj.waypoints[0]), 10))
                except ml.relay.RelayError as err:
                    if attempt < 2 and err.code is proto.Code.FAULT_TIMEOUT and mega.host_fell_silent():
                        print(f"\n{label}, move {k}: the host stalled past the watchdog; run again")
                        continue
                    raise
                mega.sync()
                faults = [text for _, text in mega.bus.host_lines() if text.startswith("FAULT")]
                assert not faults, (label, k, faults)
                break


# ---- '!' within 10 ms in TRACK, at every phase of a move --------------------------------------------

def stop_latency(relay, prog, phase, inject=None) -> tuple[float, float]:
    """Upload and RUN ``prog`` (raw frames), ``inject(t_run)`` if given, and send '!' at ``phase``
    of its plan's time by the simulated clock: (s from the '!' arriving to every servo at PWM 0,
    the phase it came at)."""
    for body in prog.frames():
        relay.send(proto.encode(body))
        assert kinds(relay.replies(0.3, until=lambda r: r.kind in ("OK", "ERR")))[-1].startswith("OK"), body
    relay.send(proto.encode(prog.run_frame()))
    assert "OK RUN" in kinds(relay.replies(0.3, until=lambda r: r.kind in ("OK", "ERR")))
    t_run = next(t for t, text in reversed(relay.bus.host_lines()) if text.startswith("OK RUN"))
    if inject is not None:
        inject(t_run)
    while relay.bus.now() - t_run < phase * prog.duration - 0.01:  # the simulated clock
        relay.send(b"?")
        relay.replies(0.005)
    relay.send(b"!")
    assert "STOPPED" in kinds(relay.replies(0.5, until=lambda r: r.kind == "STOPPED"))
    relay.replies(0.03)
    relay.sync()
    bang = relay.bus.host_bytes(b"!")[-1]
    zeros = {}
    for t, dev, p in relay.bus.pwm_frames(with_times=True):
        if t >= bang and p == 0:
            zeros.setdefault(dev, t)
    assert set(zeros) == {1, 2, 3}, (phase, zeros)
    return max(zeros.values()) - bang, (bang - t_run) / prog.duration


def test_a_stop_acts_within_10_ms_at_every_phase_of_an_on_board_move(relay):
    """52 moves on board, each stopped by '!' at another phase (from its first tick to well after
    its plan's time, where the tracker tops up and settles): every servo has PWM 0 within 10 ms
    of the '!' arriving, whatever the tracker was computing (issue 19: 13.7-23.6 ms near the goal).
    The stop is acted on inside the tracker's longer computations, and its three joints' decisions
    go one per pass of the relay's loop."""
    rng = random.Random(19)
    phases = list(np.linspace(0.02, 1.9, 52))
    rng.shuffle(phases)
    relay.configure(SCARA)
    latencies, when = [], []
    for phase in phases:
        start = np.round(relay.bus.angles()).astype(int)
        goal = []
        for q, (lo, hi) in zip(start, SCARA):  # every joint 20-60 deg from where it stands, inside its limits
            delta = rng.choice((-1, 1)) * rng.uniform(20, 60)
            goal.append(q + delta if lo + 5 <= q + delta <= hi - 5 else q - delta)
        latency, at = stop_latency(relay, program(start, goal), phase)
        latencies.append(latency)
        when.append(at)
    latencies = np.array(latencies) * 1000
    print(f"\n'!' in TRACK, {len(latencies)} stops at {min(when):.2f}..{max(when):.2f} of the plan's time: every servo "
          f"at PWM 0 after median {np.median(latencies):.2f} ms, worst {latencies.max():.2f} ms")
    assert len(latencies) >= 50 and min(when) < 0.1 and max(when) > 1.5
    assert latencies.max() <= 10.0


def test_a_stop_acts_within_10_ms_while_three_joints_cut_and_top_up_together(relay):
    """A short move whose three joints all come to their goals at once, on models stating 30 %
    error, with every readout showing 1.2 times the travel its joint makes faster than 3 deg/s: the
    three joints cut, land and top up in the same ticks, whose decisions then take about 20 ms, and
    the models' catch-up after them about as long. '!' at 41 phases from mid-move to well past the plan's time: every servo at
    PWM 0 within 10 ms of it (red team: 14.7-15.6 ms, the catch-up served no stop)."""
    import dataclasses

    models = tuple(dataclasses.replace(NOMINAL[0], error=0.3) for _ in range(3))
    travel = np.array([30, -25, 40]) * 1000  # a quintic in 450 ms, faster than the planner would make it
    quintic = np.outer(travel, [0, 0, 0, 10, -15, 6])
    prog = ob.BoardProgram(models, (450,), quintic[None], (0, 0, 0))
    relay.configure(SCARA)

    def over_read(t_run):
        for j in (1, 2, 3):
            relay.miscount(j, t_run, 1.2, 1.2, above_dps=3.0)

    latencies = []
    # (300 to 540 ms after RUN, every 7.5 ms, where the joints land and top up together; then to 1060 ms)
    for phase in np.concatenate([np.linspace(0.67, 1.2, 33), np.linspace(1.3, 2.35, 8)]):
        relay.reset(start=(0, 0, 0), robot="rrr-scara")
        relay.configure(SCARA)
        latency, _ = stop_latency(relay, prog, phase, over_read)
        latencies.append(latency)
    latencies = np.array(latencies) * 1000
    print(f"\n'!' while three joints cut and top up: median {np.median(latencies):.2f} ms, "
          f"worst {latencies.max():.2f} ms")
    assert latencies.max() <= 10.0


# ---- a noisy bus: corrupted replies, lost frames ---------------------------------------------------

@pytest.mark.parametrize("fault, fraction", [("corrupt", 0.01), ("lose", 0.01), ("corrupt", 0.1), ("lose", 0.1)])
def test_corrupted_replies_and_lost_frames_on_the_bus(relay, fault, fraction):
    """Replies with a byte garbled, or frames lost on the bus: the relay checks every reply's
    checksum and asks again at once. At 1 % the move ends DONE at its goal; at 10 % two misses in a
    row now and then make a servo lost (FAULT SERVO, every servo stopped) — never a motion beyond a
    limit, never a garbled angle taken."""
    relay.seed(7)
    getattr(relay, fault)(fraction)
    goal = [50, -35, 60]
    replies, t_run = run_program(relay, program([0, 0, 0], goal))
    end, t_end, stopped, peak, low = outcome(relay, t_run)
    print(f"\n{fault} {fraction:.0%}: {end}, final {np.round(relay.bus.angles(), 2)}")
    assert end is not None and past_limit(peak, low) <= 3.0
    if fraction <= 0.01:
        assert end == "DONE"
        np.testing.assert_allclose(relay.bus.angles(), goal, atol=0.5)
    else:
        assert end == "DONE" or end.startswith("FAULT SERVO"), end
