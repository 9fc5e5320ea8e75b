"""The Smart Servo model: presets, conversions, the dead band and the calibration fit."""

import numpy as np
import pytest

import morolab as ml
from morolab.motor import PwmLine, Servo


def test_paper_preset_lines_mirror_each_other():
    s = ml.PAPER
    assert (s.forward.slope, s.forward.intercept) == (3.5096, 8.974)
    assert (s.reverse.slope, s.reverse.intercept) == (3.5096, -8.974)
    pwm = np.arange(8, 256)
    np.testing.assert_allclose(s.to_velocity(-pwm), -s.to_velocity(pwm))


def test_paper_preset_limits():
    assert ml.PAPER.pwm_min == 8 and ml.PAPER.pwm_max == 255
    assert ml.PAPER.v_max == pytest.approx(3.5096 * 255 + 8.974)


def test_morobot_preset_constants():
    s = ml.MOROBOT
    assert s.v_min == 25.58854
    # the library's formulas: PWM = (v + 12) / 4.6109 forward, (v - 9.1866) / 4.6109 reverse
    for v in (30.0, 80.0, 139.0):
        assert s.forward.pwm(v) == pytest.approx((v + 12) / 4.6109)
        assert s.reverse.pwm(-v) == pytest.approx((-v - 9.1866) / 4.6109)
    assert s.v_max == 140.0
    with pytest.raises(ml.MotorLimitError, match="140"):
        s.to_pwm(141)


def test_morobot_reverse_v_min_is_raised_out_of_the_dead_band():
    """The library's reverse formula puts -v_min at PWM -7.5; the model sends -8."""
    assert ml.MOROBOT.reverse.pwm(-25.58854) == pytest.approx(-7.54, abs=0.01)
    assert ml.MOROBOT.to_pwm(-25.58854) == -8


@pytest.mark.parametrize("servo", [ml.PAPER, ml.MOROBOT, Servo.paper(1)], ids=lambda s: s.name)
def test_every_speed_from_v_min_up_gets_pwm_8_or_more(servo):
    v = np.linspace(servo.v_min, servo.v_max, 5000)
    for sign in (1, -1):
        pwm = servo.to_pwm(sign * v)
        assert (np.abs(pwm) >= 8).all() and (np.sign(pwm) == sign).all()
        assert (np.diff(sign * pwm) >= 0).all(), "PWM must not fall as speed rises"


def test_slow_speeds_stay_in_the_dead_band_and_zero_is_zero():
    assert ml.PAPER.to_pwm(0.0) == 0
    assert ml.PAPER.to_pwm(20.0) == 3  # the line's answer: the motor would not move
    assert ml.PAPER.in_dead_band(ml.PAPER.to_pwm(20.0))
    assert not ml.PAPER.in_dead_band(0)
    assert ml.PAPER.to_velocity(7) == 0.0 and ml.PAPER.to_velocity(-7) == 0.0


def test_pwm_round_trip_above_the_floor():
    pwm = np.concatenate([np.arange(-255, -7), np.arange(8, 256)])
    assert (ml.PAPER.to_pwm(ml.PAPER.to_velocity(pwm)) == pwm).all()


def test_fit_recovers_a_known_line_per_direction():
    rng = np.random.default_rng(6)
    pwm = np.concatenate([np.arange(8, 100, 4), -np.arange(8, 100, 4)])
    v = np.where(pwm > 0, 3.2 * pwm + 11.0, 3.0 * pwm - 7.0) + rng.normal(0, 0.2, pwm.size)
    servo = Servo.fit(pwm, v, name="bench")
    assert servo.forward.slope == pytest.approx(3.2, abs=0.02)
    assert servo.forward.intercept == pytest.approx(11.0, abs=0.5)
    assert servo.reverse.slope == pytest.approx(3.0, abs=0.02)
    assert servo.reverse.intercept == pytest.approx(-7.0, abs=0.5)
    assert servo.forward.r2 > 0.999
    # no measurement at exactly ±8 given other than the line: v_min from the slowest direction's line at 8
    assert servo.v_min == pytest.approx(max(3.2 * 8 + 11, 3.0 * 8 + 7), abs=0.6)


def test_fit_ignores_the_dead_band_and_takes_v_min_from_pwm_8():
    pwm = [3, 5, 8, 8, 20, 40, -3, -8, -20, -40]
    v = [0, 0, 26.5, 27.5, 79, 149, 0, -26.0, -78, -150]
    servo = Servo.fit(pwm, v)
    assert servo.v_min == pytest.approx(27.0)  # the faster direction's mean at PWM 8
    without = Servo.fit([8, 8, 20, 40, -8, -20, -40], [26.5, 27.5, 79, 149, -26.0, -78, -150])
    assert servo.forward == without.forward and servo.reverse == without.reverse


def test_fit_mirror_fills_a_missing_direction():
    servo = Servo.fit([10, 20, 30], [44.1, 79.2, 114.3], mirror=True, v_min=27)
    assert servo.reverse.slope == servo.forward.slope
    assert servo.reverse.intercept == -servo.forward.intercept


def test_line_str_and_servo_repr_are_readable():
    assert str(PwmLine(3.5096, -8.974)) == "v = 3.5096·PWM - 8.974"
    assert "v_min=27.59 °/s" in repr(ml.PAPER) and "|v| <= 140 °/s" in repr(ml.MOROBOT)


def test_servo_plot_shows_the_model():
    fig = ml.PAPER.plot()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "PWM"
    model = [line for line in ax.get_lines() if line.get_label().startswith("model")][0]
    x, y = model.get_data()
    np.testing.assert_allclose(y, ml.PAPER.to_velocity(x))


def test_servo_preset_lookup():
    assert ml.servo_preset("paper") is ml.PAPER
    with pytest.raises(ml.InvalidInputError, match="unknown servo preset 'nema17'"):
        ml.servo_preset("nema17")
