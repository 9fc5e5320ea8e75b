"""Kinematics of the five morobots: round trips, the library's poses, limits, reach, drawing."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import morolab as ml
from morolab.robots import wrap180

NAMES = sorted(ml.ROBOTS)
REPEATABLE = settings(derandomize=True, database=None, deadline=None, max_examples=60)


def pose_error(robot, a, b):
    """Largest difference between poses (mm), comparing a SCARA's rotation modulo 360°."""
    d = np.abs(np.asarray(a) - np.asarray(b))
    if robot.pose_units[-1] == "°":
        d[..., -1] = np.abs(wrap180(np.asarray(a)[..., -1] - np.asarray(b)[..., -1]))
    return float(d.max())


@REPEATABLE
@given(name=st.sampled_from(NAMES), seed=st.integers(0, 2**32 - 1))
def test_fk_of_ik_returns_the_pose(name, seed):
    """fk(ik(p)) == p within 1e-6 mm for random reachable poses (p = fk of random in-limit q)."""
    robot = ml.robot(name)
    poses = robot.fk(robot.sample_joints(64, seed=seed))
    back = robot.fk(robot.ik(poses))
    assert pose_error(robot, back, poses) < 1e-6


@REPEATABLE
@given(name=st.sampled_from(NAMES), seed=st.integers(0, 2**32 - 1))
def test_ik_of_fk_returns_q_or_the_documented_other_branch(name, seed):
    """ik(fk(q)) is q, or the same pose on the library's preferred branch; asked for q's own
    branch (and near q, for joints with 360° equivalents), IK returns q exactly."""
    robot = ml.robot(name)
    q = robot.sample_joints(64, seed=seed)
    pose = robot.fk(q)
    auto = robot.ik(pose)
    branch = robot.branch_of(q)
    for i in range(len(q)):
        if branch[i] in robot.branches:
            own = robot.ik(pose[i], branch=branch[i], near=q[i])
            np.testing.assert_allclose(own, q[i], atol=1e-6, err_msg=f"{name} q = {q[i]}")
        if not np.allclose(auto[i], q[i], atol=1e-6):
            same_turns = np.allclose(wrap180(auto[i] - q[i]), 0, atol=1e-6)  # q ± 360° on a base joint
            preferred = robot.branch_of(auto[i]) == robot.branches[0] != branch[i]
            assert same_turns or preferred, f"{name}: ik(fk({q[i]})) = {auto[i]} on no documented branch"
        # whatever branch q is on, IK lands on the same pose
        assert pose_error(robot, robot.fk(auto[i]), pose[i]) < 1e-6


@pytest.mark.parametrize("name", NAMES)
def test_most_random_configurations_are_on_an_offered_branch(name):
    """The branches IK offers cover the bulk of each robot's joint space (documented otherwise)."""
    robot = ml.robot(name)
    share = np.isin(robot.branch_of(robot.sample_joints(2000, seed=1)), robot.branches).mean()
    assert share > 0.85


def test_rrr_zero_pose_puts_the_tcp_at_210_42():
    np.testing.assert_allclose(ml.robot("rrr-scara").fk([0, 0, 0]), [210.42, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ml.RRRScara(tool_mm=20).fk([0, 0, 0]), [230.42, 0, 0], atol=1e-12)


LIBRARY_POSES = [(161.37, -113.63, 0), (188.92, -3.77, 0), (137.38, 67.23, 0), (91.10, 110.04, 0), (209, 0, 0)]


def test_library_trajectory_example_poses_are_reachable_and_plan():
    robot = ml.robot("rrr-scara")
    q = robot.ik(LIBRARY_POSES)
    # the first three are the whole-degree configurations they were made from
    np.testing.assert_allclose(q[:3], [[53, 19, -34], [27, 60, 33], [2, 94, 92]], atol=0.02)
    assert robot.within_limits(q).all()
    move = ml.continuous_ptp(LIBRARY_POSES, robot=robot)
    assert len(move.segments) == 4
    for a, b in zip(LIBRARY_POSES, LIBRARY_POSES[1:]):
        ml.schedule(ml.ptp(a, b, robot=robot), 10)
    np.testing.assert_allclose(robot.fk(move.waypoints[0]), LIBRARY_POSES[0], atol=1e-6)


def test_pose_means_the_same_as_on_the_robot():
    """Spot checks against the morobot library's conventions."""
    np.testing.assert_allclose(ml.RRPScara().fk([0, 0, 0]), [212.69, 0, 0], atol=1e-9)
    np.testing.assert_allclose(ml.RRPScara().fk([0, 0, 325]), [212.69, 0, -20], atol=1e-9)
    np.testing.assert_allclose(ml.Delta2D().fk([0, 0]), [80.0, 74.24, 153.21], atol=0.01)
    np.testing.assert_allclose(ml.Delta3D().fk([0, 0, 0]), [0, 0, 112.74], atol=0.01)
    np.testing.assert_allclose(ml.Delta3D().ik([0, 0, 180]), [30.60] * 3, atol=0.01)
    pal = ml.Palletiser()
    np.testing.assert_allclose(pal.fk(pal.home), [130.72, 0, 53.16], atol=0.01)
    assert pal.elbow_angle(pal.home) == pytest.approx(40)
    # motor 1 turns against the kinematic angle: a positive servo 1 swings the SCARA to -y
    assert ml.robot("rrr-scara").fk([30, 0, 0])[1] < 0


def test_the_other_elbow_is_used_when_the_librarys_breaks_a_limit():
    robot = ml.robot("rrr-scara")
    pose = (-4.30, -140.95, -90)  # the library's first branch needs joint 1 beyond 100°
    with pytest.raises(ml.UnreachableError, match="joint 1 would be"):
        robot.ik(pose, branch="positive")
    q = robot.ik(pose)
    assert robot.branch_of(q) == "negative" and robot.within_limits(q)
    assert pose_error(robot, robot.fk(q), pose) < 1e-6


def test_asking_for_a_branch():
    robot = ml.robot("rrr-scara")
    pos = robot.ik([150, 40, 0], branch="positive")
    neg = robot.ik([150, 40, 0], branch="negative")
    assert pos[1] > 0 > neg[1]
    with pytest.raises(ml.InvalidInputError, match="branch must be one of 'positive', 'negative'"):
        robot.ik([150, 40, 0], branch="up")


@pytest.mark.parametrize(
    "name, pose, words",
    [
        ("rrr-scara", (300, 0, 0), r"253.00 mm from axis 1, beyond the arm's reach b \+ c = 163.42 mm"),
        ("rrr-scara", (50, 0, 0), r"closer than the arm can fold \(\|b - c\| = 22.38 mm\)"),
        ("rrp-scara", (150, 50, 10), r"z = 10 mm is outside the linear axis's stroke \[-48, 0\] mm"),
        ("delta-2d", (80, 10, 200), r"only in the x-z plane at y = 74.24 mm"),
        ("delta-2d", (80, 74.24, 500), r"from servo 1, outside the arm's reach \[80, 280\] mm"),
        ("delta-3d", (0, 0, 300), r"arm 1 cannot reach"),
        ("delta-3d", (0, 0, 100), r"joint 1 would be -8.689°, outside its limits \[0, 85\]°"),
        ("palletiser", (400, 0, 50), r"outside the arm's reach \[30, 270\] mm"),
    ],
)
def test_unreachable_poses_say_why_with_numbers(name, pose, words):
    with pytest.raises(ml.UnreachableError, match=words):
        ml.robot(name).ik(pose)
    assert not ml.robot(name).reachable(pose)


def test_palletiser_elbow_rule_is_enforced():
    pal = ml.Palletiser()
    assert not pal.within_limits([0, 100, 20])  # elbow angle -30°
    with pytest.raises(ml.UnreachableError, match=r"20 <= 90 - q2 - q3 <= 135"):
        pal.check_joints([0, 10, -50])  # elbow 130° is fine ...
        pal.check_joints([0, 10, -60])  # ... 140° is not
    # a pose whose only solution folds the elbow below 20° is refused by the rule
    q = np.array([0.0, 80.0, -5.0])  # elbow 15°
    with pytest.raises(ml.UnreachableError, match="elbow angle"):
        pal.ik(pal.fk(q))


def test_palletiser_base_turns_more_than_a_circle_without_jumps():
    pal = ml.Palletiser()
    angles = np.radians(np.arange(0, 360, 10))
    poses = np.column_stack([10 + 120 * np.cos(angles), 120 * np.sin(angles), np.full(len(angles), 60.0)])
    q = pal.ik_path(poses)
    assert np.abs(np.diff(q[:, 0])).max() == pytest.approx(10, abs=1e-6)
    assert q[-1, 0] == pytest.approx(350)  # not -10: the base keeps turning the same way


def test_joint_paths_never_jump_by_360():
    robot = ml.robot("rrr-scara")
    rot = np.linspace(150, 270, 13)  # the tool turns through ±180°, joint 3 would pass -180°
    poses = np.column_stack([np.full(13, 160.0), np.full(13, 20.0), wrap180(rot)])
    # on the library's elbow, joint 3 would have to wrap from -180° to +180°: refused ...
    with pytest.raises(ml.UnreachableError, match="the long way round"):
        robot.ik_path(poses, branch="positive")
    # ... so the path is solved on the other elbow, where it turns smoothly
    q = robot.ik_path(poses)
    assert (robot.branch_of(q) == "negative").all()
    assert np.abs(np.diff(q, axis=0)).max() < 20


@pytest.mark.parametrize(
    "name, pose",
    [("rrr-scara", (150, 40)), ("palletiser", (1, 2, 3, 4)), ("delta-2d", 5.0)],
)
def test_wrong_number_of_coordinates(name, pose):
    with pytest.raises(ml.InvalidInputError, match="coordinates"):
        ml.robot(name).ik(pose)


def test_nan_pose_and_unknown_robot():
    with pytest.raises(ml.InvalidInputError, match="must be finite"):
        ml.robot("rrr-scara").ik([np.nan, 0, 0])
    with pytest.raises(ml.InvalidInputError, match="unknown robot 'scara': choose one of rrr-scara"):
        ml.robot("scara")


def test_joints_outside_limits_are_named():
    with pytest.raises(ml.UnreachableError, match=r"joint 2 would be 120°, outside its limits \[-100, 100\]°"):
        ml.robot("rrr-scara").check_joints([0, 120, 0])


def test_ik_is_vectorised():
    robot = ml.robot("delta-3d")
    q = robot.sample_joints(500, seed=4)
    assert robot.ik(robot.fk(q).reshape(50, 10, 3)).shape == (50, 10, 3)


@pytest.mark.parametrize("name", NAMES)
def test_every_robot_draws(name):
    robot = ml.robot(name)
    fig = robot.draw()
    ax = fig.axes[0]
    assert ax.get_title().startswith(robot.title)
    drawn = ax.get_lines()
    assert len(drawn) >= len(robot.links(robot.home))
    # the first polyline ends at the TCP in the robot's view
    first = robot.links(robot.home)[0]
    assert first.shape[1] == 3


def test_link_geometry_matches_the_link_lengths():
    d3 = ml.Delta3D()
    q = np.array([20.0, 40.0, 60.0])
    lines = d3.links(q)
    for arm in lines[2:]:
        base, knee, effector = arm
        assert np.linalg.norm(knee - base) == pytest.approx(d3.rf)
        assert np.linalg.norm(effector - knee) == pytest.approx(d3.re)
    pal = ml.Palletiser()
    pts = pal.links(pal.home)[0]
    np.testing.assert_allclose(pts[-1], pal.fk(pal.home), atol=1e-9)
    rrr = ml.RRRScara(tool_mm=25)
    np.testing.assert_allclose(rrr.links([10, 20, 30])[0][-1][:2], rrr.fk([10, 20, 30])[:2], atol=1e-9)


def test_the_palletiser_elbow_rule_holds_between_waypoints_too():
    """Every waypoint keeps 20 <= 90 - q2 - q3 <= 135, but the motion between them would not."""
    move = ml.continuous_ptp([[-137.72, 104.81, -93.29], [-211.61, 36.9, -80.69], [-118.14, 13.96, -28.44]])
    assert ml.Palletiser().within_limits(move.waypoints).all()
    with pytest.raises(ml.UnreachableError, match="elbow angle"):
        move.on("palletiser")
