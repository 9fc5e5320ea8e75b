"""Self-calibration learns each joint's dead band on every motor of the perturbed ensemble, and a
dead band believed too low (the harmful mistake: the moves would send a PWM that does not turn the
motor) is found out by the probe that ends it.

Two causes of a wrong dead band were found on the ensemble, each with a test here:
- the prior could not hold the motor: the reverse gain was doubted as 1 +- 0.3 on its own, while a
  perturbed motor slow forward (gain 0.74) and slower still in reverse (x 0.79) reverses at 0.58
  (the belief learnt dead band 6 for 8 instead); it is now doubted relative to the forward gain;
- a slower, later start at a dead band one or two too low fits the staircase's few readings as
  well as the true one: the probe (calibration.probe_dead_bands) holds the believed dead band from
  rest and rules it out when the joint stands still.
Before both, 13 of 300 joint calibrations (10 perturbed sets, 10 seeds) learnt a wrong dead band,
2 of them too low; after, none.
"""

import numpy as np
import pytest

import morolab as ml
from morolab.control import PRIOR, MotorBelief
from morolab.control import calibration
from morolab.sim.servo import NOMINAL


def _support(name):
    nominal, spread = PRIOR[name]
    return nominal * (1 - spread), nominal * (1 + spread)


@pytest.mark.parametrize("index", range(20))
def test_the_prior_holds_every_motor_of_the_perturbed_ensemble(index):
    for s in ml.sim.perturbed_servo_set(index):
        for name, truth in (("gain_forward", s.gain), ("tau_driver", s.tau_driver), ("tau_rotor", s.tau_rotor),
                            ("tau_coast", s.tau_coast), ("coast_decel", s.coast_decel)):
            low, high = _support(name)
            assert low <= truth <= high, (index, name, truth, (low, high))
        # the reverse gain is doubted relative to the guess's own forward gain (PRIOR)
        nominal, spread = PRIOR["gain_reverse"]
        ratio = (s.gain * s.reverse_gain) / s.gain / (nominal / PRIOR["gain_forward"][0])
        assert 1 - spread <= ratio <= 1 + spread, (index, ratio)
        low, high = (round(PRIOR["pwm_min"][0] * (1 + k * PRIOR["pwm_min"][1])) for k in (-1, 1))
        assert low <= s.pwm_min <= high, (index, s.pwm_min)


def test_a_prior_guess_reverses_relative_to_its_own_forward_gain():
    b = MotorBelief.start([0, 0, 0], v_min=27.59, slope=3.5096, intercept=8.974, particles=2000, seed=1)
    forward, reverse = b.samples("gain_forward"), b.samples("gain_reverse")
    ratio = reverse / forward / (PRIOR["gain_reverse"][0] / PRIOR["gain_forward"][0])
    spread = PRIOR["gain_reverse"][1]
    assert ratio.min() >= 1 - spread - 1e-12 and ratio.max() <= 1 + spread + 1e-12
    assert reverse.min() < 0.6 * NOMINAL.gain * NOMINAL.reverse_gain  # a slow motor slower in reverse is held
    assert np.corrcoef(forward.ravel(), reverse.ravel())[0, 1] > 0.5


@pytest.mark.parametrize("index", range(10))
def test_self_calibration_learns_every_dead_band_of_the_perturbed_ensemble(index):
    servos = ml.sim.perturbed_servo_set(index)
    sim = ml.SimBackend("rrr-scara", servos=servos, seed=index)  # the default (noisy) readout
    belief = ml.OnBoardLoop(seed=index).learn(sim, np.zeros(3))
    assert belief.pwm_min().tolist() == [s.pwm_min for s in servos]
    forward = belief.parameter("gain_forward") / np.array([s.gain for s in servos])
    reverse = belief.parameter("gain_reverse") / np.array([s.gain * s.reverse_gain for s in servos])
    assert np.abs(np.concatenate([forward, reverse]) - 1).max() < 0.25, (forward, reverse)


def _believing(dead_band: int, pwm_min_true: int, joints: int = 3):
    """A simulator of motors with dead band ``pwm_min_true`` and a belief sure it is ``dead_band``."""
    sim = ml.SimBackend("rrr-scara", servos=ml.servo_set(joints, pwm_min=pwm_min_true), seed=0)
    sim.reset([0.0] * joints)
    belief = MotorBelief.start(sim.angles(), v_min=27.59, slope=3.5096, intercept=8.974, particles=60)
    belief.cloud.servos.pwm_min[:] = dead_band
    belief.cloud.stepper.retune(slice(None))
    return sim, belief


def test_the_probe_finds_a_dead_band_believed_too_low_and_keeps_the_true_one():
    sim, belief = _believing(7, 9)
    belief.cloud.servos.pwm_min[1] = 9  # joint 2 believed right
    belief.cloud.stepper.retune(slice(None))
    start = sim.now()
    calibration.probe_dead_bands(sim, belief, np.ones(3), ml.PAPER)
    assert belief.pwm_min().tolist() == [9, 9, 9]
    assert sim.now() - start < 3 * sum(calibration.PROBE) + 0.5  # three holds: at 7, 8 and 9
    assert belief.samples("pwm_min").min() == 9


def test_the_probe_leaves_a_dead_band_believed_too_high_alone():
    sim, belief = _believing(10, 8)  # (a PWM of 10 turns a motor whose dead band is 8)
    calibration.probe_dead_bands(sim, belief, -np.ones(3), ml.PAPER)
    assert belief.pwm_min().tolist() == [10, 10, 10]


def test_a_joint_that_never_turns_is_a_calibration_error_that_says_what_to_check():
    sim, belief = _believing(9, 40)  # no PWM the prior allows turns these motors
    with pytest.raises(ml.CalibrationError, match=r"joint 1 did not turn at PWM 10.*free the joint"):
        calibration.probe_dead_bands(sim, belief, np.ones(3), ml.PAPER)


def test_ruling_out_dead_bands_moves_the_weight_to_the_ones_left():
    b = MotorBelief.start([0, 0, 0], v_min=27.59, slope=3.5096, intercept=8.974, particles=300, seed=2)
    before = b.samples("pwm_min")[1].copy()
    b.rule_out_dead_bands(1, 8)
    assert b.samples("pwm_min")[1].min() == 9 and before.min() < 9
    assert b.weights[1].sum() == pytest.approx(1.0)
    assert b.pwm_min()[1] >= 9 and b.samples("pwm_min")[0].min() < 9  # joint 1 untouched
