"""A piecewise move on board: a trapezoid's or an S-curve's pieces go to the relay as several
segments, cut where any joint's piece begins, which the tracker follows as it follows the
cubic's one; the relay firmware in simavr tracks a trapezoid move within bench_onboard.py's
figures (2x the host-side controller's)."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

import morolab as ml
from morolab.control import onboard as ob
from morolab.control.onboard_loop import OnBoardLoop

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_control  # noqa: E402
import bench_onboard  # noqa: E402

NOMINAL = tuple(ob.MotorModel.nominal() for _ in range(3))


@pytest.fixture
def toy():
    """The profile of tests/toy_profile.py, registered for one test."""
    ml.register_profile(importlib.import_module("toy_profile").Toy)
    yield
    ml.profiles.unregister_profile("toy")


@pytest.mark.parametrize("profile, segments", [("cubic", 1), ("trapezoid", 3), ("scurve", 13), ("toy", 2)])
def test_a_piecewise_segment_goes_as_several_that_follow_its_pieces(toy, profile, segments):
    move = ml.ptp([0, 0, 0], [53, 18, 30], profile=profile)
    program = OnBoardLoop(calibrate=False).program(move, NOMINAL)
    assert len(program.durations_ms) == segments
    slower = sum(program.durations_ms) / 1000 / move.duration  # the loop slows a plan its motors cannot brake
    _, k = OnBoardLoop(calibrate=False).reference(move)
    assert slower == pytest.approx(k, abs=1e-3 / move.duration)
    for t_ms in np.linspace(0, sum(program.durations_ms), 57):  # the relay's reference is the plan's, slowed
        q, _ = program.at(t_ms)  # each piece played in whole milliseconds: within a fraction of one
        np.testing.assert_allclose(q, move.at(min(t_ms / 1000 / slower, move.duration)).q, atol=0.05,
                                   err_msg=f"{profile} at {t_ms:.0f} ms")


def test_a_continuous_s_curve_goes_within_the_relays_segments():
    move = ml.continuous_ptp([[0, 0, 0], [30, 10, 20], [55, 25, 45]], profile="scurve")
    program = OnBoardLoop(calibrate=False).program(move, NOMINAL)
    assert 2 < len(program.durations_ms) <= ml.relay.protocol.TRACK_SEGMENTS
    np.testing.assert_allclose(program.goal, [55, 25, 45], atol=1e-3)


def test_the_mirror_tracks_a_trapezoid_on_the_simulator():
    sim = ml.SimBackend("rrr-scara", seed=0)
    move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara", profile="trapezoid")
    recording = OnBoardLoop(calibrate=False).run(sim, move)
    assert recording.metrics()["final_tcp_error_mm"] < 2 * bench_onboard.HOST_FIGURES["PTP final TCP error, worst (mm)"]


@pytest.fixture(scope="module")
def trapezoid_on_board(firmware):
    """The firmware tracking trapezoid moves on board, on seed 0's motors (nominal models) and a
    perturbed set (self-calibrated through the relay): bench_control's 8 PTP moves, so that the
    median is of 16 moves (one run's final error spreads by some 0.2 mm with the phase of its
    readings, and a median of six had come out at the 0.3 mm limit)."""
    return bench_onboard.measure(sets=[("seed 0", ml.servo_set(3, seed=0), False),
                                       ("perturbed 1", bench_control.perturbed_servos(1), True)],
                                 lines=[], profile="trapezoid", host_via_relay=False)


def test_the_firmware_tracks_a_trapezoid_within_the_on_board_figures(trapezoid_on_board):
    goals = bench_onboard.goals(trapezoid_on_board)
    missed = [f"{what}: {value:.3f} (limit {limit:g})" for what, value, limit, met in goals if not met]
    assert not missed, missed
    on_board = [r for r in trapezoid_on_board if r["impl"] == "on board"]
    limit = 2 * bench_onboard.HOST_FIGURES["PTP final TCP error, worst (mm)"]
    assert len(on_board) == 2 * len(bench_control.PTP_MOVES) and all(r["final_tcp_error_mm"] < limit for r in on_board)
