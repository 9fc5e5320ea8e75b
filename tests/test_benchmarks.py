"""The benchmarks measure the planner's own work: their fast path agrees with it."""

import sys
from pathlib import Path

import numpy as np

import morolab as ml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_planner  # noqa: E402


def test_vectorised_kernel_matches_the_planner():
    starts, goals = bench_planner.workload(40)
    velocities = bench_planner.run_kernel(starts, goals)
    assert velocities.shape == (bench_planner.SLOTS, 40, 3)
    for i in range(40):
        planned = ml.schedule(ml.ptp(starts[i], goals[i]), bench_planner.SLOTS).planned
        np.testing.assert_allclose(velocities[:, i, :], planned, rtol=1e-12, err_msg=f"segment {i}")


def test_the_filtered_workload_has_no_refusals_and_no_held_joints():
    starts, goals = bench_planner.workload(200)
    batch = ml.ptp_many(starts, goals, slots=bench_planner.SLOTS)
    assert batch.ok.all(), [reason for reason in batch.refused][:3]
    assert not any(batch.notes), "the filtered workload moves every joint a whole degree"
    bench_planner.run_morolab(starts[:20], goals[:20])  # the single calls the benchmark times refuse none either


def test_the_benchmarks_batch_is_the_planners_result():
    starts, goals = bench_planner.workload(30)
    batch = ml.ptp_many(starts, goals, slots=bench_planner.SLOTS)
    assert batch.ok.all()
    for i in range(30):
        np.testing.assert_array_equal(batch.pwm[i], ml.schedule(ml.ptp(starts[i], goals[i]), bench_planner.SLOTS).pwm)


def test_the_unfiltered_workload_is_ordinary_and_its_batch_the_planners_result():
    """The unfiltered workload keeps what an ordinary one has (moves refused for speed, joints
    held), and its batch is the single calls' results, refusals included."""
    from test_batch import assert_rows_match

    starts, goals = bench_planner.unfiltered(400)
    batch = ml.ptp_many(starts, goals, slots=bench_planner.SLOTS)
    assert {e.__name__ for e in batch.errors if e is not None} == {"MotorLimitError"} and 0 < batch.ok.sum() < 400
    assert any(batch.notes)
    assert_rows_match(batch, starts, goals, bench_planner.SLOTS)


def test_the_calibration_benchmark_scores_each_calibration_on_its_joints_and_moves():
    """bench_calibration: one model error per joint and calibration, one final TCP error per move,
    from calibrations that found each motor within the prior's ±30 % and moves the mirror ended
    within a millimetre."""
    import bench_calibration

    got = bench_calibration.measure(particles=1500, sets=1, draws=2)
    assert got["model"].shape == (2 * 3,) and got["final"].shape == (2 * len(bench_calibration.MOVES),)
    assert (got["model"] < 0.3).all() and (got["final"] < 1.0).all(), got
