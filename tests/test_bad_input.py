"""Bad input gets a morolab error that names the problem, never a numpy traceback or a quiet plan.

Each case asserts the error class and words of its message that tell a student what was wrong.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import morolab as ml

NAN, INF = math.nan, math.inf
START, GOAL = [0.0, 0.0, 0.0], [53.0, 18.0, 30.0]


def move(**kwargs):
    """The paper's example move, with some arguments replaced."""
    return ml.ptp(kwargs.pop("start", START), kwargs.pop("goal", GOAL), **kwargs)


# ---- NaN and infinities ------------------------------------------------------------------
@pytest.mark.parametrize("bad", [NAN, INF, -INF], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda x: move(start=[0.0, x, 0.0]), "start"),
        (lambda x: move(goal=[x, 18.0, 30.0]), "goal"),
        (lambda x: ml.continuous_ptp([[0, 0], [10, 10], [20, x]]), "waypoints"),
        (lambda x: ml.t1_max([0, x], [10, 10]), "start"),
        (lambda x: move(t1=x), "t1"),
        (lambda x: move(boundary_margin=x), "boundary_margin"),
        (lambda x: ml.cubic(x, 10, 0, 0, 1), "q0"),
        (lambda x: ml.cubic(0, x, 0, 0, 1), "q1"),
        (lambda x: ml.cubic(0, 10, x, 0, 1), "v0"),
        (lambda x: ml.quintic(0, 10, 0, x, 0, 0, 1), "v1"),
        (lambda x: ml.quintic(0, 10, 0, 0, x, 0, 1), "a0"),
        (lambda x: ml.cubic(0, 10, 0, 0, x), "t1"),
        (lambda x: ml.cubic_coefficients([0, 0], [10, 10], 0, 0, [1, x]), "t1"),
        (lambda x: ml.PAPER.to_pwm([10.0, x]), "velocity"),
        (lambda x: ml.Servo.fit([8, 20, -8, -20], [27, x, -27, -79]), "velocity"),
        (lambda x: ml.line_points([0, 0, 0], [10, x, 0], n=3), "goal"),
        (lambda x: ml.line_points([0, 0, 0], [10, 0, 0], resolution=x), "resolution"),
    ],
    ids=["start", "goal", "waypoints", "t1_max", "ptp-t1", "margin", "q0", "q1", "v0", "v1", "a0",
         "segment-t1", "coefficients-t1", "to_pwm", "fit", "line-goal", "resolution"],
)
def test_non_finite_values_are_refused_by_name(call, name, bad):
    """NaN and ±inf anywhere give an InvalidInputError naming the argument and saying 'finite'."""
    with pytest.raises(ml.InvalidInputError, match=rf"^{name} must be finite.*got -?(nan|inf)"):
        call(bad)


def test_non_finite_continuous_t1_is_refused():
    """A NaN among per-segment travel times is refused by name."""
    with pytest.raises(ml.InvalidInputError, match=r"t1 must be finite.*nan"):
        ml.continuous_ptp([[0], [10], [20]], t1=[0.1, NAN])


# ---- travel times ------------------------------------------------------------------------
@pytest.mark.parametrize("t1", [0, -1, -0.0, -1e-12])
def test_non_positive_t1_is_refused(t1):
    """t1 <= 0 is refused everywhere: a move needs time to happen."""
    for call in (lambda: move(t1=t1), lambda: ml.cubic(0, 10, 0, 0, t1), lambda: ml.quintic(0, 10, 0, 0, 0, 0, t1)):
        with pytest.raises(ml.InvalidInputError, match="t1 must be a positive time in seconds"):
            call()


def test_non_positive_segment_t1_is_refused():
    """A negative time for one segment of a continuous move names the segment."""
    with pytest.raises(ml.InvalidInputError, match="t1 for segment 2 must be a positive time"):
        ml.continuous_ptp([[0], [10], [20]], t1=[0.1, -5])


def test_t1_above_t1_max_is_a_travel_time_error_about_v_min():
    """Asking for longer than t1,max says the shortest joint would fall below v_min."""
    limit = ml.t1_max(START, GOAL)
    with pytest.raises(ml.TravelTimeError, match=r"longer than t1,max = 0\.6524 s.*below v_min"):
        move(t1=limit * 1.01)


def test_continuous_t1_above_t1_max_is_a_travel_time_error():
    """Too long a total or per-segment time for a continuous move names the limit and v_min."""
    with pytest.raises(ml.TravelTimeError, match=r"sum of the segments' t1,max.*below v_min"):
        ml.continuous_ptp([[0], [10], [20]], t1=5)
    with pytest.raises(ml.TravelTimeError, match=r"segment 2 is longer than its t1,max.*below v_min"):
        ml.continuous_ptp([[0], [10], [20]], t1=[0.1, 5])


def test_t1_list_of_wrong_length_is_refused():
    """One time per segment must mean as many times as segments."""
    with pytest.raises(ml.InvalidInputError, match=r"one total time or one time per segment \(2\), got 3"):
        ml.continuous_ptp([[0], [10], [20]], t1=[0.1, 0.1, 0.1])
    with pytest.raises(ml.InvalidInputError, match="t1 must be one travel time for all joints"):
        ml.cubic(0, 10, 0, 0, [1, 2])


# ---- nothing moves -------------------------------------------------------------------------
@pytest.mark.parametrize("goal", [[1, 2, 3], [1.5, 2.5, 3.9]], ids=["same", "all-below-1-degree"])
def test_a_move_where_no_joint_moves_is_no_motion(goal):
    """Start == goal (or every joint below 1°) raises NoMotionError, in ptp and in t1_max."""
    with pytest.raises(ml.NoMotionError, match="no joint moves at least 1°"):
        ml.ptp([1, 2, 3], goal)
    with pytest.raises(ml.NoMotionError, match="no joint moves at least 1°"):
        ml.t1_max([1, 2, 3], goal)


def test_a_repeated_waypoint_is_no_motion_naming_the_segment():
    """A continuous move with a repeated point says which segment does not move."""
    with pytest.raises(ml.NoMotionError, match=r"segment 2 \(point 2 to point 3\)"):
        ml.continuous_ptp([[0, 0], [10, 10], [10, 10]])


@pytest.mark.parametrize("min_step", [0, -1])
def test_non_positive_min_step_is_refused(min_step):
    """min_step <= 0 is refused by ptp and by t1_max alike (t1_max must not return 0 s)."""
    with pytest.raises(ml.InvalidInputError, match="min_step must be a positive angle"):
        ml.ptp([0, 0], [0, 10], min_step=min_step)
    with pytest.raises(ml.InvalidInputError, match="min_step must be a positive angle"):
        ml.t1_max([0, 0], [0, 10], min_step=min_step)


# ---- line_points ---------------------------------------------------------------------------
@pytest.mark.parametrize("resolution", [0, -1, -0.5])
def test_line_resolution_must_be_positive(resolution):
    """A resolution of 0 mm or less is refused."""
    with pytest.raises(ml.InvalidInputError, match="resolution must be a positive length in millimetres"):
        ml.line_points([0, 0, 0], [10, 0, 0], resolution=resolution)


def test_line_resolution_longer_than_the_line_is_refused():
    """A resolution above the line's length says how long the line is."""
    with pytest.raises(ml.InvalidInputError, match=r"resolution = 11 mm is longer than the line itself \(10 mm\)"):
        ml.line_points([0, 0, 0], [10, 0, 0], resolution=11)


def test_line_with_equal_ends_is_no_motion():
    """start == goal has no line to sample."""
    with pytest.raises(ml.NoMotionError, match="start and goal are the same point"):
        ml.line_points([1, 2, 3], [1, 2, 3], resolution=1)


@pytest.mark.parametrize(
    "start, goal, match",
    [
        ([0, 0, 0, 0], [1, 1, 1, 1], "2-D or 3-D positions in mm, got 4 coordinates"),
        ([0], [1], "2-D or 3-D positions in mm, got 1 coordinates"),
        ([0, 0, 0], [1, 1], "goal has 2 values but 3 were expected"),
    ],
    ids=["4-D", "1-D", "mismatch"],
)
def test_line_coordinates_must_be_2d_or_3d(start, goal, match):
    """Points of the wrong dimension, or of different dimensions, are refused."""
    with pytest.raises(ml.InvalidInputError, match=match):
        ml.line_points(start, goal, n=3)


@pytest.mark.parametrize("kwargs", [{}, {"n": 3, "resolution": 1.0}], ids=["neither", "both"])
def test_line_needs_exactly_one_of_resolution_and_n(kwargs):
    """Both or neither of resolution and n is refused."""
    with pytest.raises(ml.InvalidInputError, match="exactly one of resolution .* and n"):
        ml.line_points([0, 0, 0], [10, 0, 0], **kwargs)


@pytest.mark.parametrize("n, match", [(0, "n must be at least 1"), (2.5, "n must be a whole number"),
                                      (True, "n must be a whole number")])
def test_line_count_must_be_a_whole_number(n, match):
    """n must be a whole number >= 1."""
    with pytest.raises(ml.InvalidInputError, match=match):
        ml.line_points([0, 0, 0], [10, 0, 0], n=n)


# ---- shapes --------------------------------------------------------------------------------
@pytest.mark.parametrize("waypoints, got", [([[0, 0, 0]], "got 1"), ([], "got 0"), ([[]], "got 1")])
def test_continuous_ptp_needs_two_waypoints(waypoints, got):
    """Fewer than two waypoints is refused, pointing at ptp() for a single move."""
    with pytest.raises(ml.InvalidInputError, match=rf"needs at least two points.*{got}.*ptp\(\)"):
        ml.continuous_ptp(waypoints)


@pytest.mark.parametrize(
    "start, goal, match",
    [
        ([0, 0], [1, 2, 3], "goal has 3 values but 2 were expected"),
        (np.zeros((2, 2, 2)), np.ones((2, 2, 2)), r"start must be a flat list .* shape \(2, 2, 2\)"),
        ([[0, 1], [2]], [0, 0], r"start must be a number or an array of numbers, got \[\[0, 1\], \[2\]\]"),
        ("0,0,0", [1, 2, 3], "start must be a number or an array of numbers, got the text '0,0,0'"),
        ([0, 0], "far", "goal must be a number or an array of numbers, got the text 'far'"),
        (["a", "b"], [1, 2], "start must be a number or an array of numbers"),
        ([], [], "start is empty"),
    ],
    ids=["lengths", "3-D", "ragged", "string", "string-goal", "list-of-words", "empty"],
)
def test_ptp_start_and_goal_shapes(start, goal, match):
    """Mismatched, 3-D, ragged, textual and empty joint vectors are refused by name."""
    with pytest.raises(ml.InvalidInputError, match=match):
        ml.ptp(start, goal)


@pytest.mark.parametrize(
    "waypoints, match",
    [
        (np.zeros((2, 2, 2)), r"waypoints must have shape \(points, joints\).*\(2, 2, 2\)"),
        ([[0, 1], [2]], "waypoints must be a number or an array of numbers"),
        ("0 10 20", "waypoints must be a number or an array of numbers, got the text"),
    ],
    ids=["3-D", "ragged", "string"],
)
def test_continuous_ptp_waypoint_shapes(waypoints, match):
    """3-D, ragged and textual waypoints are refused by name."""
    with pytest.raises(ml.InvalidInputError, match=match):
        ml.continuous_ptp(waypoints)


def test_profile_boundaries_must_fit_together():
    """Boundary values of different joint counts, or 2-D ones, are refused."""
    for call in (lambda: ml.cubic([0, 0], [1, 1, 1], 0, 0, 1),
                 lambda: ml.cubic_coefficients([0, 0], [1, 1, 1], 0, 0, 1)):
        with pytest.raises(ml.InvalidInputError, match=r"boundary values have .*\(q0 \(2,\), q1 \(3,\).*one value per joint"):
            call()
    with pytest.raises(ml.InvalidInputError, match=r"q0 must be one value per joint .* shape \(2, 2\)"):
        ml.quintic(np.zeros((2, 2)), 1, 0, 0, 0, 0, 1)


# ---- schedule arguments --------------------------------------------------------------------
@pytest.mark.parametrize(
    "slots, match",
    [(0, "slots must be at least 1, got 0"), (-3, "slots must be at least 1"),
     (2.5, "slots must be a whole number >= 1, got 2.5"), (True, "slots must be a whole number >= 1, got True"),
     (None, "slots must be a whole number"), ("10", "slots must be a whole number")],
    ids=["0", "negative", "2.5", "True", "None", "text"],
)
def test_slots_must_be_a_whole_number_of_at_least_one(slots, match):
    """slots < 1, fractional, boolean or textual slot counts are refused."""
    with pytest.raises(ml.InvalidInputError, match=match):
        ml.schedule(move(), slots=slots)


def test_unknown_sampling_is_refused_listing_the_choices():
    """An unknown sampling word lists the valid ones."""
    with pytest.raises(ml.InvalidInputError, match="sampling must be one of 'midpoint', 'start', 'end', got 'middle'"):
        ml.schedule(move(), sampling="middle")


def test_schedule_needs_a_trajectory():
    """schedule() of something else says it needs a Trajectory."""
    with pytest.raises(ml.InvalidInputError, match="needs a Trajectory"):
        ml.schedule([1, 2, 3])


# ---- choices -------------------------------------------------------------------------------
def test_unknown_profile_is_refused_listing_the_choices():
    """'cubical' is not a profile; the message lists the registered ones."""
    with pytest.raises(ml.InvalidInputError, match="profile must be one of 'cubic', 'quintic', 'trapezoid', .*cubical"):
        move(profile="cubical")
    with pytest.raises(ml.InvalidInputError, match="profile must be one of"):
        ml.continuous_ptp([[0], [10], [20]], profile="Quintic")


@pytest.mark.parametrize(
    "call",
    [lambda: move(servo="fast"), lambda: ml.servo_preset("fast"), lambda: ml.schedule(move(), servo="fast"),
     lambda: ml.t1_max([0], [10], servo="fast"), lambda: move(servo=["paper", "paper", "fast"])],
    ids=["ptp", "servo_preset", "schedule", "t1_max", "per-joint"],
)
def test_unknown_servo_preset_is_refused_listing_the_presets(call):
    """An unknown preset name lists 'paper' and 'morobot'."""
    with pytest.raises(ml.InvalidInputError, match="unknown servo preset 'fast': choose one of 'paper', 'morobot'"):
        call()


def test_wrong_number_of_servos_is_refused():
    """One servo per joint must mean as many servos as joints; None is not a servo."""
    with pytest.raises(ml.InvalidInputError, match=r"one per joint \(3\), got 2 item"):
        move(servo=["paper", "morobot"])
    with pytest.raises(ml.InvalidInputError, match="servo must be a Servo, a preset name"):
        move(servo=None)


@pytest.mark.parametrize("margin", [-0.1, 27.6, 100])
def test_boundary_margin_outside_zero_to_v_min_is_refused(margin):
    """boundary_margin below 0 or above v_min is refused, naming v_min."""
    with pytest.raises(ml.InvalidInputError, match=r"boundary_margin must lie between 0 and v_min = 27\.59 °/s"):
        move(boundary_margin=margin)


# ---- beyond the servo ----------------------------------------------------------------------
def test_a_plan_beyond_the_servo_names_the_joint_and_velocity():
    """A 100° move synchronised with a 1° move needs more than the servo's speed: the error names
    the joint, the velocity it would need, and the servo's limit."""
    with pytest.raises(ml.MotorLimitError, match=r"joint 1 would need \d+\.\d °/s .* reaches at most 903\.9 °/s") as info:
        ml.ptp([0, 0], [100, 1])
    assert "joint 2's 1° move" in str(info.value)


def test_a_plan_beyond_the_morobot_cap_names_the_joint():
    """The morobot preset's 140 °/s cap is enforced, naming the joint."""
    with pytest.raises(ml.MotorLimitError, match=r"joint 2 would need \d+\.\d °/s .* 'morobot' reaches at most 140\.0 °/s"):
        ml.ptp([0, 0], [1, 10], servo="morobot")


def test_a_schedule_beyond_an_override_servo_names_the_joint():
    """Scheduling a paper plan on the slower morobot servo names the joint and the velocity."""
    with pytest.raises(ml.MotorLimitError, match=r"joint 1 is commanded \d+\.\d °/s .* 'morobot''s 140\.0 °/s"):
        ml.schedule(ml.ptp([0, 0], [60, 10]), servo="morobot")


def test_to_pwm_beyond_v_max_names_the_velocity():
    """to_pwm of a velocity the servo cannot run names it and the limit."""
    with pytest.raises(ml.MotorLimitError, match=r"velocity -1000 °/s is beyond what servo 'paper' can run"):
        ml.PAPER.to_pwm([10.0, -1000.0])


# ---- servo calibration ---------------------------------------------------------------------
def test_fit_with_too_few_points_is_refused():
    """One PWM value per direction cannot define a line."""
    with pytest.raises(ml.InvalidInputError, match="two or more different PWM values"):
        ml.Servo.fit([8, -8], [27.0, -27.0])


def test_fit_of_dead_band_points_only_is_refused():
    """Measurements inside the dead band are dropped, leaving nothing to fit."""
    with pytest.raises(ml.InvalidInputError, match="no measurements for the"):
        ml.Servo.fit([1, 2, 3, -1, -2], [1.0, 2.0, 3.0, -1.0, -2.0])


def test_fit_with_mismatched_lengths_is_refused():
    """PWM and velocity lists of different lengths are refused with both counts."""
    with pytest.raises(ml.InvalidInputError, match="got 4 PWM values and 3 velocities"):
        ml.Servo.fit([8, 20, -8, -20], [27.0, 79.0, -27.0])


def test_fit_with_a_missing_direction_is_refused_unless_mirrored():
    """Only forward measurements: the error says which direction and suggests mirror=True."""
    pwm, vel = [8, 20, 40], [27.0, 79.0, 149.0]
    with pytest.raises(ml.InvalidInputError, match=r"no measurements for the reverse direction .*mirror=True"):
        ml.Servo.fit(pwm, vel)
    mirrored = ml.Servo.fit(pwm, vel, mirror=True)
    assert mirrored.reverse.slope == mirrored.forward.slope
    assert mirrored.reverse.intercept == -mirrored.forward.intercept


def test_fit_with_a_velocity_against_its_pwm_is_refused():
    """A positive velocity at a negative PWM is a sign mistake, and the message says so."""
    with pytest.raises(ml.InvalidInputError, match="PWM -8 -> 27 °/s runs against its PWM's sign"):
        ml.Servo.fit([8, 20, -8, -20], [27.0, 79.0, 27.0, -79.0])


@pytest.mark.parametrize("pwm, shown", [(300, "300"), ([10, -256], "-256")])
def test_to_velocity_beyond_255_is_refused(pwm, shown):
    """A PWM beyond ±255 is outside the servo's range."""
    with pytest.raises(ml.InvalidInputError, match=rf"PWM {shown} is outside the servo's range ±255"):
        ml.PAPER.to_velocity(pwm)


def test_servo_with_a_textual_v_min_is_refused():
    """Building a Servo by hand with v_min as text gives a morolab error, not a numpy TypeError."""
    with pytest.raises(ml.InvalidInputError, match="v_min must be a number.*got the text .27."):
        ml.Servo("hand-made", "27", ml.PwmLine(3.5, 9.0), ml.PwmLine(3.5, -9.0))


# ---- evaluating outside the move ------------------------------------------------------------
@pytest.mark.parametrize("t", [-0.1, 5.0, [0.0, 0.7]], ids=["before", "after", "array"])
def test_trajectory_at_outside_the_move_is_refused(t):
    """Trajectory.at outside [0, duration] says where the move runs."""
    with pytest.raises(ml.InvalidInputError, match=r"is outside the move, which runs from 0 to 0\.652"):
        move().at(t)


def test_segment_at_outside_the_segment_is_refused():
    """Segment.at outside [0, t1] says where the segment runs."""
    with pytest.raises(ml.InvalidInputError, match=r"t = 2 s is outside this segment, which runs from 0 to t1 = 1 s"):
        ml.cubic(0, 10, 0, 0, 1).at(2)


# ---- small moves ---------------------------------------------------------------------------
def test_half_a_degree_is_dropped_with_a_warning_and_gets_no_pwm():
    """A joint asked to move 0.5° warns (naming it) and holds: PWM 0 and velocity 0 in every
    slot, and the trajectory keeps it at its start."""
    with pytest.warns(ml.SmallMoveWarning, match=r"joint 2 would move only 0\.5°.*smallest step of 1°"):
        traj = ml.ptp([0, 10, 0], [40, 10.5, 20])
    sched = ml.schedule(traj, slots=10)
    assert sched.pwm[:, 1].tolist() == [0] * 10
    assert sched.velocity[:, 1].tolist() == [0.0] * 10
    assert np.all(sched.pwm[:, [0, 2]] != 0)
    assert traj.at(traj.duration).q[1] == 10.0


def test_dropped_small_move_is_carried_to_the_next_segment():
    """In a continuous move a dropped 0.5° is carried forward and warned about with its segment."""
    with pytest.warns(ml.SmallMoveWarning, match=r"joint 1 would move only 0\.5° in segment 1"):
        traj = ml.continuous_ptp([[0, 0], [0.5, 20], [2, 40]])
    assert traj.segments[0].q1[0] == 0.0 and traj.segments[1].q0[0] == 0.0
    assert traj.at(traj.duration).q[0] == pytest.approx(2.0)


# ---- error families ------------------------------------------------------------------------
def test_invalid_input_errors_are_value_errors():
    """InvalidInputError is both a MorolabError and a ValueError, so `except ValueError` works."""
    assert issubclass(ml.InvalidInputError, ml.MorolabError)
    assert issubclass(ml.InvalidInputError, ValueError)
    with pytest.raises(ValueError, match="t1 must be a positive time"):
        move(t1=-1)
    with pytest.raises(ValueError, match="profile must be one of"):
        move(profile="cubical")


def test_every_planning_error_is_a_morolab_error():
    """TravelTimeError, NoMotionError and MotorLimitError all derive from MorolabError."""
    for cls in (ml.TravelTimeError, ml.NoMotionError, ml.MotorLimitError, ml.InvalidInputError):
        assert issubclass(cls, ml.MorolabError)
    assert issubclass(ml.SmallMoveWarning, ml.MorolabWarning) and issubclass(ml.MorolabWarning, UserWarning)


def paper_example_pwm(slots: int) -> np.ndarray:
    """The paper example's PWM by hand: cubic with v0 = v1 = 25 °/s over t1,max = 18° / 27.59 °/s,
    sampled at slot midpoints, floored at v_min, through eq 17 (raised to PWM 8)."""
    dq, v_min, v_rest = np.array(GOAL), 27.59, 25.0
    t1 = dq.min() / v_min
    t = (np.arange(slots)[:, None] + 0.5) * t1 / slots
    c2 = (3 * dq - 3 * v_rest * t1) / t1**2
    c3 = (-2 * dq + 2 * v_rest * t1) / t1**3
    v = np.maximum(v_rest + 2 * c2 * t + 3 * c3 * t**2, v_min)
    return np.maximum(np.floor((v - 8.974) / 3.5096 + 0.5), 8).astype(int)


def test_good_input_raises_nothing_and_warns_nothing():
    """The paper's example plans and schedules cleanly (the errors above are not false alarms),
    and its PWM matches a hand computation from eq 3-6 and eq 17."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sched = ml.schedule(move(), slots=4)
    np.testing.assert_array_equal(sched.pwm, paper_example_pwm(4))
