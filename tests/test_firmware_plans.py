"""Every plan the simulator plays also plays on the relay (the real firmware in simavr): a schedule
whose slots are longer than a setpoint holds, and an on-board program of 200 segments, which the
relay cannot hold at once and the host refills while it tracks.
"""

import re
import sys
from pathlib import Path

import numpy as np
import pytest

import morolab as ml
from morolab.control import onboard as ob
from morolab.control.onboard_loop import HostTracker, OnBoardLoop
from morolab.relay import protocol as proto
from morolab.relay.simavr import SimulatedMega

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_onboard  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "arduino" / "morolab_relay" / "relay_config.h"
#: How late the relay may send a servo's new PWM: the bus serves one exchange at a time, so a PWM
#: waits behind the exchange in progress, a readout the relay gives up on after
#: RELAY_SERVO_TIMEOUT_MS (checked with millis(), so up to a millisecond more), then its own frame
#: (about a millisecond at 115200 baud) and those of the servos before it (PWMs go out in servo order).
SERVO_TIMEOUT_MS = int(re.search(r"^#define RELAY_SERVO_TIMEOUT_MS (\d+)", CONFIG.read_text(), re.M).group(1))
PWM_LATENESS = (SERVO_TIMEOUT_MS + 1 + 3 * 1.0) / 1000


# ---- schedules ---------------------------------------------------------------------------------

#: A 3.3 s move (t1,max of its shortest joint at v_min), and a continuous one through a via point.
SLOW = ml.ptp([0, 0, 0], [91, -100, 95])
VIA = ml.continuous_ptp([[0, 0, 0], [40, -30, 50], [70, 20, 90]])
#: A line of the TCP (many short slots; one whose open-loop joints stay inside the limits, which
#: the relay holds them to), and a trapezoid PTP sampled at each slot's end.
LINE = ml.linear((120, -120, 0), (200, -40, 0), robot=ml.robot("rrr-scara"), resolution=10)
TRAPEZOID = ml.ptp([10, -20, 0], [-60, 45, 120], profile="trapezoid")
SCHEDULES = [(SLOW, 3, "midpoint"), (SLOW, 1, "midpoint"), (SLOW, 2, "end"), (SLOW, 10, "midpoint"),
             (VIA, 2, "midpoint"), (VIA, 10, "start"), (LINE, 2, "midpoint"), (TRAPEZOID, 4, "end")]


def pwm_changes(times, pwms) -> list[list[tuple[float, int]]]:
    """Per joint, (time s, PWM) at each change of what the servo was sent (the first PWM too)."""
    out = []
    for column in np.asarray(pwms, dtype=int).T:
        keep = np.append(True, np.diff(column) != 0)
        out.append(list(zip(np.asarray(times, dtype=float)[keep], column[keep].tolist())))
    return out


def relay_changes(mega) -> list[list[tuple[float, int]]]:
    """What the relay sent each servo on its bus from GO on, as pwm_changes, the time from the
    first frame of the stream (the first setpoint's start on the board's clock)."""
    t_go = next(t for t, text in mega.bus.host_lines() if text.startswith("OK GO"))
    frames = [(t, dev, p) for t, dev, p in mega.bus.pwm_frames(with_times=True) if t >= t_go - 0.01]
    t0 = frames[0][0]
    out = []
    for dev in range(1, 4):
        rows = [(t - t0, p) for t, d, p in frames if d == dev]
        out.append(pwm_changes([t for t, _ in rows], [[p] for _, p in rows])[0])
    return out


@pytest.mark.parametrize("trajectory, slots, sampling", SCHEDULES)
def test_every_schedule_the_simulator_plays_also_plays_on_the_relay(firmware, trajectory, slots, sampling):
    """The same schedule on the simulator and on the relay, on servos with the same parameters:
    each servo is sent the same PWMs in the same order, each change within PWM_LATENESS of the
    other's (the relay's bus serves one exchange at a time), the final stop included; a
    slot longer than a setpoint holds (1 s: a 3.3 s move in 3 slots) goes out as several setpoints
    of its PWMs; both end within 2 deg (issue 19: ERR RANGE on the relay)."""
    schedule = ml.schedule(trajectory, slots, sampling=sampling)
    sim = ml.SimBackend("rrr-scara")
    expected = sim.run(schedule, settle=0.4)
    with SimulatedMega(servos=sim.servos, start=schedule.start) as mega:
        mega.backend().run(schedule, settle=0.4)
        truth = mega.bus.recording()
        played = [text for t, text in mega.bus.host_lines() if text.startswith("DONE")]
        on_relay = relay_changes(mega)
    on_sim = pwm_changes(expected.t[1:] - sim.dt, expected.pwm[1:])  # the PWM in force over each step
    print(f"\n{slots} slots of {trajectory.duration:.2f} s ({sampling}): relay {np.round(truth.q[-1], 1)}, "
          f"simulator {np.round(expected.q[-1], 1)}, {sum(map(len, on_sim))} changes of PWM")
    assert played, "the relay played the whole schedule"
    for j, (relay_rows, sim_rows) in enumerate(zip(on_relay, on_sim), start=1):
        assert [p for _, p in relay_rows] == [p for _, p in sim_rows], f"joint {j}"
        gaps = np.abs(np.array([t for t, _ in relay_rows]) - np.array([t for t, _ in sim_rows]))
        assert gaps.max() <= PWM_LATENESS, (j, gaps.max())
    np.testing.assert_allclose(truth.q[-1], expected.q[-1], atol=2.0)


def test_a_slow_schedule_goes_out_as_setpoints_of_at_most_a_second():
    from morolab.relay import streaming

    schedule = ml.schedule(SLOW, 3)
    assert SLOW.duration > 3.2 and np.diff(np.append(schedule.t, schedule.duration)).max() > 1.0
    rows = streaming.setpoint_rows(schedule)
    assert max(ms for ms, _ in rows) <= streaming.MAX_SETPOINT_MS
    assert sum(ms for ms, _ in rows) == round(schedule.duration * 1000)
    assert len(rows) == 6  # each of the 3 slots of about 1.1 s as two setpoints


# ---- where a PWM change lands among the readings (what self-calibration learns from) --------------

def level_pattern(servos, levels, first=0.05, growth=0.037):
    """A calibration-like pattern: each level above each servo's dead band (None: PWM 0), held
    ``first`` s, each next one ``growth`` s longer (so the changes fall at every phase of the
    read cycle), as the Schedule self-calibration plays."""
    from morolab.control.calibration import pattern_schedule

    return pattern_schedule([(np.array([0 if level is None else s.pwm_min + level for s in servos]), first + growth * i)
                             for i, level in enumerate(levels)], servos)


def reading_offset(times, readout, truth) -> tuple[float, int]:
    """(s, mismatches): the shift from a recording's time axis to the simulated clock at which the
    fewest of a joint's readings disagree with the cell of its true angle, the middle of the
    best range."""
    shifts = np.arange(0.0, 0.4, 0.0001)
    bad = np.array([np.sum(np.abs(np.interp(times + d, truth.t, truth.q) - readout) > 0.5 + 1e-9) for d in shifts])
    best = shifts[bad == bad.min()]
    return float(best.mean()), int(bad.min())


@pytest.mark.parametrize("servo_set", [1, 4])
def test_a_schedule_s_pwm_changes_land_where_self_calibration_places_them(firmware, servo_set):
    """Self-calibration through the relay steps its belief with each joint's PWM change where the
    change lands among that joint's readings (``RelayBackend.pwm_delay``, from PROTOCOL.md's bus
    timing): found from the emulated servos' true angles, each joint's changes land within 1.5 ms
    of it in the median and 3 ms always (the exchange in progress, up to 2 ms, and the shift found
    from whole-degree readings, good to about a millisecond). (When a round of PWMs started wherever the bus's turn stood, joint 1's
    change landed anywhere from 3 to 9 ms late, and the calibration learnt motors 9 % fast in the
    median.)"""
    import bench_control

    servos = bench_control.perturbed_servos(servo_set)
    schedule = level_pattern(servos, [0, 8, 0, 3, None, 1, 0, 12, None, 0])
    with SimulatedMega(servos=servos) as mega:
        backend = mega.backend(telemetry_ms=10)
        recording = backend.run(schedule, settle=0.1)
        truth = mega.bus.recording()
        frames = mega.bus.pwm_frames(with_times=True)
        stated = backend.pwm_delay
    times = recording.t - backend.schedule_start
    changes = [t for t, _ in schedule.commands()][1:]
    for j in range(3):
        shift, bad = reading_offset(times, recording.readout[:, j], ml.relay.simavr.Motion(truth.t, truth.q[:, j]))
        assert bad <= 0.05 * len(times), f"joint {j + 1}: {bad} of {len(times)} readings fit no shift"
        writes = np.array([t for t, dev, _ in frames if dev == j + 1])
        landed = np.array([writes[writes > shift + t - 0.001][0] - shift - t for t in changes])
        print(f"\njoint {j + 1}: lands {np.round(landed * 1000, 1)} ms after its time, stated {stated[j] * 1000:.1f}")
        assert abs(np.median(landed) - stated[j]) <= 0.0015, (j + 1, np.median(landed))
        assert np.abs(landed - stated[j]).max() <= 0.003, (j + 1, landed)


def test_a_telemetry_frame_is_stamped_when_its_read_cycle_begins_asking(firmware):
    """Each ``T`` frame's stamp is when its read cycle's first request went out, in the cycles where a
    setpoint's PWMs were written first too (self-calibration's patterns change their PWMs on the
    read timer's tick, as this one does every 60 ms): from each frame's stamp to the first request
    nearest it the time stays the same within 1.5 ms over the run. (Stamped when the cycle was asked
    for, every such cycle's readings came some 5 ms after the time the telemetry gave them, and
    self-calibrations through the relay learnt speeds up to 27 % off, against 12 % on the simulator.)"""
    from morolab.sim import makeblock as mb

    servos = ml.servo_set(3, seed=0)
    schedule = level_pattern(servos, [0, 8, 0, 3, None, 1, 0, 12, None, 0], first=0.06, growth=0.0)
    with SimulatedMega(servos=servos) as mega:
        mega.log_frames()
        mega.backend(telemetry_ms=10).run(schedule, settle=0.1)
        mega.sync()
        asks = np.array([t for t, f in mega.bus.frames(with_times=True) if f == mb.read_angle_request(1)])
        lines = mega.bus.host_lines()
    go = next(t for t, text in lines if text.startswith("OK GO"))
    stamped = [(t, proto.decode(text.encode()).ints[0] / 1000) for t, text in lines if text.startswith("T ") and t > go]
    assert len(stamped) >= 50, len(stamped)
    asks = asks - go  # on the board's clock, which starts with GO, less the constant found next
    # the board's clock against the bus's: the usual time from a stamp to the request nearest it
    offset = np.median([min(asks - stamp, key=abs) for _, stamp in stamped])
    gaps = np.array([min(asks - stamp - offset, key=abs) for _, stamp in stamped])
    print(f"\nfrom each stamp to its first request, less the usual {offset * 1000:.1f} ms: {np.round(gaps * 1000, 1)} ms")
    assert np.abs(gaps).max() <= 0.0015, np.round(gaps * 1000, 1)


# ---- 200 segments on board, refilled while the relay tracks ------------------------------------------

def recut(program: ob.BoardProgram, segments: int) -> ob.BoardProgram:
    """The same plan as ``segments`` cubic segments of equal length (Hermite between the plan's
    angles and velocities at their ends), in whole millidegrees: a long program for the relay."""
    total = sum(program.durations_ms)
    edges = np.round(np.linspace(0, total, segments + 1)).astype(int)
    coefficients, end = [], None
    for a, b in zip(edges[:-1], edges[1:]):
        T = (b - a) / 1000.0
        (q0, v0), (q1, v1) = program.at(a), program.at(b)
        c = ob.normalised(ml.cubic_coefficients(q0, q1, v0, v1, T), T)
        target = np.rint(q1 * 1000.0)
        if end is not None:
            c[:, 0] = end
        c[:, 3] += target - c.sum(axis=1)  # each segment ends exactly where the next starts
        coefficients.append(c)
        end = target
    durations = tuple(int(x) for x in np.diff(edges))
    return ob.BoardProgram(program.models, durations, np.array(coefficients), program.mono_ms)


def track_on_a_mega(program, start, attempts: int = 3):
    """(a SimulatedMega, the Recording) of ``program`` tracked on a fresh Mega standing at ``start``;
    run again (at most twice, and said) when this busy machine stalled the host past the watchdog."""
    for attempt in range(attempts):
        mega = SimulatedMega(start=start)
        try:
            return mega, mega.backend(telemetry_ms=10).track(program, start=start)
        except ml.relay.RelayError as err:
            stalled = err.code is proto.Code.FAULT_TIMEOUT and mega.host_fell_silent()
            mega.close()
            if attempt == attempts - 1 or not stalled:
                raise
            print("\nthe host stalled past the relay's watchdog on this busy machine (FAULT TIMEOUT): run again")
    raise AssertionError("unreachable")  # pragma: no cover


def test_a_program_of_200_segments_plays_on_board(firmware):
    """A demonstration loop of the RRR SCARA as 200 segments: the relay holds 40, so the host
    sends the first 40, RUN, and the rest as the tracker frees the segments it has passed. The
    move ends DONE within the on-board figures of bench_onboard.py, as the same plan in its own
    few segments does, and the mirror agrees; the stack keeps its distance from the static data."""
    robot = ml.robot("rrr-scara")
    poses = [(209, 0, 0), (150, -100, 0), (180, 60, 0)]
    trajectory = ml.continuous_ptp([robot.ik(p) for p in poses])
    models = (ob.MotorModel.nominal(),) * 3
    loop = OnBoardLoop(calibrate=False)
    few = loop.program(trajectory, models)
    many = recut(few, 200)
    assert len(many.durations_ms) == 200 > proto.TRACK_SEGMENTS
    results = {}
    for name, program in (("200 segments", many), (f"{len(few.durations_ms)} segments", few)):
        mega, recording = track_on_a_mega(program, trajectory.waypoints[0])
        with mega:
            truth = mega.true_recording(recording)
            lines = [text for _, text in mega.bus.host_lines()]
            run = next(i for i, text in enumerate(lines) if text.startswith("OK RUN"))
            refilled = sum(text.startswith("OK SEG") for text in lines[run:])
            free, used = mega.stack()
        results[name] = truth.metrics()["final_tcp_error_mm"]
        print(f"\n{name} ({program.duration:.2f} s): DONE, final TCP error {results[name]:.3f} mm, "
              f"{refilled} segments sent while tracking, stack {used} bytes at its deepest ({free} never reached)")
        if program is many:
            assert refilled == 200 - proto.TRACK_SEGMENTS
        assert free > 1024, "the stack kept a kilobyte from the static data"
    sim = ml.SimBackend(robot)
    sim.reset(many.at(0.0)[0])
    HostTracker(many, sim).run()
    mirror = sim.recording(goal=many.goal).metrics()["final_tcp_error_mm"]
    limit = 2 * bench_onboard.HOST_FIGURES["PTP final TCP error, worst (mm)"]
    assert results["200 segments"] <= limit, results
    assert abs(results["200 segments"] - mirror) <= bench_onboard.AGREEMENT_MM, (results, mirror)
