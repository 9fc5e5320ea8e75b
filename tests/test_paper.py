"""The paper's own numbers (Holzgethan et al. 2023), reproduced by the planner."""

import numpy as np
import pytest

import morolab as ml


# ---- Fig. 5: 10°, t1 = 0.3 s, v0 = v1 = 25 °/s, cubic --------------------------------------
def test_fig5_cubic_coefficients():
    """Eq 3-6 for the Fig. 5 move, worked out by hand from the paper's formulas."""
    c = ml.cubic_coefficients(0, 10, 25, 25, 0.3)
    c2 = (3 * 10 - (2 * 25 + 25) * 0.3) / 0.3**2  # 83.33
    c3 = (-2 * 10 + (25 + 25) * 0.3) / 0.3**3  # -185.19
    np.testing.assert_allclose(c, [0, 25, c2, c3], rtol=1e-12)
    np.testing.assert_allclose(c[2:], [83.333333, -185.185185], rtol=1e-6)


@pytest.mark.parametrize("sampling, offset", [("midpoint", 0.5), ("start", 0.0), ("end", 1.0)])
def test_fig5_velocity_at_slot_times(sampling, offset):
    """The dots of Fig. 5: eq 2 evaluated at the slot times, then the floor (at least v_min)."""
    k = 10
    sched = ml.schedule(ml.ptp([0], [10], t1=0.3), slots=k, sampling=sampling)
    t = (np.arange(k) + offset) * 0.3 / k
    c = ml.cubic_coefficients(0, 10, 25, 25, 0.3)
    expected = c[1] + 2 * c[2] * t + 3 * c[3] * t**2  # eq 2
    np.testing.assert_allclose(sched.sample_t, t, atol=1e-12)
    np.testing.assert_allclose(sched.planned[:, 0], expected, rtol=1e-12, err_msg="eq 2 at the slot times")
    np.testing.assert_allclose(sched.velocity[:, 0], np.maximum(expected, 27.59), rtol=1e-12)
    np.testing.assert_allclose(sched.t, np.arange(k) * 0.03, atol=1e-12, err_msg="slots start every t1/k")
    # the start and end of the profile are the boundary speed, 25 °/s, below v_min by design
    assert sched.raised[:, 0].tolist() == (expected < 27.59).tolist()


def test_fig5_boundary_velocity_is_slightly_below_v_min():
    """Fig. 5's v0 = v1 = 25 °/s is the default: v_min 27.59 minus the default margin."""
    move = ml.ptp([0], [10], t1=0.3)
    assert move.segments[0].v0[0] == pytest.approx(25.0)
    assert move.segments[0].v1[0] == pytest.approx(25.0)


# ---- Table 1 and eq 16 ---------------------------------------------------------------------
@pytest.mark.parametrize("motor", [1, 2, 3])
def test_table1_velocity_is_50_degrees_over_the_mean_time(motor):
    """Table 1: velocity = 50° / mean time (the paper's printed values, to its rounding)."""
    row = ml.TABLE_1[motor]
    assert 50 / (row["time_ms"] / 1000) == pytest.approx(row["velocity"], abs=0.015)
    assert ml.Servo.paper(motor).v_min == row["velocity"]


def test_paper_v_min_is_the_fastest_motor():
    assert ml.PAPER.v_min == max(r["velocity"] for r in ml.TABLE_1.values()) == 27.59


def test_eq16_full_range_of_joint_1():
    """200° at 27.59 °/s = 7.25 s (section 4.1)."""
    assert ml.t1_max([-100], [100]) == pytest.approx(200 / 27.59)
    assert round(ml.t1_max([-100], [100]), 2) == 7.25


def test_eq16_smallest_move():
    """1° at 27.59 °/s = 36 ms (section 4.1)."""
    assert ml.t1_max([0], [1]) == pytest.approx(1 / 27.59)
    assert round(ml.t1_max([0], [1]), 3) == 0.036


def test_eq16_uses_the_smallest_moving_joint():
    assert ml.t1_max([0, 0, 0], [53, 18, 30]) == pytest.approx(18 / 27.59)
    assert ml.t1_max([0, 0, 0], [53, -18, 30]) == pytest.approx(18 / 27.59)
    # a joint that stays put does not set the time
    assert ml.t1_max([0, 5, 0], [53, 5, 30]) == pytest.approx(30 / 27.59)


def test_section_433_five_degrees_in_36_ms_needs_139_deg_per_s():
    """Section 4.3.3: synchronised to a 1° neighbour, a 5° joint averages about 139 °/s."""
    move = ml.ptp([0, 0], [1, 5])
    average = 5 / move.duration
    assert average == pytest.approx(5 * 27.59)  # 137.95: the paper rounds 36 ms first
    assert 5 / 0.036 == pytest.approx(139, abs=0.2)


# ---- Eq 17 and the dead band ---------------------------------------------------------------
def test_eq17_pwm_from_velocity():
    """x = (y - 8.974) / 3.5096, rounded to the whole PWM the servo takes."""
    for v in (50.0, 100.0, 200.0, 500.0):
        x = (v - 8.974) / 3.5096
        assert ml.PAPER.forward.pwm(v) == pytest.approx(x)
        assert ml.PAPER.to_pwm(v) == round(x)
        assert ml.PAPER.to_pwm(-v) == -round(x)


def test_eq17_disagrees_with_table1_and_the_model_reconciles():
    """Eq 17 puts v_min at PWM 5.3, inside the dead band; the model commands PWM 8."""
    assert ml.PAPER.forward.pwm(27.59) == pytest.approx(5.304, abs=1e-3)
    assert ml.PAPER.to_pwm(27.59) == 8
    assert ml.PAPER.to_pwm(-27.59) == -8
    assert ml.PAPER.forward.velocity(8) == pytest.approx(37.05, abs=0.01)
    # between v_min and the line's speed at PWM 8, the command stays at PWM 8
    speeds = np.linspace(27.59, 37.05, 50)
    assert (ml.PAPER.to_pwm(speeds) == 8).all()


# ---- Fig. 9 and Fig. 10: points on a line --------------------------------------------------
def test_fig9_line_with_eight_points():
    """Eq 20-21: from (4, 5, 2) to (10, 20, 5) with n = 8."""
    path = ml.line_points([4, 5, 2], [10, 20, 5], n=8)
    assert path.n == 8 and path.points.shape == (9, 3)
    a, m = np.array([4, 5, 2]), np.array([6, 15, 3])
    for i, p in enumerate(path.points):
        np.testing.assert_allclose(p, a + (i / 8) * m, err_msg=f"point {i}")
    np.testing.assert_allclose(path.points[0], [4, 5, 2])
    np.testing.assert_allclose(path.points[-1], [10, 20, 5])
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    np.testing.assert_allclose(steps, np.sqrt(270) / 8)


def test_fig10_line_of_123_76_mm_at_5_mm_gives_24_points():
    """Eq 22: 123.76 mm / 5 mm = 24.75, rounded down to 24 points."""
    start = np.array([150.0, -60.0, 0.0])
    direction = np.array([0.6, 0.8, 0.0])
    path = ml.line_points(start, start + 123.76 * direction, resolution=5)
    assert path.length == pytest.approx(123.76)
    assert path.n == 24
    assert path.spacing == pytest.approx(123.76 / 24)
    assert path.spacing >= 5


# ---- Fig. 12: cubic against quintic on the same synchronised move --------------------------
def test_fig12_quintic_peak_above_cubic_by_about_120_to_100():
    """Joint 2 moves 18° (the shortest, near v_min), joint 1 moves 53°."""
    cubic = ml.ptp([0, 0, 0], [53, 18, 30], profile="cubic")
    quintic = ml.ptp([0, 0, 0], [53, 18, 30], profile="quintic")
    assert cubic.duration == quintic.duration == pytest.approx(18 / 27.59)
    peak_c, peak_q = cubic.peak_velocity()[0], quintic.peak_velocity()[0]
    assert peak_c == pytest.approx(100, abs=12), "paper: about 100 °/s with cubic"
    assert peak_q == pytest.approx(120, abs=12), "paper: about 120 °/s with quintic"
    assert peak_q / peak_c == pytest.approx(120 / 100, abs=0.05)
    # joint 2 stays close to the minimum velocity and reaches exactly 18°
    for move in (cubic, quintic):
        v2 = move.sample(200).v[:, 1]
        assert v2.min() >= 25 - 1e-9 and v2.max() <= 27.59 + 3
        assert move.at(move.duration).q[1] == pytest.approx(18)


# ---- Fig. 7 / eq 18-19: via velocities ------------------------------------------------------
def test_eq18_zero_on_reversal_mean_slope_otherwise():
    q = np.array([[0.0], [20.0], [40.0], [10.0]])
    t = np.array([0.0, 1.5, 2.5, 4.0])
    v = ml.via_velocities(q, t)[:, 0]
    d = np.diff(q[:, 0]) / np.diff(t)
    assert v[1] == pytest.approx(0.5 * (d[0] + d[1]))
    assert v[2] == 0.0
    assert v[0] == v[-1] == 0.0
