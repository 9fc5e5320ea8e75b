"""The `morolab plan` command, run as a real process."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import morolab as ml


def run(*args, check_ok=True):
    proc = subprocess.run(
        [sys.executable, "-m", "morolab", *args], capture_output=True, text=True, timeout=60,
        env={**os.environ, "PYTHONWARNINGS": "default"},
    )
    if check_ok:
        assert proc.returncode == 0, proc.stderr
    return proc


def plan_json(*args):
    return json.loads(run("plan", "--joints", *args, "--json").stdout)


def test_issue_example_json_matches_the_library():
    out = plan_json("--from", "0,0,0", "--to", "53,18,30", "--profile", "cubic", "--slots", "10")
    move = ml.ptp([0, 0, 0], [53, 18, 30], profile="cubic")
    sched = ml.schedule(move, 10)
    assert len(out["segments"]) == 1
    seg = out["segments"][0]
    assert seg["duration"] == pytest.approx(move.duration)
    assert np.array(seg["coefficients"]).shape == (3, 4)
    np.testing.assert_allclose(seg["coefficients"], move.segments[0].coefficients)
    for key in ("t", "velocity", "pwm"):
        assert len(out["schedule"][key]) == 10
    np.testing.assert_allclose(out["schedule"]["t"], sched.t)
    np.testing.assert_allclose(out["schedule"]["velocity"], sched.velocity)
    assert out["schedule"]["pwm"] == sched.pwm.tolist()
    assert out["t1_max"] == [pytest.approx(18 / 27.59)]
    assert out["servo"] == "paper"


def test_quintic_has_six_coefficients_per_joint():
    out = plan_json("--from", "0,0,0", "--to", "53,18,30", "--profile", "quintic")
    assert np.array(out["segments"][0]["coefficients"]).shape == (3, 6)


def test_via_points_make_segments_and_k_rows_each():
    out = plan_json("--from", "0,0,0", "--via", "20,10,10", "--via", "40,-10,20", "--to", "60,0,30", "--slots", "4")
    assert len(out["segments"]) == 3
    assert len(out["schedule"]["pwm"]) == 12
    move = ml.continuous_ptp([[0, 0, 0], [20, 10, 10], [40, -10, 20], [60, 0, 30]])
    np.testing.assert_allclose([s["duration"] for s in out["segments"]], move.durations)


def test_shorter_t1_and_negative_angles():
    out = plan_json("--from", "-10,0", "--to", "40,-20", "--t1", "0.5")
    assert out["duration"] == pytest.approx(0.5)
    assert out["segments"][0]["q0"] == [-10.0, 0.0]


def test_morobot_preset():
    out = plan_json("--from", "0,0", "--to", "30,20", "--servo", "morobot")
    assert out["servo"] == "morobot"
    assert out["t1_max"] == [pytest.approx(20 / 25.58854)]


def test_table_output_lists_every_slot_and_the_stop():
    proc = run("plan", "--joints", "--from", "0,0,0", "--to", "53,18,30", "--slots", "10")
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("cubic PTP, 3 joints, servo 'paper'")
    assert any("c3" in line for line in lines)
    assert lines[-1].rstrip().endswith("(stop)")
    assert sum(1 for line in lines if line.strip()[:1].isdigit() and "." in line.split()[0]) == 11


def test_small_move_warns_on_stderr_and_in_json():
    proc = run("plan", "--joints", "--from", "0,0", "--to", "30,0.5")
    assert "warning: joint 2 would move only 0.5°" in proc.stderr
    out = plan_json("--from", "0,0", "--to", "30,0.5")
    assert out["warnings"] and "joint 2" in out["warnings"][0]
    assert all(row[1] == 0 for row in out["schedule"]["pwm"])


@pytest.mark.parametrize(
    "args, words",
    [
        (["--from", "0,0,0", "--to", "53,18,30", "--t1", "5"], "longer than t1,max"),
        (["--from", "0,0,0", "--to", "53,18,30", "--t1", "0"], "t1 must be a positive time"),
        (["--from", "0,0,0", "--to", "53,18,30", "--t1", "-1"], "t1 must be a positive time"),
        (["--from", "0,0,0", "--to", "0,0,0"], "no joint moves"),
        (["--from", "0,0,0", "--to", "53,18"], "--to has 2 values but --from has 3"),
        (["--from", "0,0,nan", "--to", "1,2,3"], "must be finite"),
        (["--from", "0,0,x", "--to", "1,2,3"], "not a comma-separated list of numbers"),
        (["--from", "0,0,0", "--to", "200,1,0"], "joint 1 would need"),
        (["--from", "0,0,0", "--to", "53,18,30", "--slots", "0"], "--slots must be at least 1"),
        (["--from", "0,0,0", "--to", "53,18,30", "--profile", "septic"], "profile must be one of 'cubic', 'quintic'"),
        (["--from", "0,0,0", "--to", "53,18,30", "--profile", "trapezoid:cruse=1.5"],
         "the trapezoid profile has no parameter 'cruse': its parameters are cruise, accel"),
        (["--from", "0,0,0", "--to", "53,18,30", "--profile", "trapezoid:cruise=3"],
         "cruise must be a number more than 1"),
        (["--from", "0,0,0", "--to", "53,18,30", "--profile", "trapezoid:cruise"], "KEY=NUMBER after a colon"),
        (["--from", "0,0,0", "--to", "53,18,30", "--profile", "scurve:jerk=fast"], "KEY=NUMBER after a colon"),
        (["--from", "0,0,0", "--to", "90,18,30", "--profile", "scurve:accel=300,jerk=3000"],
         "joint 1 cannot move 90° in 0.6524 s"),
        (["--from", "0,0,0", "--to", "53,18,30", "--profile", "trapezoid:accel=100"], "it needs at least"),
        (["--from", "0,0,0", "--to", "53,18,30", "--servo", "nema17"], "invalid choice"),
        (["--from", "0,0,0", "--to", "53,18,30", "--margin", "30"], "boundary_margin"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, words):
    proc = run("plan", "--joints", *args, check_ok=False)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert words in proc.stderr
    assert "Traceback" not in proc.stderr


def test_missing_joints_flag_is_explained():
    proc = run("plan", "--from", "0,0", "--to", "1,2", check_ok=False)
    assert proc.returncode == 2 and "--joints" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_console_script_is_installed():
    exe = Path(sys.executable).with_name("morolab")
    if not exe.exists():
        exe = shutil.which("morolab")
    assert exe, "the morolab console script is not installed next to this Python"
    proc = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("morolab ")


@pytest.mark.parametrize("spec, profile", [
    ("trapezoid", ml.profile("trapezoid")),
    ("trapezoid:cruise=1.8", ml.profile("trapezoid", cruise=1.8)),
    ("trapezoid:accel=900", ml.profile("trapezoid", accel=900)),
    ("scurve", ml.profile("scurve")),
    ("scurve:accel=1500,jerk=30000", ml.profile("scurve", accel=1500, jerk=30000)),
])
def test_plan_json_with_a_profile_matches_the_library(spec, profile):
    """--profile NAME:KEY=VALUE plans what ml.ptp plans with ml.profile(NAME, KEY=VALUE): the same
    pieces and the same PWM."""
    out = plan_json("--from", "0,0,0", "--to", "53,18,30", "--profile", spec, "--slots", "8")
    move = ml.ptp([0, 0, 0], [53, 18, 30], profile=profile)
    assert out["profile"] == str(profile)
    seg = out["segments"][0]
    np.testing.assert_allclose(seg["breaks"], move.segments[0].pieces.breaks)
    np.testing.assert_allclose(seg["pieces"], move.segments[0].pieces.coefficients)
    assert "coefficients" not in seg  # one polynomial per joint is not what these have
    assert out["schedule"]["pwm"] == ml.schedule(move, 8).pwm.tolist()


def test_a_piecewise_plan_prints_each_pieces_coefficients():
    proc = run("plan", "--joints", "--from", "0,0", "--to", "40,20", "--profile", "trapezoid")
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("trapezoid PTP, 2 joints")
    assert any("from [s]" in line and "c2" in line for line in lines)
    assert sum(1 for line in lines if line.startswith(" " * 50)) == 6  # three pieces under each joint


def test_run_plays_an_s_curve_on_the_simulator():
    proc = run("run", "--robot", "rrr-scara", "--joints", "--from", "0,0,0", "--to", "40,20,30", "--profile",
               "scurve", "--control", "open", "--json")
    out = json.loads(proc.stdout)
    assert out["profile"] == "scurve" and out["mode"]
    assert out["metrics"]["final_tcp_error_mm"] < 15
