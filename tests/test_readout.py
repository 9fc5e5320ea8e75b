"""The readout model (issue 25): what the simulator's readings are made of (noise, age, outliers,
as ml.ReadoutModel states them), that the belief weighs readings by the same model, and that the
host's closed loop stays accurate on readouts with all three."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import morolab as ml
from morolab.control import MotorBelief
from morolab.readout import _erf

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_control  # noqa: E402

R = ml.ReadoutModel
#: The noisiest readout the benchmarks' readout sets hold (issue 25's upper ends).
WORST = R(sd=0.2, age=0.03, jitter=0.001, outliers=0.1)


def readings_at_rest(model, angle, n=4000, seed=0):
    sim = ml.SimBackend(None, joints=1, seed=seed, readout_model=model)
    sim.reset([angle])
    out = []
    for _ in range(n):
        sim.wait(0.001)
        out.append(int(sim.angles()[0]))
    return np.array(out)


@pytest.mark.parametrize("bad, says", [
    ({"sd": -0.1}, "sd = -0.1°"), ({"age": 1.0}, "age = 1.0 s"), ({"jitter": float("nan")}, "must be a number"),
    ({"outliers": 0.9}, "fraction of readings"), ({"sd": True}, "must be a number"), ({"age": "3 ms"}, "must be a number"),
])
def test_a_bad_readout_parameter_is_refused_with_what_it_means(bad, says):
    with pytest.raises(ml.MorolabError, match=None) as err:
        R(**bad)
    assert says in str(err.value), str(err.value)
    with pytest.raises(ml.MorolabError, match="readout_model must be a ml.ReadoutModel"):
        ml.SimBackend("rrr-scara", readout_model={"sd": 0.1})


def test_the_readout_model_reads_as_it_is_and_the_default_is_not_ideal():
    assert repr(R()) == "ReadoutModel(sd 0.05°, 1-2 ms old, 1 outlier in 1000)"
    assert "ideal" in repr(R.ideal()) and R.ideal().is_ideal and not R().is_ideal
    assert R(sd=0.2, age=0.03, jitter=0, outliers=0.1).to_dict() == {"sd": 0.2, "age": 0.03, "jitter": 0.0, "outliers": 0.1}
    assert ml.SimBackend("rrr-scara").readout_model == R()
    assert ml.Backend.readout_model == R()


def test_the_ideal_readout_is_the_true_angle_now_rounded():
    sim = ml.SimBackend("rrr-scara", seed=2, readout_model=R.ideal())
    rec = sim.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
    counts = np.rint(rec.q / 360 * 4096)
    np.testing.assert_array_equal(rec.readout, np.rint(counts * 360 / 4096).astype(int))


@pytest.mark.parametrize("angle", [10.0, 10.45, 10.49, 10.3])
def test_noise_flickers_a_reading_as_often_as_the_stated_sd_says(angle):
    """At rest, sd 0.2° before the rounding: the share of readings in the next cell is the normal
    tail beyond the cell's edge (the encoder's 4096 counts move the edge by at most half a count)."""
    r = readings_at_rest(R(sd=0.2, age=0, jitter=0, outliers=0), angle)
    expected = 0.5 * (1 - math.erf((10.5 - angle) / (0.2 * math.sqrt(2))))
    assert abs((r == 11).mean() - expected) < 0.03, ((r == 11).mean(), expected)
    assert set(np.unique(r)) <= {9, 10, 11}


def test_outliers_are_a_degree_off_either_way_at_the_stated_rate():
    r = readings_at_rest(R(sd=0, age=0, jitter=0, outliers=0.1), 10.0, n=6000)
    off = r - 10
    assert set(np.unique(off)) == {-1, 0, 1}
    assert abs((off != 0).mean() - 0.1) < 0.015
    assert abs((off == 1).mean() - (off == -1).mean()) < 0.02


def test_a_reading_is_as_old_as_stated_and_the_recording_holds_the_readings_angles_gave():
    """A joint at a steady speed: each reading is the angle between age and age + jitter before
    (up to the rounding); angles() at a step and the recording's readout at that step agree."""
    model = R(sd=0, age=0.03, jitter=0.01, outliers=0)
    sim = ml.SimBackend(None, joints=1, seed=1, readout_model=model)
    sim.reset([0.0])
    sim.send([60])
    sim.wait(0.5)  # at its steady speed
    seen = []
    for _ in range(200):
        sim.wait(0.003)
        seen.append((len(sim.recording().t) - 1, int(sim.angles()[0])))
    rec = sim.recording()
    for step, reading in seen:
        assert rec.readout[step, 0] == reading
        window = rec.q[step - 41:step - 29, 0]  # 30..40 ms before, one step either side
        assert window.min() - 0.51 <= reading <= window.max() + 0.51, (step, reading, window)
    lag = np.array([rec.q[step, 0] - reading for step, reading in seen])
    speed = float(np.mean(rec.v[-200:, 0]))
    assert abs(lag.mean() - speed * 0.035) < 0.3, (lag.mean(), speed * 0.035)


def test_the_likelihood_is_a_probability_over_readings_and_erf_is_erf():
    z = np.linspace(-6, 6, 1201)
    np.testing.assert_allclose(_erf(z), [math.erf(v) for v in z], atol=2e-7)
    model = R(sd=0.2, age=0, jitter=0, outliers=0.1)
    x = np.array([[[9.7, 10.0, 10.49, 10.51, 11.2]]])
    total_honest = sum(model.likelihood([n], x)[0] for n in range(5, 16))
    np.testing.assert_allclose(total_honest, 1.0, atol=1e-6)
    total_outlier = sum(model.likelihood([n], x)[1] for n in range(5, 16))
    np.testing.assert_allclose(total_outlier, 1.0, atol=1e-6)


@pytest.mark.parametrize("model, recognised", [(WORST, (0.2, 1.6)), (R(sd=0, age=0.03, jitter=0.001, outliers=0.1), (0.6, 1.4))])
def test_the_belief_sees_through_noise_age_and_outliers_and_counts_the_outliers(model, recognised):
    """Joint 1 pulses and rests on a readout with outliers: the belief's estimate, with each reading
    placed at its age, is nearer the truth than the readings, and it counts outliers: on the joints
    at rest about as many as there were where the readout has no other noise, fewer where a reading
    a degree off may be an honest noisy one (sd 0.2°: near a cell's edge it cannot be told), and on
    the moving joint no more (one ahead of it may pass for motion)."""
    sim = ml.SimBackend("rrr-scara", seed=3, readout_model=model)
    sim.reset([0.0, 0.0, 0.0])
    belief = MotorBelief.start(sim.angles(), v_min=27.59, slope=3.5096, intercept=8.974, particles=300,
                               readout_model=model)
    belief.roughen = 0.03
    errors, raw, reads = [], [], 0
    for k in range(400):
        pwm = [12, 0, 0] if (k // 40) % 2 == 0 else [2, 0, 0]
        sim.send(pwm)
        if k % 2 == 0:
            readout = sim.angles()
            belief.update(readout)
            reads += 1
            if k > 100:
                errors.append(belief.angle()[0] - sim._pos[0])
                raw.append(readout[0] - sim._pos[0])
        sim.wait(0.005)
        belief.step(pwm, 0.005)
    rms, raw_rms = np.sqrt(np.mean(np.square(errors))), np.sqrt(np.mean(np.square(raw)))
    assert rms < 0.5 * raw_rms and rms < 0.35, (rms, raw_rms)
    low, high = recognised  # of the joints at rest (2 and 3); a moving joint's may pass for motion
    assert all(low * 0.1 * reads <= n <= high * 0.1 * reads for n in belief.outliers[1:]), (belief.outliers, reads)
    assert belief.outliers[0] <= high * 0.1 * reads, (belief.outliers, reads)


def test_a_belief_whose_guesses_all_fell_behind_brings_new_ones_where_the_readings_are():
    """A belief certain of a motor 30 % slower than the simulated one, on a readout with outliers:
    every guess falls behind, no weighing can bring one back, and only the rescue (new guesses in
    the cell a reading names) keeps the estimate with the joint."""
    servos = ml.servo_set(3, seed=0)
    slow = [ml.ServoDynamics(**{**s.__dict__, "gain": s.gain * 0.7}) for s in servos]
    model = R(sd=0.05, age=0.002, jitter=0.001, outliers=0.1)

    def worst_error(rescuing: bool) -> float:
        sim = ml.SimBackend("rrr-scara", servos=servos, seed=4, readout_model=model)
        sim.reset([0.0, 0.0, 0.0])
        belief = MotorBelief.certain(slow, [0, 0, 0], particles=200, readout_model=model)
        belief.rescuing = rescuing
        worst = 0.0
        for k in range(120):
            sim.send([15, 0, 0])
            if k % 2 == 0:
                belief.update(sim.angles())
            sim.wait(0.005)
            belief.step([15, 0, 0], 0.005)
            if k > 40:
                worst = max(worst, abs(belief.angle()[0] - sim._pos[0]))
        return worst

    rescued, lost = worst_error(True), worst_error(False)
    assert rescued < 1.5 and lost > 2 * rescued, (rescued, lost)


@pytest.mark.parametrize("label, servos", [("seed 0", ml.servo_set(3, seed=0)),
                                           ("perturbed 1", bench_control.perturbed_servos(1))])
def test_the_closed_loop_stays_accurate_on_the_noisiest_readout(label, servos):
    """Three PTP moves and a line of bench_control on a readout with sd 0.2°, 30 ms of age and one
    reading in ten an outlier: every move ends within 1.5 mm, the line within 1.5 mm of itself (the
    benchmark's readout sets give the ensemble's figures, and the issue's goals: this is a guard)."""
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    sim = ml.SimBackend("rrr-scara", servos=servos, readout_model=WORST)
    ctl = ml.ClosedLoop()
    for a, b in [bench_control.PTP_MOVES[i] for i in (0, 3, 6)]:
        rec = ctl.run(sim, ml.ptp(a, b, robot=sim.robot))
        assert rec.metrics()["final_tcp_error_mm"] < 1.5, (label, a, b, rec.metrics()["final_tcp_error_mm"])
    line = ctl.linear(sim, *bench_control.LINES[0]).metrics()
    assert line["max_line_deviation_mm"] < 1.5 and line["final_tcp_error_mm"] < 1.5, (label, line)
