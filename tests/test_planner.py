"""Planner rules (section 4.3): synchronisation, the floor, via points, schedules, plots."""

import warnings

import numpy as np
import pytest

import morolab as ml


def test_ptp_synchronises_every_joint():
    move = ml.ptp([0, 0, 0], [53, -18, 30])
    end = move.at(move.duration)
    np.testing.assert_allclose(end.q, [53, -18, 30], atol=1e-9)
    # every joint leaves and arrives at v_min - margin in its own direction
    np.testing.assert_allclose(move.segments[0].v0, [25, -25, 25])
    np.testing.assert_allclose(move.segments[0].v1, [25, -25, 25])


def test_a_joint_that_does_not_move_gets_no_pwm():
    move = ml.ptp([0, 10, 0], [53, 10, 30])
    sched = ml.schedule(move, 10)
    assert (sched.pwm[:, 1] == 0).all() and (sched.velocity[:, 1] == 0).all()
    np.testing.assert_allclose(move.sample(50).q[:, 1], 10)
    assert move.moving.tolist() == [[True, False, True]]


def test_a_move_below_one_degree_is_dropped_with_a_warning():
    with pytest.warns(ml.SmallMoveWarning, match=r"joint 2 would move only 0.4°.*holds at 10°"):
        move = ml.ptp([0, 10, 0], [53, 10.4, 30])
    assert move.at(move.duration).q[1] == pytest.approx(10)
    assert move.notes and "joint 2" in move.notes[0]
    assert (ml.schedule(move).pwm[:, 1] == 0).all()


def test_exactly_one_degree_moves():
    move = ml.ptp([0], [1])
    assert move.moving.all() and move.duration == pytest.approx(1 / 27.59)


def test_shorter_t1_is_accepted_longer_is_refused():
    limit = ml.t1_max([0, 0], [40, 20])
    assert ml.ptp([0, 0], [40, 20], t1=limit / 2).duration == pytest.approx(limit / 2)
    assert ml.ptp([0, 0], [40, 20], t1=limit).duration == pytest.approx(limit)
    with pytest.raises(ml.TravelTimeError, match=r"fall below v_min"):
        ml.ptp([0, 0], [40, 20], t1=limit * 1.01)


def test_shorter_t1_raises_every_speed():
    slow = ml.schedule(ml.ptp([0, 0], [40, 20]), 10)
    fast = ml.schedule(ml.ptp([0, 0], [40, 20], t1=0.5), 10)
    assert (np.abs(fast.velocity) >= np.abs(slow.velocity) - 1e-9).all()


def test_per_joint_servos_set_the_time_with_their_own_v_min():
    servos = [ml.Servo.paper(1), ml.Servo.paper(2), ml.Servo.paper(3)]
    move = ml.ptp([0, 0, 0], [26, 27.37, 100], servo=servos)
    assert move.duration == pytest.approx(1.0)
    assert ml.t1_max([0, 0, 0], [26, 27.37, 100], servo=servos) == pytest.approx(1.0)


def test_boundary_margin_sets_the_start_and_stop_speed():
    move = ml.ptp([0, 0], [30, -20], boundary_margin=0)
    np.testing.assert_allclose(move.segments[0].v0, [27.59, -27.59])
    # with margin 0 the shortest joint runs exactly at v_min all the way
    np.testing.assert_allclose(move.sample(50).v[:, 1], -27.59)
    rest = ml.ptp([0], [30], boundary_margin=27.59)
    assert rest.segments[0].v0[0] == 0.0  # the zero end speeds of the paper's Fig. 7


def test_floor_raises_slow_slots_and_says_so():
    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10)
    raised = sched.raised
    assert raised[:, 1].any(), "joint 2 starts below v_min and must be lifted"
    np.testing.assert_allclose(sched.velocity[raised], 27.59)
    assert (sched.planned[raised] < 27.59).all()
    assert not raised[:, 0].any()


def test_sampling_end_is_the_published_librarys_t():
    move = ml.ptp([0], [20])
    sched = ml.schedule(move, 10, sampling="end")
    np.testing.assert_allclose(sched.sample_t, move.duration * np.arange(1, 11) / 10)


def test_schedule_commands_end_with_a_stop():
    sched = ml.schedule(ml.ptp([0, 0], [30, 20]), 3)
    commands = list(sched.commands())
    assert len(commands) == 4
    assert commands[-1][0] == pytest.approx(sched.duration)
    assert (commands[-1][1] == 0).all()
    np.testing.assert_allclose(sched.slot_duration, sched.duration / 3)


def test_continuous_ptp_passes_through_and_stops_to_reverse():
    pts = [[0, 0], [30, 20], [60, 10]]
    move = ml.continuous_ptp(pts)
    s0, s1 = move.segments
    d0 = (30 - 0) / s0.t1
    d1 = (60 - 30) / s1.t1
    assert s0.v1[0] == pytest.approx(0.5 * (d0 + d1)) == s1.v0[0]  # eq 18, same direction
    assert s0.v1[1] == pytest.approx(25) and s1.v0[1] == pytest.approx(-25)  # reversal: rest speed
    np.testing.assert_allclose(move.waypoints, pts)
    np.testing.assert_allclose(move.durations, [20 / 27.59, 10 / 27.59])
    # position is continuous across the via point
    eps = 1e-9
    np.testing.assert_allclose(move.at(s0.t1 - eps).q, move.at(s0.t1 + eps).q, atol=1e-6)


def test_continuous_total_t1_scales_segments_in_proportion():
    pts = [[0, 0], [30, 20], [60, 10]]
    free = ml.continuous_ptp(pts)
    half = ml.continuous_ptp(pts, t1=free.duration / 2)
    np.testing.assert_allclose(half.durations, free.durations / 2)
    per = ml.continuous_ptp(pts, t1=[0.5, 0.3])
    np.testing.assert_allclose(per.durations, [0.5, 0.3])
    with pytest.raises(ml.TravelTimeError, match="segment 2"):
        ml.continuous_ptp(pts, t1=[0.5, 0.5])


def test_small_moves_are_carried_into_the_next_segment():
    pts = [[0, 0], [20, 0.6], [40, 1.2]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        move = ml.continuous_ptp(pts)
    assert any("segment 1" in str(w.message) for w in caught)
    assert move.moving[:, 1].tolist() == [False, True]
    np.testing.assert_allclose(move.waypoints[:, 1], [0, 0, 1.2])


def test_repeated_point_is_refused():
    with pytest.raises(ml.NoMotionError, match="segment 2"):
        ml.continuous_ptp([[0, 0], [20, 10], [20, 10], [30, 0]])


def test_quintic_ptp_has_zero_end_accelerations():
    move = ml.ptp([0, 0], [40, 20], profile="quintic")
    np.testing.assert_allclose(move.at([0, move.duration]).a, 0, atol=1e-9)


def test_trajectory_at_is_vectorised_and_piecewise():
    move = ml.continuous_ptp([[0], [30], [10]])
    t = np.linspace(0, move.duration, 11)
    state = move.at(t)
    assert state.q.shape == (11, 1)
    for ti, qi in zip(t, state.q[:, 0]):
        i = min(np.searchsorted(move.breaks, ti, side="right") - 1, 1)
        local = ti - move.breaks[i]
        assert qi == pytest.approx(move.segments[i].at(local).q[0])


def test_reprs_are_readable():
    move = ml.ptp([0, 0, 0], [53, 18, 30])
    assert repr(move).startswith("Trajectory(cubic, 3 joints, 1 segment, 0.6524 s")
    assert repr(ml.schedule(move, 10)).startswith("Schedule(1 segment x 10 slots, 3 joints")
    assert repr(move.segments[0]).startswith("Segment(cubic, 3 joints, t1 = 0.6524 s")


def test_trajectory_plot_draws_every_joint():
    move = ml.ptp([0, 0, 0], [53, 18, 30])
    fig = move.plot("qv")
    assert len(fig.axes) == 2
    v_lines = fig.axes[1].get_lines()
    assert len(v_lines) == 3
    t, v = v_lines[0].get_data()
    np.testing.assert_allclose(v, move.at(t).v[:, 0])


def test_schedule_plot_draws_the_commands():
    move = ml.ptp([0, 0], [30, 20])
    sched = ml.schedule(move, 8)
    fig = sched.plot(move)
    ax_v, ax_p = fig.axes
    steps = [line for line in ax_p.get_lines() if line.get_label() == "joint 1"][0]
    assert list(steps.get_ydata()[:-1]) == sched.pwm[:, 0].tolist()


def test_line_plot_has_every_point():
    fig = ml.line_points([4, 5, 2], [10, 20, 5], n=8).plot()
    ax = fig.axes[0]
    assert ax.get_zlabel() == "z [mm]"
    assert sum(len(c.get_offsets()) for c in ax.collections) == 9


def test_equal_but_distinct_servo_objects_all_get_pwm():
    servos = [ml.Servo.paper(), ml.Servo.paper(), ml.Servo.paper(1)]
    sched = ml.schedule(ml.ptp([0, 0, 0], [30, 40, 50], servo=servos), 5)
    assert (np.abs(sched.pwm) >= 8).all()
    for j in range(3):
        np.testing.assert_array_equal(sched.pwm[:, j], servos[j].to_pwm(sched.velocity[:, j]))


def test_a_joint_space_move_can_be_put_on_a_robot():
    move = ml.ptp([0, 0, 0], [53, 18, 30]).on("rrr-scara")
    np.testing.assert_allclose(move.tcp(move.duration), ml.robot("rrr-scara").fk([53, 18, 30]), atol=1e-9)
    with pytest.raises(ml.UnreachableError, match="joint 2 would be 120°"):
        ml.ptp([0, 0, 0], [0, 120, 0]).on("rrr-scara")
    with pytest.raises(ml.InvalidInputError, match=r"use trajectory.on\(robot\)"):
        ml.ptp([0, 0, 0], [53, 18, 30]).tcp(0.0)


def test_default_backend_reads_the_environment(monkeypatch):
    monkeypatch.setenv("MOROLAB_BACKEND", "sim")
    assert isinstance(ml.default_backend("rrr-scara"), ml.SimBackend)
    monkeypatch.setenv("MOROLAB_TEST", "1")
    with pytest.raises(ml.MorolabError, match="off limits"):
        ml.default_backend("rrr-scara", "serial")
    with pytest.raises(ml.InvalidInputError, match="unknown backend 'usb'"):
        ml.default_backend("rrr-scara", "usb")
