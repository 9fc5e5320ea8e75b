"""ml.compare_profiles: every run is the single simulator's run of the same plan on the same
motors; a refused move counts as NaN with its reason; the table, the JSON and the figure say
what the arrays hold. And bench_profiles prints that table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import morolab as ml

ROOT = Path(__file__).resolve().parents[1]
GOALS = [(53, 18, 30), (-70, 25, 40)]


@pytest.fixture(scope="module")
def comparison():
    return ml.compare_profiles(GOALS + [[(0, 0, 0), (30, 10, 20), (55, 25, 45)]],
                               ["cubic", ml.profile("trapezoid", cruise=1.2), "scurve",
                                ml.profile("scurve", accel=100, jerk=1000)],
                               seeds=[0, 4, 9], ruckig=False)


def test_every_run_is_the_single_simulators(comparison):
    home = ml.robot("rrr-scara").home
    for k, profile in enumerate(["cubic", ml.profile("trapezoid", cruise=1.2), "scurve"]):
        for i, goal in enumerate(GOALS):
            move = ml.ptp(home, goal, profile=profile)
            assert comparison.duration_s[k, i] == move.duration
            assert comparison.peak_speed[k, i] == move.peak_velocity().max()
            for s, seed in enumerate(comparison.seeds):
                played = ml.SimBackend("rrr-scara", seed=int(seed)).run(ml.schedule(move, 10)).metrics()
                np.testing.assert_allclose(comparison.final_tcp_error_mm[k, i, s], played["final_tcp_error_mm"],
                                           rtol=1e-12)
                np.testing.assert_allclose(comparison.peak_jerk[k, i, s], played["peak_jerk"], rtol=1e-9)
                assert comparison.stops[k, i, s] == played["stops"]


def test_a_refused_move_is_nan_with_its_reason(comparison):
    k = comparison.names.index("scurve(accel=100.0, jerk=1000.0)")
    assert np.isnan(comparison.final_tcp_error_mm[k]).all() and np.isnan(comparison.duration_s[k]).all()
    words = "scurve(accel=100.0, jerk=1000.0), move 1: joint 1 cannot move 53°"
    assert any(note.startswith(words) for note in comparison.notes)
    row = comparison.summary()[k]
    assert np.isnan(row["median_mm"]) and row["stops"] == 0


def test_the_table_json_and_figure_hold_the_arrays(comparison):
    table = comparison.table().splitlines()
    assert table[0].split() == ["profile", "t1", "s", "peak", "°/s", "median", "mm", "p90", "mm", "worst", "mm",
                                "jerk", "mm/s³", "stops"]
    assert all(line.startswith(name + " ") for line, name in zip(table[1:], comparison.names)) and len(table) == 5
    cubic = comparison.summary()[0]
    assert cubic["worst_mm"] == np.nanmax(comparison.final_tcp_error_mm[0])
    assert f"{cubic['median_mm']:.2f}" in table[1]
    data = json.loads(json.dumps(comparison.to_dict()))
    assert data["profiles"] == list(comparison.names) and data["summary"][3]["median_mm"] is None
    plot = comparison.plot()
    assert plot.axes[0].get_ylabel() == "final TCP error [mm]" and "3 motor sets" in plot.title
    assert repr(comparison).startswith("ProfileComparison(4 profiles x 3 moves x 3 motor sets on the rrr-scara")


def test_bad_requests_are_refused_with_a_reason():
    with pytest.raises(ml.InvalidInputError, match="seeds must name at least one set of motors"):
        ml.compare_profiles(GOALS, ["cubic"], seeds=[])
    with pytest.raises(ml.InvalidInputError, match="give at least one move"):
        ml.compare_profiles([], ["cubic"])
    with pytest.raises(ml.InvalidInputError, match="profile must be one of"):
        ml.compare_profiles(GOALS, ["cubical"])


def test_bench_profiles_prints_the_comparison_over_ten_motor_sets():
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_profiles.py"), "--seeds", "10"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("cubic", "quintic", "trapezoid", "trapezoid(cruise=1.1)", "scurve", "spline"):
        assert any(line.split()[:1] == [name] for line in proc.stdout.splitlines()), (name, proc.stdout)
    assert "x 10 motor sets" in proc.stdout and "smallest worst error" in proc.stdout
    too_few = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_profiles.py"), "--seeds", "5"],
                             capture_output=True, text=True, timeout=60)
    assert too_few.returncode == 2 and "at least 10" in too_few.stderr
