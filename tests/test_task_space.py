"""Planning from poses: PTP, continuous PTP through task-space via points, linear moves."""

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import morolab as ml

RRR = ml.robot("rrr-scara")
A, B = (188.92, -3.77, 0), (137.38, 67.23, 0)


def quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        return fn(*args, **kwargs)


def test_ptp_from_poses_is_ptp_of_their_ik():
    move = ml.ptp(A, B, robot="rrr-scara")
    joint = ml.ptp(RRR.ik(A), RRR.ik(B))
    np.testing.assert_allclose(move.waypoints, joint.waypoints)
    np.testing.assert_allclose(move.segments[0].coefficients, joint.segments[0].coefficients)
    np.testing.assert_allclose(move.tcp([0, move.duration]), [A, B], atol=1e-6)
    assert move.robot.name == "rrr-scara" and move.poses.tolist() == [list(A), list(B)]


@pytest.mark.parametrize("name", sorted(ml.ROBOTS))
def test_every_robot_plans_between_random_poses(name):
    robot = ml.robot(name)
    q = robot.sample_joints(40, seed=9)
    poses = robot.fk(q)
    planned = 0
    for a, b in zip(poses[::2], poses[1::2]):
        try:
            move = quiet(ml.ptp, a, b, robot=robot)
        except (ml.MotorLimitError, ml.NoMotionError):
            continue  # the servo is too slow for this synchronised move, or it is too small
        planned += 1
        assert robot.within_limits(move.sample(100).q).all()
        end = move.tcp(move.duration)
        moved = move.moving.any(axis=0)
        if moved.all():
            assert np.abs(end - b)[np.array(robot.pose_units) == "mm"].max() < 1e-6
    assert planned >= 5


def test_continuous_ptp_through_task_space_via_points():
    poses = [(161.37, -113.63, 0), (188.92, -3.77, 0), (137.38, 67.23, 0), (91.10, 110.04, 0)]
    move = ml.continuous_ptp(poses, robot=RRR)
    assert len(move.segments) == 3
    np.testing.assert_allclose(RRR.fk(move.waypoints), poses, atol=1e-6)
    assert move.to_dict()["joints_deg"] == move.waypoints.tolist()


def test_linear_move_points_follow_the_line():
    move = quiet(ml.linear, A, B, robot=RRR, resolution=5)
    path = move.path
    assert path.n == int(np.floor(path.length / 5))
    tcp_at_waypoints = RRR.fk(move.waypoints)
    a, b = np.array(A[:2]), np.array(B[:2])
    u = (b - a) / np.linalg.norm(b - a)
    rel = tcp_at_waypoints[:, :2] - a
    off_line = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    # each waypoint is an IK point of the line, up to the < 1° moves the servos cannot make
    assert off_line.max() < 2.0
    assert move.to_dict()["points"][0] == list(A)


def test_fig10_line_has_24_points():
    start = np.array([161.37, -113.63, 0.0])
    goal = start + np.array([0.0, 123.76, 0.0])
    move = quiet(ml.linear, start, goal, robot=RRR, resolution=5)
    assert move.path.n == 24
    assert len(move.poses) == 25


def test_a_line_leaving_the_workspace_halfway_is_refused_before_anything_moves():
    a, b = (150, 120, 0), (150, -120, 0)
    assert RRR.reachable([a, b]).all()
    with pytest.raises(ml.UnreachableError, match=r"path point \d+ of 48 .* is out: .*joint 2 would be"):
        ml.linear(a, b, robot=RRR, resolution=5)


def test_linear_keeps_one_elbow_and_no_360_jumps():
    pal = ml.robot("palletiser")
    a, b = pal.fk([-170, 60, -20]), pal.fk([170, 60, -20])
    move = quiet(ml.linear, a, b, robot=pal, resolution=5)
    steps = np.abs(np.diff(move.waypoints, axis=0))
    assert steps.max() < 90


def test_linear_needs_a_robot_and_a_sane_resolution():
    with pytest.raises(ml.InvalidInputError, match="resolution = 500 mm is longer than the line"):
        ml.linear(A, B, robot=RRR, resolution=500)
    with pytest.raises(ml.InvalidInputError, match="unknown robot"):
        ml.linear(A, B, robot="r2d2")


def test_branch_needs_a_robot():
    with pytest.raises(ml.InvalidInputError, match="branch chooses an IK solution"):
        ml.ptp([0, 0, 0], [10, 20, 30], branch="positive")


# ---- the command line ---------------------------------------------------------------------
def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "morolab", "plan", *args], capture_output=True, text=True, timeout=60,
        env={**os.environ},
    )


def test_cli_ptp_from_poses_adds_joint_waypoints():
    proc = run("--robot", "rrr-scara", "--from", "188.92,-3.77,0", "--to", "137.38,67.23,0", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    np.testing.assert_allclose(out["joints_deg"], ml.ptp(A, B, robot=RRR).waypoints)
    assert out["robot"] == "rrr-scara" and out["points"] is None


def test_cli_linear_move_adds_points():
    proc = run("--robot", "rrr-scara", "--from", "188.92,-3.77,0", "--to", "137.38,67.23,0",
               "--move", "linear", "--resolution", "10", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert len(out["points"]) == 9
    np.testing.assert_allclose(out["points"][-1], B)
    assert len(out["joints_deg"]) == len(out["segments"]) + 1


def test_cli_via_poses():
    proc = run("--robot", "rrr-scara", "--from", "161.37,-113.63,0", "--via", "188.92,-3.77,0", "--to", "137.38,67.23,0", "--json")
    assert proc.returncode == 0, proc.stderr
    assert len(json.loads(proc.stdout)["segments"]) == 2


@pytest.mark.parametrize(
    "args, words",
    [
        (["--robot", "rrr-scara", "--from", "300,0,0", "--to", "137.38,67.23,0"], "beyond the arm's reach"),
        (["--robot", "rrr-scara", "--from", "60,30,0", "--to", "137.38,67.23,0"], "joint 2 would be 163.1°"),
        (["--robot", "rrr-scara", "--from", "nan,0,0", "--to", "137.38,67.23,0"], "must be finite"),
        (["--robot", "rrr-scara", "--from", "188,3", "--to", "137,67"], "has 3 coordinates (x, y, rotZ), got 2"),
        (["--robot", "r2d2", "--from", "1,2,3", "--to", "3,4,5"], "invalid choice: 'r2d2'"),
        (["--robot", "rrr-scara", "--from", "150,120,0", "--to", "150,-120,0", "--move", "linear"], "path point"),
        (["--joints", "--from", "0,0,0", "--to", "1,2,3", "--move", "linear"], "draws a line in task space"),
        (["--joints", "--robot", "rrr-scara", "--from", "0,0,0", "--to", "0,150,0"], "joint 2 would be 150°"),
        (["--robot", "rrr-scara", "--from", "188.92,-3.77,0", "--to", "137.38,67.23,0", "--branch", "up"], "branch must be one of"),
    ],
)
def test_cli_bad_poses_are_one_line_and_exit_2(args, words):
    proc = run(*args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert words in proc.stderr, proc.stderr


def test_cli_joints_with_a_robot_keeps_the_robot():
    proc = run("--joints", "--robot", "rrr-scara", "--from", "0,0,0", "--to", "53,18,30", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["robot"] == "rrr-scara"
    np.testing.assert_allclose(out["poses"][0], [210.42, 0, 0], atol=1e-9)
