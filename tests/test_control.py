"""Closed-loop tracking (morolab.control) on the simulator: the issue's goals on a few motor seeds
and perturbed servo sets (benchmarks/bench_control.py prints the full table), the floor-aware
line's time law, the belief's estimate and its model (the simulator's own), the loop's per-joint
state, and bad input."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import morolab as ml
from morolab.control import LineTiming, MotorBelief, floor_aware_line
from morolab.control import onboard as ob
from morolab.control.closed_loop import JointLoop
from morolab.sim.servo import NOMINAL

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_control  # noqa: E402

RRR = ml.robot("rrr-scara")
FIG10 = bench_control.LINES[0]
#: A few of the benchmark's moves and lines, on two motor seeds and two perturbed sets.
PTP = [bench_control.PTP_MOVES[i] for i in (0, 1, 5)]
LINES = [bench_control.LINES[i] for i in (0, 3)]


@pytest.fixture(scope="module")
def measured():
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    # on the ideal readout: the controller's own figures (what a noisy, late or wrong readout costs
    # it is measured per readout set by bench_control --readout every; tests/test_readout.py guards it)
    rows = bench_control.measure(2, 2, ptp_moves=PTP, lines=LINES, readout_model=ml.ReadoutModel.ideal())
    return rows


def _select(rows, kind, controller, key):
    return np.array([r[key] for r in rows if r["kind"] == kind and r["controller"] == controller])


def test_ptp_goals(measured):
    """Median final TCP error <= 0.3 mm (group A's 0.34), worst <= 1 mm, and peak jerk at most
    1.5x the open-loop plan's, over seeds and perturbed motors."""
    err = _select(measured, "ptp", "closed loop", "final_tcp_error_mm")
    assert len(err) == 12
    assert np.median(err) <= 0.3, f"median final TCP error {np.median(err):.3f} mm, errors {err.round(3)}"
    assert err.max() <= 1.0, f"worst final TCP error {err.max():.3f} mm"
    for what, value, limit, met in bench_control.goals(measured):
        if what.startswith("PTP"):
            assert met, f"{what}: {value:.3f}, goal {limit}"
    group_a = _select(measured, "ptp", "group A", "peak_jerk")
    closed = _select(measured, "ptp", "closed loop", "peak_jerk")
    assert (closed < group_a / 10).all(), "the closed loop should be far smoother than group A"


def test_ptp_is_accurate_where_open_loop_is_not(measured):
    open_loop = _select(measured, "ptp", "cubic open loop", "final_tcp_error_mm")
    closed = _select(measured, "ptp", "closed loop", "final_tcp_error_mm")
    assert np.median(open_loop) > 5 * np.median(closed)


def test_line_goals(measured):
    """Max line deviation <= 1 mm, median final error <= 0.3 mm, RMS jerk at most half of
    stepping's (median; none above 0.75x), no slower than stepping (median)."""
    results = {what: (value, limit, met) for what, value, limit, met in bench_control.goals(measured)}
    for what, (value, limit, met) in results.items():
        if what.startswith("line"):
            assert met, f"{what}: {value:.3f}, goal {limit}"
    stops = _select(measured, "line", "closed loop", "stops")
    stepping_stops = _select(measured, "line", "stepping", "stops")
    assert np.median(stops) < np.median(stepping_stops) / 2


def test_perturbed_sets_stay_within_a_quarter_of_the_defaults():
    nominal = ml.ServoDynamics()
    seen_dead_bands = set()
    for index in range(20):
        for s, base in zip(bench_control.perturbed_servos(index), ml.servo_set(3, seed=index)):
            seen_dead_bands.add(s.pwm_min)
            for name in bench_control.PERTURBED:
                ratio = getattr(s, name) / getattr(base, name)
                low, high = (0.74, 1.26) if name != "pwm_min" else (6 / 8, 10 / 8)
                assert low <= ratio <= high, f"{name} drawn x{ratio:.3f}"
    assert seen_dead_bands - {nominal.pwm_min}, "the ensemble should move the dead band too"


def test_floor_aware_line_keeps_a_joint_at_its_floor_and_stays_on_the_line():
    floor = np.array([26.0, 27.4, 27.6])
    t, s, q, v = floor_aware_line(RRR, *FIG10, floor, top=np.full(3, 240.0))
    tcp = RRR.fk(q)[:, :2]
    a, b = np.array(FIG10[0][:2]), np.array(FIG10[1][:2])
    d = (b - a) / np.linalg.norm(b - a)
    off = np.abs((tcp - a) @ np.array([-d[1], d[0]]))
    assert off.max() < 0.05, f"the reference leaves the line by {off.max():.3f} mm"
    assert np.all(np.diff(s) >= -1e-9) and s[-1] == pytest.approx(123.76, abs=0.01)
    assert np.abs(v).max() <= 240.0 + 1e-6
    middle = slice(len(t) // 5, 4 * len(t) // 5)
    share = (np.abs(v[middle]) / floor).max(axis=1)
    assert np.mean(share >= 0.95) > 0.9, "in the middle of the line some joint should run at its floor"
    stepping = ml.linear_stepping(ml.SimBackend(RRR), *FIG10).duration
    assert t[-1] < stepping


def test_belief_sees_finer_than_the_readout():
    sim = ml.SimBackend(RRR, seed=3)
    sim.reset([10.0, -5.0, 20.0])
    # learning the motor from the prior as self-calibration does: its particles, its roughening
    belief = MotorBelief.start(sim.angles(), v_min=27.59, slope=3.5096, intercept=8.974,
                               particles=ml.ClosedLoop().calibration_particles)
    belief.roughen = 0.03
    rng = np.random.default_rng(0)
    estimates, readouts, samples = [], [], []
    for k in range(300):
        if k % 20 == 0:
            pwm = rng.integers(8, 20, 3) * rng.choice([-1, 1], 3)
        if k % 2 == 0:
            belief.update(sim.angles())
        sim.send(pwm)
        belief.step(pwm, 0.005)
        sim.wait(0.005)
        if k > 100:
            estimates.append(belief.angle())
            readouts.append(sim.angles())
            samples.append(int(round(sim.now() / sim.dt)))
    truth = sim.recording().q[samples]  # the true angles, for scoring only
    rms = np.sqrt(np.mean((np.array(estimates) - truth) ** 2))
    readout_rms = np.sqrt(np.mean((np.array(readouts) - truth) ** 2))
    assert rms < readout_rms / 2, f"belief {rms:.3f}° against the readout's {readout_rms:.3f}°"


def test_a_belief_put_at_rest_keeps_what_it_learnt_and_spreads_over_the_cells():
    """Between two parts of a calibration played through the relay the belief follows nothing:
    rest_at puts every particle at rest within the readout's cells and keeps its motor and its
    weight (the parameters' means and spreads are unchanged)."""
    sim = ml.SimBackend(RRR, seed=3)
    sim.reset([0.0, 0.0, 0.0])
    belief = MotorBelief.start(sim.angles(), v_min=27.59, slope=3.5096, intercept=8.974, particles=300)
    for _ in range(20):
        belief.step([12, -12, 12], 0.005)
    before = {k: belief.parameter(k) for k in ("v_min", "gain_forward")}
    weights = belief.cloud.w.copy()
    assert np.abs(belief.cloud.v).max() > 1.0  # the particles move
    belief.rest_at([7, -3, 120])
    c = belief.cloud
    assert (c.v == 0).all() and (c.d == 0).all()
    for j, n in enumerate([7, -3, 120]):
        reach = 0.5 + 5 * belief.readout_model.sd  # the cell, widened by the readout's noise
        assert n - reach <= c.x[j].min() and c.x[j].max() <= n + reach and np.ptp(c.x[j]) > 0.5
    np.testing.assert_array_equal(c.w, weights)
    for k, value in before.items():
        np.testing.assert_allclose(belief.parameter(k), value)


@pytest.mark.parametrize("servo_set", ["seed 2", "perturbed 3", "perturbed 7"])
def test_the_belief_steps_the_simulators_own_dynamics(servo_set):
    """Same motors, same PWM sequence, same path: a belief certain of the simulator's servos
    predicts the simulator's angles and speeds to the last bit, through drive, reversals,
    coasting on a dead-band PWM and PWM 0's braking, in steps from 1 to 50 ms."""
    kind, index = servo_set.split()
    servos = ml.servo_set(3, seed=int(index)) if kind == "seed" else bench_control.perturbed_servos(int(index))
    q0 = np.array([10.3, -20.7, 5.5])
    sim = ml.SimBackend(None, joints=3, servos=servos)
    sim.reset(q0)
    belief = MotorBelief.certain(servos, q0, particles=1)
    rng = np.random.default_rng(int(index))
    predicted, samples = [], []
    for _ in range(80):
        pwm = rng.choice([0, 2, 7, 8, 9, 12, 30, 80, 200], 3) * rng.choice([-1, 1], 3)
        seconds = float(rng.choice([0.001, 0.005, 0.02, 0.05]))
        sim.send(pwm)
        sim.wait(seconds)
        belief.step(pwm, seconds)
        predicted.append(np.concatenate([belief.angle(), belief.speed()]))
        samples.append(int(round(sim.now() / sim.dt)))
    rec = sim.recording()
    truth = np.hstack([rec.q[samples], rec.v[samples]])
    assert np.ptp(rec.q, axis=0).min() > 10, "the sequence should move every joint"
    np.testing.assert_array_equal(np.array(predicted), truth, err_msg="the belief's model and the simulator's differ")


def test_the_beliefs_prior_and_the_mirrors_constants_are_the_simulators():
    """One nominal servo: the belief's prior is centred on the simulator's nominal ServoDynamics,
    and the on-board mirror's model constants are read from it (and match the firmware's C)."""
    for name in ("tau_driver", "tau_rotor", "tau_coast", "coast_decel", "pwm_min"):
        assert ml.control.PRIOR[name][0] == getattr(NOMINAL, name), name
    assert ml.control.PRIOR["gain_forward"][0] == NOMINAL.gain
    assert (ob.A_MAX, ob.STOP_DECEL, ob.KNEE) == (NOMINAL.a_max, NOMINAL.stop_decel, NOMINAL.knee_pwm)
    core = (Path(__file__).resolve().parents[1] / "arduino" / "morolab_relay" / "track_core.cpp").read_text()
    assert f"kAStep = {int(NOMINAL.a_max)};" in core and f"kStopStep = {int(NOMINAL.stop_decel)};" in core
    assert f"kVMax = {NOMINAL.v_max:g};" in core


def test_the_beliefs_speed_ladder_is_the_simulators_speed_curve():
    """MotorBelief.ladder is steady_speed of the believed motor: certain of a servo, the ladder
    is that servo's true curve, both ways."""
    servos = bench_control.perturbed_servos(5)
    belief = MotorBelief.certain(servos, [0, 0, 0], particles=3)
    levels = np.arange(256)
    for sign in (1, -1):
        _, speeds = belief.ladder(np.full(3, sign))
        for j, s in enumerate(servos):
            np.testing.assert_allclose(speeds[j], np.abs(s.steady_speed(sign * levels)), rtol=1e-12, atol=1e-12)


def test_a_joints_loop_state_makes_a_speed_between_two_levels_and_a_pulse():
    """JointLoop: the sigma-delta between neighbouring levels averages to the wanted speed, and a
    top-up pulse of n half periods is n floor PWMs, then coasting, then settling."""
    ladder = np.abs(ml.ServoDynamics().steady_speed(np.arange(256)))
    joint = JointLoop("track")
    wanted = 0.5 * (ladder[20] + ladder[21])
    levels = [joint.level(wanted, 1.0, ladder, 8, 2) for _ in range(400)]
    assert set(levels) == {20, 21}
    assert np.mean(ladder[levels]) == pytest.approx(wanted, rel=1e-3)
    below = [joint.level(0.25 * ladder[8], -1.0, ladder, 8, 2) for _ in range(400)]
    assert set(below) == {-2, -8} and below.count(-8) == pytest.approx(100, abs=2)
    joint = JointLoop("pulse", pulse_left=3)
    assert joint.pulse(-9, 2) == [-9, -9] and joint.state == "pulse"
    assert joint.pulse(-9, 2) == [-9, 2] and joint.state == "settle"


class _PrimitivesOnly:
    """Forwards only the Backend's public primitives, to prove the controller needs no more."""

    def __init__(self, backend):
        self._b = backend
        self.robot, self.joints = backend.robot, backend.joints
        for name in ("reset", "send", "move_to", "wait", "angles", "now", "recording"):
            setattr(self, name, getattr(backend, name))


def test_controller_uses_only_the_backend_primitives():
    backend = _PrimitivesOnly(ml.SimBackend(RRR, seed=4))
    ctl = ml.ClosedLoop(calibrate=False)
    rec = ctl.run(backend, ml.ptp(*PTP[0], robot=RRR))
    assert rec.mode == "closed loop" and rec.metrics()["final_tcp_error_mm"] < 1.5
    assert "Trace(" in repr(ctl.trace) and "top-ups" in repr(ctl.trace)
    plot = ctl.plot()
    assert isinstance(plot, ml.viz.Plot) and len(plot.axes) == 6
    assert rec.trace is ctl.trace


def test_repr_and_calibration_plot():
    ctl = ml.ClosedLoop()
    assert repr(ctl).startswith("ClosedLoop(readout every 10 ms, kp 8 1/s") and "self-calibrating" in repr(ctl)
    sim = ml.SimBackend(RRR, seed=5)
    assert ctl.calibration(sim) is None
    rec = ctl.linear(sim, *FIG10)
    belief = ctl.calibration(sim)
    assert "MotorBelief(3 joints x 1500 particles" in repr(belief)
    assert list(belief.pwm_min()) == [s.pwm_min for s in sim.servos]
    assert isinstance(belief.plot(), ml.viz.Plot) and len(belief.plot().axes) == 8
    assert rec.mode == "closed loop, floor-aware line" and rec.line is not None


@pytest.mark.parametrize(
    "options, message",
    [
        ({"kp": -1}, "ClosedLoop.kp must be a positive number"),
        ({"period": 0.5}, "period = 0.5 s"),
        ({"coast_pwm": 7}, "must lie well inside the dead band"),
        ({"max_topups": 2.5}, "must be a whole number"),
        ({"servo": "paper"}, "servo must be a morolab Servo"),
        ({"lead": float("nan")}, "ClosedLoop.lead must be a positive number, got nan"),
        ({"seed": -1}, "ClosedLoop.seed must be a whole number"),
        ({"line_speed": 0}, "ClosedLoop.line_speed must be a positive number"),
    ],
)
def test_bad_options_are_refused(options, message):
    with pytest.raises(ml.InvalidInputError, match=message):
        ml.ClosedLoop(**options)


def test_bad_moves_are_refused():
    ctl = ml.ClosedLoop(calibrate=False)
    sim = ml.SimBackend(RRR)
    move = ml.ptp([0, 0, 0], [20, 10, 5])
    with pytest.raises(ml.InvalidInputError, match="plays a Trajectory"):
        ctl.run(sim, ml.schedule(move, 10))
    with pytest.raises(ml.InvalidInputError, match="the plan drives 2 joints, the backend has 3"):
        ctl.run(sim, ml.ptp([0, 0], [20, 10]))
    with pytest.raises(ml.InvalidInputError, match="needs a Backend"):
        ctl.run(object(), move)
    with pytest.raises(ml.InvalidInputError, match="needs a backend with a robot"):
        ctl.linear(ml.SimBackend(None, joints=3), *FIG10)
    with pytest.raises(ml.InvalidInputError, match="needs at least 1 mm"):
        floor_aware_line(RRR, [150, 0, 0], [150, 0.5, 0], [27.6] * 3)
    with pytest.raises(ml.InvalidInputError, match="a rrr-scara pose has 3 coordinates"):
        floor_aware_line(RRR, [150, 0], [150, 50], [27.6] * 3)
    with pytest.raises(ml.InvalidInputError, match="LineTiming.speed_max must be a positive"):
        LineTiming(speed_max=-5)
    with pytest.raises(ml.InvalidInputError, match="timing must be a LineTiming"):
        floor_aware_line(RRR, *FIG10, [27.6] * 3, timing={"speed_max": 60})
    with pytest.raises(ml.UnreachableError):
        ctl.linear(sim, [150, 0, 0], [300, 0, 0])
    with pytest.raises(ml.InvalidInputError, match="nothing to plot yet"):
        ml.ClosedLoop().plot()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "morolab", "run", *args], capture_output=True, text=True, timeout=180)


def test_cli_run_control_closed_and_open():
    common = ["--robot", "rrr-scara", "--from", "209,0,0", "--to", "150,-100,0", "--json"]
    closed = _cli(*common)  # closed is the simulator's default
    assert closed.returncode == 0, closed.stderr
    out = json.loads(closed.stdout)
    assert out["control"] == "closed" and out["mode"] == "closed loop"
    assert out["metrics"]["final_tcp_error_mm"] < 1.0
    opened = json.loads(_cli(*common, "--control", "open").stdout)
    assert opened["control"] == "open" and opened["mode"] == "schedule"
    assert opened["metrics"]["final_tcp_error_mm"] > out["metrics"]["final_tcp_error_mm"]


def test_cli_run_control_closed_line_and_conflicts():
    line = ["--robot", "rrr-scara", "--from", "161.37,-113.63,0", "--to", "161.37,10.13,0", "--move", "linear"]
    proc = _cli(*line, "--control", "closed", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    # a guard that the command runs the closed-loop line (the figures across motors and readouts are
    # bench_control's): 2 mm, where an open-loop line flies 10 mm off (Fig. 10)
    assert out["mode"] == "closed loop, floor-aware line" and out["metrics"]["max_line_deviation_mm"] < 2.0
    proc = _cli(*line, "--linear-mode", "stepping", "--control", "closed")
    assert proc.returncode == 2 and "--linear-mode stepping is one of the paper's open-loop moves" in proc.stderr
    assert len(proc.stderr.splitlines()) == 1
    proc = _cli(*line, "--control", "shut")
    assert proc.returncode == 2 and "invalid choice: 'shut'" in proc.stderr


def test_panel_switches_the_controller_on_and_off():
    sim = ml.SimBackend(RRR, seed=0)
    panel = ml.widgets.ControlPanel(sim, control="open", move="line of Fig. 10")
    stepping = dict(panel.metrics)
    assert panel.backend is sim and panel.recording.mode == "min-velocity stepping" and stepping["stops"] > 10
    panel.control.value = "closed"
    assert panel.recording.mode == "closed loop, floor-aware line" and panel.recording.trace is not None
    assert panel.metrics["stops"] < stepping["stops"] and panel.metrics["rms_jerk"] < stepping["rms_jerk"]
    panel.move.value = "PTP (209, 0) -> (150, -100)"
    assert panel.recording.mode == "closed loop" and "max_line_deviation_mm" not in panel.metrics
    assert repr(panel).startswith("ControlPanel(closed loop, PTP (209, 0) -> (150, -100): final")
    assert "final TCP error" in panel.table.value
    path, tcp = panel.figures[0].marks[1], panel.recording.tcp
    # drawn: at most DRAWN_POINTS of the recording's samples, its ends and its extremes among them
    assert len(path.x) <= ml.widgets.panels.DRAWN_POINTS < len(tcp)
    np.testing.assert_array_equal(path.x, tcp[ml.widgets.panels.thin(tcp[:, 0], tcp[:, 1]), 0])
    assert (path.x[0], path.x[-1], path.x.min(), path.y.max()) == (tcp[0, 0], tcp[-1, 0], tcp[:, 0].min(), tcp[:, 1].max())
    with pytest.raises(ml.InvalidInputError, match="unknown move 'circle'"):
        ml.widgets.ControlPanel(sim, move="circle")
    with pytest.raises(ml.InvalidInputError, match="the panel's moves are for the rrr-scara"):
        ml.widgets.ControlPanel(ml.SimBackend("palletiser"))
    with pytest.raises(ml.InvalidInputError, match="needs a Backend .* or a backend URL"):
        ml.widgets.ControlPanel(object())


def test_panel_takes_a_backend_url():
    panel = ml.widgets.ControlPanel("sim:rrr-scara?seed=2", control="open", move="PTP (209, 0) -> (180, 60)")
    assert panel.backend.servos == ml.SimBackend("rrr-scara", seed=2).servos
    assert panel.recording.mode == "schedule" and panel.recording.trace is None
