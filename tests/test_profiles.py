"""Numeric profiles (eq 1-15): coefficients, evaluation and exact velocity peaks."""

import numpy as np
import pytest

import morolab as ml
from morolab.profiles import peak_speeds


def test_cubic_rest_to_rest_is_the_textbook_one():
    c = ml.cubic_coefficients(0, 90, 0, 0, 2.0)
    np.testing.assert_allclose(c, [0, 0, 3 * 90 / 4, -2 * 90 / 8])


def test_quintic_rest_to_rest_is_the_textbook_one():
    c = ml.quintic_coefficients(0, 1, 0, 0, 0, 0, 1.0)
    np.testing.assert_allclose(c, [0, 0, 0, 10, -15, 6])


def test_coefficients_broadcast_over_many_moves():
    q0 = np.zeros((4, 3))
    q1 = np.arange(12.0).reshape(4, 3) + 1
    c = ml.cubic_coefficients(q0, q1, 0, 0, np.array([[1.0], [2.0], [3.0], [4.0]]))
    assert c.shape == (4, 3, 4)
    np.testing.assert_allclose(c[2, 1], ml.cubic_coefficients(0, q1[2, 1], 0, 0, 3.0))


def test_evaluate_outer_and_elementwise():
    c = ml.cubic_coefficients([0, 0], [10, 20], 0, 0, 1.0)
    assert ml.evaluate(c, np.linspace(0, 1, 7)).shape == (7, 2)
    np.testing.assert_allclose(ml.evaluate(c, [1.0, 1.0], outer=False), [10, 20])
    with pytest.raises(ml.InvalidInputError, match="must broadcast"):
        ml.evaluate(c, [0.1, 0.2, 0.3], outer=False)


@pytest.mark.parametrize("derivative, expected", [(0, 5.0), (1, 15.0), (2, 0.0), (3, -120.0)])
def test_derivatives_of_a_cubic(derivative, expected):
    c = ml.cubic_coefficients(0, 10, 0, 0, 1.0)  # 30 t² - 20 t³
    assert ml.evaluate(c, 0.5, derivative) == pytest.approx(expected)


def test_cubic_jerk_is_constant_and_acceleration_jumps_at_the_ends():
    seg = ml.cubic(0, 10, 25, 25, 0.3)
    state = seg.at(np.linspace(0, 0.3, 9))
    np.testing.assert_allclose(state.jerk, state.jerk[0, 0])
    assert state.a[0, 0] != 0  # not zero at rest: the cubic's discontinuous acceleration


def test_peak_velocity_is_exact():
    rng = np.random.default_rng(11)
    for trial in range(200):
        c = rng.normal(size=(4, 6)) * rng.uniform(0.1, 100)
        if trial % 3 == 0:
            c[:, 4:] = 0  # cubics
        if trial % 5 == 0:
            c[1, 2:] = 0  # a constant velocity
        t1 = rng.uniform(0.1, 3)
        dense = np.abs(ml.evaluate(c, np.linspace(0, t1, 200_001), 1)).max(axis=0)
        peak = peak_speeds(c, t1)
        np.testing.assert_allclose(peak, dense, rtol=1e-6, err_msg=f"trial {trial}")
        assert (peak >= dense - 1e-9 * dense.max()).all()


def test_segment_repr_and_plot():
    seg = ml.quintic([0, 0], [10, 20], 0, 0, 0, 0, 1.0)
    assert repr(seg) == "Segment(quintic, 2 joints, t1 = 1 s, q0 = [0, 0]° -> q1 = [10, 20]°)"
    fig = seg.plot("q")
    assert fig.axes[0].get_ylabel() == "position [°]"


def test_segment_refuses_times_outside_it():
    with pytest.raises(ml.InvalidInputError, match="outside this segment"):
        ml.cubic(0, 10, 0, 0, 1.0).at(1.5)


def test_evaluate_refuses_a_boolean_derivative():
    with pytest.raises(ml.InvalidInputError, match="derivative must be 0, 1, 2 or 3"):
        ml.evaluate([1.0, 2.0], 0.5, derivative=True)
