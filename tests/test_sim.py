"""The simulated morobot reproduces what the paper saw on the real one (RRR SCARA, paper's
calibration). Each test names the figure or table it stands for."""

import json
import os
import subprocess
import sys
import warnings
from dataclasses import replace

import numpy as np
import pytest

import morolab as ml
from morolab.sim import ServoDynamics, SimBackend, servo_set

RRR = ml.robot("rrr-scara")
HOME = RRR.zero
#: PTP goals from home (joint angles, °), shaped like the paper's Fig. 12 move: the shortest joint
#: sets the time, the longest moves about three times as far.
TABLE2_GOALS = [
    (53, 18, 30), (60, 20, -45), (-70, 25, 40), (45, -15, -60), (-50, -20, 75),
    (80, 30, -20), (-65, 22, -50), (40, -14, 50), (-55, -18, -35),
]
#: The Fig. 10 / Fig. 13 line: 123.76 mm long, 5 mm resolution, 24 points.
LINE_START = np.array([161.37, -113.63, 0.0])
LINE_GOAL = LINE_START + np.array([0.0, 123.76, 0.0])


def quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        return fn(*args, **kwargs)


def final_tcp_errors(profile, seed):
    errors = []
    for goal in TABLE2_GOALS:
        rec = SimBackend(RRR, seed=seed).run(ml.schedule(ml.ptp(HOME, goal, profile=profile), 10))
        errors.append(rec.metrics()["final_tcp_error_mm"])
    return np.array(errors)


def test_table2_cubic_is_more_accurate_than_quintic():
    """Table 2: over the documented PTP moves from home, the median final TCP error with cubic
    profiles is below the quintic one (quintic peaks higher and overshoots more)."""
    cubic, quintic = final_tcp_errors("cubic", 0), final_tcp_errors("quintic", 0)
    assert np.median(cubic) < np.median(quintic), (cubic.round(2), quintic.round(2))
    assert cubic.mean() < quintic.mean()


def test_table2_ordering_holds_for_most_motor_sets():
    """The ordering is not an accident of one seed: it holds for most sets of simulated motors."""
    wins = sum(np.median(final_tcp_errors("cubic", s)) < np.median(final_tcp_errors("quintic", s)) for s in range(10))
    assert wins >= 8


def test_fig2_group_a_is_far_jerkier_than_a_cubic_ptp():
    """Fig. 2 against Fig. 11: the same move as group-A commands has a TCP peak jerk at least
    5 times the cubic PTP's."""
    for goal in [(53, 18, 30), (60, 20, -45)]:
        cubic = SimBackend(RRR).run(ml.schedule(ml.ptp(HOME, goal), 10)).metrics()
        group_a = SimBackend(RRR).run_group_a(HOME, goal).metrics()
        assert group_a["peak_jerk"] >= 5 * cubic["peak_jerk"], (goal, group_a["peak_jerk"], cubic["peak_jerk"])
        assert group_a["final_tcp_error_mm"] < 2  # group A does reach its target: it stops there


def synchronised_line(seed=0):
    move = quiet(ml.linear, LINE_START, LINE_GOAL, robot=RRR, resolution=5)
    rec = SimBackend(RRR, seed=seed).run(ml.schedule(move, 10))
    return move, replace(rec, line=np.array([LINE_START, LINE_GOAL]))


def test_fig10_synchronised_line_flies_off():
    """Fig. 10: synchronised 5-mm segments of the 123.76 mm line deviate by more than 10 mm."""
    move, rec = synchronised_line()
    assert move.path.n == 24
    assert rec.metrics()["max_line_deviation_mm"] > 10


def test_fig13_min_velocity_stepping_stays_near_the_line_but_stops_and_goes():
    """Fig. 13: min-velocity stepping stays within a few mm of the line, stopping and restarting
    joints many times, and ends close to the goal (the paper: median 0.85 mm)."""
    rec = ml.linear_stepping(SimBackend(RRR), LINE_START, LINE_GOAL, resolution=5)
    m = rec.metrics()
    assert m["max_line_deviation_mm"] < 7
    assert m["stops"] > 10
    assert m["final_tcp_error_mm"] < 3
    assert m["max_line_deviation_mm"] < synchronised_line()[1].metrics()["max_line_deviation_mm"]


@pytest.mark.parametrize("goal", [(53, 18, 30), (-40, 60, 20), (20, -30, 90)])
@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_a_plan_that_respects_v_min_never_stalls(goal, profile):
    """Every moving joint keeps turning from start to finish: no stop-and-go."""
    sched = ml.schedule(ml.ptp(HOME, goal, profile=profile), 10)
    rec = SimBackend(RRR).run(sched)
    assert rec.metrics()["stops"] == 0
    during = (rec.t > 0.05) & (rec.t < sched.duration - 0.01)
    assert (np.abs(rec.v[during]) > 15).all()


def test_a_pwm_inside_the_dead_band_does_not_move_the_joint():
    sim = SimBackend(RRR)
    sim.reset(HOME)
    sim.send([7, -7, 5])
    sim.wait(1.0)
    np.testing.assert_array_equal(sim.recording().q[-1], HOME)
    sim.send([8, 0, 0])
    sim.wait(1.0)
    moved = sim.recording().q[-1, 0]
    assert moved == pytest.approx(sim.servos[0].steady_speed(8), rel=0.05)  # about Table 1's 26 °/s


def test_true_motor_curve_meets_table1_at_pwm8_and_the_fit_far_above():
    s = ServoDynamics()
    assert s.steady_speed(8) == pytest.approx(27.59)
    assert s.steady_speed(60) == pytest.approx(ml.PAPER.forward.velocity(60), rel=1e-6)
    assert s.steady_speed(7) == 0.0 and s.steady_speed(-7) == 0.0
    assert s.steady_speed(-30) == pytest.approx(-s.steady_speed(30))
    assert s.steady_speed(255) == s.v_max
    assert [m.v_min for m in servo_set(3, spread=0)] == [26.0, 27.37, 27.59]


def test_recording_is_1khz_with_whole_degree_readout_and_fk_tcp():
    rec = SimBackend(RRR, readout_model=ml.ReadoutModel.ideal()).run(ml.schedule(ml.ptp(HOME, (53, 18, 30)), 10))
    np.testing.assert_allclose(np.diff(rec.t), 0.001, atol=1e-12)
    assert rec.readout.dtype.kind == "i"
    assert np.abs(rec.readout - rec.q).max() <= 0.5 + 360 / 4096
    np.testing.assert_allclose(rec.tcp, RRR.fk(rec.q))
    kinds = {e.kind for e in rec.events}
    assert {"start", "stop"} <= kinds


def test_the_simulation_is_seeded_and_repeatable():
    sched = ml.schedule(ml.ptp(HOME, (53, 18, 30)), 10)
    a = SimBackend(RRR, seed=3).run(sched)
    b = SimBackend(RRR, seed=3).run(sched)
    c = SimBackend(RRR, seed=4).run(sched)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, c.q)


def test_without_a_final_stop_the_last_pwm_keeps_running():
    """The published library never sent PWM 0 after a move: the joints run on at their last
    speed, at least v_min, and the error grows with every second."""
    sched = ml.schedule(ml.ptp(HOME, (53, 18, 30)), 10)
    stopped = SimBackend(RRR).run(sched, settle=1.0).metrics()
    running = SimBackend(RRR).run(sched, settle=1.0, final_stop=False).metrics()
    assert running["max_final_joint_error_deg"] > 20 > stopped["max_final_joint_error_deg"]


def test_backend_refuses_what_it_cannot_play():
    sim = SimBackend(RRR)
    with pytest.raises(ml.InvalidInputError, match="plays a Schedule"):
        sim.run(ml.ptp(HOME, (53, 18, 30)))
    with pytest.raises(ml.InvalidInputError, match="drives 2 joints, this backend has 3"):
        sim.run(ml.schedule(ml.ptp([0, 0], [30, 20]), 4))
    with pytest.raises(ml.InvalidInputError, match="whole numbers in -255..255"):
        sim.send([300, 0, 0])
    with pytest.raises(ml.InvalidInputError, match="ServoDynamics.a_max must be a positive number"):
        ServoDynamics(a_max=-1)
    with pytest.raises(ml.InvalidInputError, match="too coarse"):
        SimBackend(RRR, dt=0.01)
    with pytest.raises(ml.InvalidInputError, match="needs a backend with a robot"):
        ml.linear_stepping(SimBackend(None, joints=3), LINE_START, LINE_GOAL)


def test_every_robot_can_be_simulated():
    for name in ml.ROBOTS:
        robot = ml.robot(name)
        q = robot.sample_joints(2, seed=5)
        try:
            sched = ml.schedule(quiet(ml.ptp, q[0], q[1]), 10)
        except ml.MotorLimitError:
            continue
        rec = SimBackend(robot).run(sched)
        assert rec.tcp.shape == (len(rec.t), len(robot.pose_names))


def test_recording_plot_shows_the_path_and_the_line():
    move, rec = synchronised_line()
    fig = rec.plot()
    path_ax = fig.axes[-1]
    labels = [line.get_label() for line in path_ax.get_lines()]
    assert "TCP (simulated)" in labels and "target line" in labels


# ---- morolab run --------------------------------------------------------------------------
def run(*args, hardware_allowed=False):
    env = {**os.environ}
    if hardware_allowed:
        env.pop("MOROLAB_TEST", None)
    return subprocess.run([sys.executable, "-m", "morolab", "run", *args], capture_output=True, text=True, timeout=120, env=env)


def test_cli_run_reports_metrics():
    proc = run("--robot", "rrr-scara", "--from", "188.92,-3.77,0", "--to", "137.38,67.23,0", "--json")
    assert proc.returncode == 0, proc.stderr
    m = json.loads(proc.stdout)["metrics"]
    for key in ("final_tcp_error_mm", "stops", "peak_jerk"):
        assert key in m


@pytest.mark.parametrize("mode", ["synchronised", "stepping"])
def test_cli_run_linear_modes_and_plot(tmp_path, mode):
    png = tmp_path / "path.png"
    proc = run("--robot", "rrr-scara", "--from", "161.37,-113.63,0", "--to", "161.37,10.13,0", "--move", "linear",
               "--linear-mode", mode, "--json", "--plot", str(png))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert "max_line_deviation_mm" in out["metrics"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if mode == "stepping":
        assert out["metrics"]["stops"] > 10


def test_cli_run_bad_input_is_one_line():
    proc = run("--joints", "--from", "0,0,0", "--to", "53,18,30")
    assert proc.returncode == 2 and "give --robot" in proc.stderr and len(proc.stderr.splitlines()) == 1
    proc = run("--robot", "rrr-scara", "--from", "188.92,-3.77,0", "--to", "137.38,67.23,0", "--backend", "usb")
    assert proc.returncode == 2 and "unknown backend 'usb'" in proc.stderr and "sim:" in proc.stderr
    proc = run("--robot", "rrr-scara", "--from", "188.92,-3.77,0", "--to", "137.38,67.23,0", "--backend", "serial:/dev/nonexistent", hardware_allowed=True)
    assert proc.returncode == 2 and "cannot open /dev/nonexistent" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_servo_set_honours_explicit_values():
    servos = servo_set(3, v_min=30.0, gain=2.0, spread=0.1)
    assert [s.v_min for s in servos] == [30.0] * 3 and [s.gain for s in servos] == [2.0] * 3


def test_stepping_that_runs_out_of_time_says_so():
    rec = ml.linear_stepping(SimBackend(RRR), LINE_START, LINE_GOAL, resolution=5, timeout=0.3)
    assert "timed out" in rec.mode and rec.notes and "timed out after 0.3 s" in rec.notes[0]
