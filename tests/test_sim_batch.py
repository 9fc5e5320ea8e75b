"""The batch simulator gives what N single simulator runs give, and refuses what it cannot play.

The dynamics exist twice, for speed: SimBackend's loop over one robot's joints and the numpy
ServoStepper the batch steps; a test here holds them equal to the last bit. Through the batch,
durations, final errors and stops agree to 1e-9 (in practice exactly); the jerk agrees to a
relative 1e-9: the batch differentiates with the step dt itself, a single Recording with the
median of its time steps, which differs from dt in the last bits (1e-13 in the jerk).
"""

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest

import morolab as ml
from morolab.recording import MotionStats, count_stops, moving_state
from morolab.sim import ServoArray, batch_run
from morolab.sim.stepper import ServoStepper

RRR = ml.robot("rrr-scara")
RTOL = 1e-9


def quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        return fn(*args, **kwargs)


def workspace_moves(n, *, profile, seed):
    """n PTP schedules between random joint vectors across the workspace (some from home)."""
    q = RRR.sample_joints(3 * n, seed=seed)
    out = []
    for i in range(0, len(q) - 1, 2):
        start = RRR.zero if i % 4 == 0 else q[i]
        try:
            out.append(ml.schedule(quiet(ml.ptp, start, q[i + 1], profile=profile), 10))
        except ml.MorolabError:  # a move the planner refuses is not the simulator's business
            continue
        if len(out) == n:
            break
    return out


def assert_same(batch_metrics, i, single):
    """Move i of a batch against one Recording's metrics()."""
    got = batch_metrics[i]
    assert set(got) == set(single) - {"max_line_deviation_mm"}, (set(got), set(single))
    for key, expected in single.items():
        if key in got:
            np.testing.assert_allclose(got[key], expected, rtol=RTOL, atol=1e-9, err_msg=f"move {i}: {key}")


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_batch_equals_single_runs_across_the_workspace(profile):
    moves = workspace_moves(12, profile=profile, seed=7)
    seeds = np.arange(len(moves)) % 4  # a few motor sets
    result = ml.simulate_many(moves, seeds=seeds)
    assert len(result) == len(moves) == 12
    for i, (sched, seed) in enumerate(zip(moves, seeds)):
        assert_same(result, i, ml.SimBackend(RRR, seed=int(seed)).run(sched).metrics())
    np.testing.assert_array_equal(result.seeds, seeds)


def test_one_schedule_on_many_motor_seeds_is_each_seed_alone():
    """The spread of one move over motor sets: simulate_many(schedule, seeds=range(N))."""
    sched = ml.schedule(ml.ptp(RRR.zero, (53, 18, 30)), 10)
    result = ml.simulate_many(sched, seeds=range(6))
    for seed in range(6):
        assert_same(result, seed, ml.SimBackend(RRR, seed=seed).run(sched).metrics())
    assert np.ptp(result.final_tcp_error_mm) > 0  # the motors really differ


@pytest.mark.parametrize("settle, final_stop", [(0.0, True), (0.013, True), (0.3, False)])
def test_moves_of_different_lengths_settle_and_no_final_stop(settle, final_stop):
    """Schedules of very different lengths and durations share one batch (padded with the
    final stop); short settles cut moves while they still move; without the final stop the
    last command keeps running."""
    line = ml.schedule(quiet(ml.linear, [161.37, -113.63, 0.0], [161.37, 10.13, 0.0], robot=RRR, resolution=5), 10)
    moves = [
        ml.schedule(ml.ptp(RRR.zero, (53, 18, 30)), 10),
        ml.schedule(quiet(ml.ptp, RRR.zero, (2, 1, -3)), 3),
        line,
        ml.schedule(ml.ptp(RRR.zero, (-70, 25, 40), profile="quintic"), 20),
        ml.schedule(ml.continuous_ptp([RRR.zero, (30, 10, 20), (60, -10, 40)]), 10),
    ]
    result = ml.simulate_many(moves, seeds=[0, 1, 2, 3, 4], settle=settle, final_stop=final_stop)
    for i, sched in enumerate(moves):
        assert_same(result, i, ml.SimBackend(RRR, seed=i).run(sched, settle=settle, final_stop=final_stop).metrics())


def test_a_finer_step_is_the_single_simulator_at_that_step():
    moves = workspace_moves(3, profile="quintic", seed=11)
    result = ml.simulate_many(moves, seeds=[3, 4, 5], dt=0.0005, settle=0.25)
    for i, sched in enumerate(moves):
        assert_same(result, i, ml.SimBackend(RRR, seed=3 + i, dt=0.0005).run(sched, settle=0.25).metrics())


def test_stop_and_go_is_counted_as_the_single_run_counts_it():
    """Commands that stop a joint in the middle of a move (PWM 0 for a few slots) and start it
    again: stop-and-go, counted alike."""
    sched = ml.schedule(ml.ptp(RRR.zero, (-70, 25, 40)), 10)
    pwm = sched.pwm.copy()
    pwm[3:5, 0] = 0
    pwm[6, 2] = 0
    halting = replace(sched, pwm=pwm)
    single = ml.SimBackend(RRR).run(halting).metrics()
    assert single["stops"] >= 2
    assert_same(ml.simulate_many([halting, sched]), 0, single)


def test_a_move_that_never_moves_judges_its_whole_run():
    """PWM inside the dead band: nothing moves, and the jerk is taken over the whole run."""
    sched = ml.schedule(ml.ptp(RRR.zero, (53, 18, 30)), 10)
    dead = replace(sched, pwm=np.where(sched.pwm != 0, 5, 0))
    single = ml.SimBackend(RRR).run(dead).metrics()
    assert single["peak_jerk"] == 0 and single["max_final_joint_error_deg"] == 53  # it stayed home
    result = ml.simulate_many([dead, sched])
    assert_same(result, 0, single)


def test_a_schedule_without_start_or_goal_starts_at_zero_and_has_no_final_error():
    sched = ml.schedule(ml.ptp(RRR.zero, (53, 18, 30)), 10)
    bare = replace(sched, start=None, goal=None)
    result = ml.simulate_many([bare, sched])
    assert np.isnan(result.final_joint_error_deg[0]).all() and np.isnan(result.final_tcp_error_mm[0])
    single = ml.SimBackend(RRR).run(bare).metrics()
    assert "final_tcp_error_mm" not in single and result[0]["peak_jerk"] == pytest.approx(single["peak_jerk"], rel=RTOL)
    assert result[1]["final_tcp_error_mm"] == pytest.approx(ml.SimBackend(RRR).run(sched).metrics()["final_tcp_error_mm"], rel=RTOL)


def test_chunks_and_blocks_do_not_change_the_results(monkeypatch):
    moves = workspace_moves(9, profile="cubic", seed=3)
    whole = ml.simulate_many(moves, seeds=range(9), settle=0.2)
    monkeypatch.setattr(batch_run, "RUNS_PER_CHUNK", 4)
    monkeypatch.setattr(batch_run, "BLOCK", 9)
    pieces = ml.simulate_many(moves, seeds=range(9), settle=0.2)
    for name in ml.BatchMetrics.NAMES:
        np.testing.assert_allclose(getattr(pieces, name), getattr(whole, name), rtol=1e-12, atol=1e-12, err_msg=name)


def test_given_servo_sets_and_bare_servos():
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10)
    fast = ml.servo_set(3, seed=5, a_max=6000.0)
    result = ml.simulate_many(sched, servo_sets=[fast, ml.servo_set(3, seed=6)])
    assert result.seeds is None
    assert_same(result, 0, ml.SimBackend(RRR, servos=fast).run(sched).metrics())
    bare = ml.simulate_many(sched, robot=None, seeds=2)
    assert bare.final_tcp_error_mm is None and bare.peak_jerk is None
    assert_same(bare, 0, ml.SimBackend(None, joints=3, seed=2).run(sched).metrics())


def test_streamed_motion_stats_match_the_whole_recording_and_the_events():
    """The metric math the batch streams block by block is the one Recording.metrics uses: fed
    in any blocks it gives the same numbers, and its stops are count_stops of the events."""
    start, goal = np.array([161.37, -113.63, 0.0]), np.array([161.37, 10.13, 0.0])
    rec = ml.linear_stepping(ml.SimBackend(RRR), start, goal, resolution=5)  # many stops
    whole = MotionStats([len(rec.t) - 1], 0.001, 3)
    whole.feed(rec.v[:, None], rec.tcp[:, None, :2])
    assert int(whole.stops[0]) == count_stops(rec.events) > 10
    for block in (1, 5, 64, 1000):
        parts = MotionStats([len(rec.t) - 1], 0.001, 3)
        for s in range(0, len(rec.t), block):
            parts.feed(rec.v[s: s + block, None], rec.tcp[s: s + block, None, :2])
        np.testing.assert_allclose(parts.jerk(), whole.jerk(), rtol=1e-12)
        assert parts.stops[0] == whole.stops[0]
    state = moving_state(rec.v)
    starts = state & ~np.vstack([np.zeros((1, 3), dtype=bool), state[:-1]])
    assert [e.kind for e in rec.events].count("start") == starts.sum()


def random_program(seed, joints=3, length=40):
    """Primitive commands a backend gets: PWM (stops, the dead band, reversals, full speed),
    group A moves (which arrive, brake and hold), and waits."""
    rng = np.random.default_rng(seed)
    program = []
    for _ in range(length):
        j = int(rng.integers(joints))
        kind = rng.choice(["pwm", "pwm", "zero", "move", "wait"])
        if kind == "pwm":
            program.append(("pwm", j, int(rng.choice([-255, -40, -9, -7, 5, 8, 12, 60, 140]))))
        elif kind == "zero":
            program.append(("pwm", j, 0))
        elif kind == "move":
            program.append(("move", j, float(rng.uniform(-90, 90)), float(rng.choice([5, 25, 50, 80]))))
        program.append(("wait", int(rng.integers(1, 200))))
    return program


@pytest.mark.parametrize("seed", range(6))
def test_the_stepper_is_the_single_simulator_to_the_last_bit(seed):
    """ServoStepper (numpy, many robots) and SimBackend (a loop over one robot's joints) are
    the dynamics written twice, for speed: the same program gives the same floats, bit for bit."""
    sim = ml.SimBackend(None, joints=3, seed=seed)
    stepper = ServoStepper(ServoArray([sim.servos]), sim.dt)
    start = np.array([10.0, -20.0, 35.5])
    sim.reset(start)
    stepper.reset(start[None])
    q, v, still = [stepper.pos[0].copy()], [stepper.vel[0].copy()], []
    for op, *args in random_program(seed):
        if op == "pwm":
            sim.send_joint(*args)
            stepper.send_one((0, args[0]), args[1])
        elif op == "move":
            sim.move_joint(*args)
            stepper.move((0, args[0]), args[1], args[2] * 6.0)
        else:
            sim.wait(args[0] * sim.dt)
            for _ in range(args[0]):
                stepper.step()
                q.append(stepper.pos[0].copy())
                v.append(stepper.vel[0].copy())
            still.append((sim.is_still(), bool(stepper.is_still()[0])))
    rec = sim.recording()
    np.testing.assert_array_equal(np.array(q), rec.q)
    np.testing.assert_array_equal(np.array(v), rec.v)
    assert all(a == b for a, b in still)
    assert {e.kind for e in rec.events} >= {"start", "stop"} and any(a for a, _ in still)


def test_servo_array_holds_every_parameter_per_set():
    sets = [ml.servo_set(3, seed=s) for s in range(3)]
    bank = ServoArray(sets)
    assert bank.shape == (3, 3) and repr(bank) == "ServoArray(3 sets x 3 joints)"
    assert bank.gain[2, 1] == sets[2][1].gain
    pwm = np.array([[8, 20, -30]] * 3)
    np.testing.assert_allclose(bank.steady_speed(pwm), [[s.steady_speed(p) for s, p in zip(row, pwm[0])] for row in sets])


def test_result_is_readable_and_plain_data():
    result = ml.simulate_many(ml.schedule(ml.ptp(RRR.zero, (53, 18, 30)), 10), seeds=range(3))
    text = repr(result)
    assert text.startswith("BatchMetrics(3 moves on the rrr-scara: final TCP error median") and "stop-and-go" in text
    data = json.loads(json.dumps(result.to_dict()))
    assert data["seeds"] == [0, 1, 2] and len(data["final_joint_error_deg"]) == 3 and data["robot"] == "rrr-scara"
    assert result[-1] == result[2] and isinstance(result[0]["stops"], int)
    fig = result.plot("final_tcp_error_mm")
    assert fig.axes[0].get_xlabel() == "final tcp error mm [mm]" and len(fig.axes[0].patches) > 0
    fig = result.plot("final_joint_error_deg", bins=5)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["joint 1", "joint 2", "joint 3"]
    with pytest.raises(ml.InvalidInputError, match="metric must be one of"):
        result.plot("accuracy")
    with pytest.raises(ml.InvalidInputError, match="simulated without a robot"):
        ml.simulate_many(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10), robot=None).plot()


def test_bad_input_is_refused_with_what_to_do():
    sched = ml.schedule(ml.ptp(RRR.zero, (53, 18, 30)), 10)
    cases = [
        (dict(schedules=ml.ptp(RRR.zero, (53, 18, 30))), "make it a Schedule with ml.schedule"),
        (dict(schedules=[sched, ml.ptp(RRR.zero, (53, 18, 30))]), r"schedules\[1\] must be a Schedule"),
        (dict(schedules=[]), "got no schedules"),
        (dict(schedules="move.json"), "give one or a list of them"),
        (dict(schedules=[sched, ml.schedule(ml.ptp([0, 0], [30, 20]), 4)]), r"schedules\[1\] drives 2 joints"),
        (dict(schedules=ml.schedule(ml.ptp([0, 0], [30, 20]), 4)), "the rrr-scara has 3"),
        (dict(schedules=[sched] * 3, seeds=[1, 2]), "2 motor sets for 3 schedules"),
        (dict(schedules=sched, seeds=[1, -2]), "whole numbers >= 0"),
        (dict(schedules=sched, seeds=[0.5]), "whole numbers >= 0"),
        (dict(schedules=sched, seeds=3, servo_sets=[ml.servo_set(3)]), "not both"),
        (dict(schedules=sched, servo_sets=[ml.servo_set(2)]), "servo set 0 must be 3 ServoDynamics"),
        (dict(schedules=sched, servo_sets=[ml.servo_set(3), 5]), "servo set 1 must be 3 ServoDynamics"),
        (dict(schedules=sched, servo_sets=ml.ServoDynamics()), "servo_sets must be a set of ServoDynamics"),
        (dict(schedules=sched, seeds=np.arange(2), servo_sets=[ml.servo_set(3)] * 2), "not both"),
        (dict(schedules=ml.schedule(ml.ptp([188.92, -3.77, 0], [137.38, 67.23, 0], robot="rrr-scara"), 10), robot="palletiser"),
         "planned for the rrr-scara: simulate it with robot='rrr-scara'"),
        (dict(schedules=sched, settle=-1), "settle must be 0 s or more"),
        (dict(schedules=sched, dt=0.01), "too coarse"),
        (dict(schedules=sched, final_stop="no"), "final_stop must be True or False"),
        (dict(schedules=sched, robot="r2d2"), "r2d2"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ml.InvalidInputError, match=message):
            ml.simulate_many(**kwargs)
    with pytest.raises(ml.InvalidInputError, match="from 0 to 0"):
        ml.simulate_many(sched)[1]
