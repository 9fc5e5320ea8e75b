"""The sympy derivation (morolab.symbolic) against the paper's equations and the numeric code."""

import numpy as np
import pytest
import sympy as sp

import morolab as ml
from morolab import symbolic


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_derived_coefficients_equal_the_papers_equations(profile):
    """Eq 3-6 and 10-15 (with q0 for the paper's θ0) follow from the boundary conditions."""
    derived = symbolic.coefficients(profile)
    printed = symbolic.paper_coefficients(profile)
    assert list(derived) == [f"c{k}" for k in range(symbolic.order(profile) + 1)]
    for name in derived:
        assert sp.simplify(derived[name] - printed[name]) == 0, f"{profile} {name}"


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_derived_coefficients_satisfy_the_boundary_conditions(profile):
    c = symbolic.coefficients(profile)
    subs = {sp.Symbol(k, real=True): v for k, v in c.items()}
    for condition in symbolic.boundary_conditions(profile):
        assert sp.simplify(condition.lhs.subs(subs) - condition.rhs) == 0


def test_paper_eq3_prints_theta0_for_q0():
    """c0 is the start angle: the θ0 of eq 3 and eq 10 can only mean q0."""
    assert symbolic.coefficients("cubic")["c0"] == symbolic.q0
    assert symbolic.coefficients("quintic")["c0"] == symbolic.q0


def test_symbolic_equals_numeric_on_random_values():
    rng = np.random.default_rng(20231)
    n = 500
    q0, q1 = rng.uniform(-180, 180, (2, n))
    v0, v1 = rng.uniform(-200, 200, (2, n))
    a0, a1 = rng.uniform(-2000, 2000, (2, n))
    t1 = rng.uniform(0.01, 10, n)
    np.testing.assert_allclose(
        symbolic.numeric("cubic")(q0, q1, v0, v1, t1),
        ml.cubic_coefficients(q0, q1, v0, v1, t1),
        rtol=1e-9,
        atol=1e-9,
        err_msg="sympy and numpy cubic coefficients differ",
    )
    np.testing.assert_allclose(
        symbolic.numeric("quintic")(q0, q1, v0, v1, a0, a1, t1),
        ml.quintic_coefficients(q0, q1, v0, v1, a0, a1, t1),
        rtol=1e-9,
        atol=1e-7,
        err_msg="sympy and numpy quintic coefficients differ",
    )


def test_polynomial_has_the_papers_form():
    c = symbolic.coefficient_symbols("cubic")
    assert sp.expand(symbolic.polynomial("cubic") - (c[0] + c[1] * symbolic.t + c[2] * symbolic.t**2 + c[3] * symbolic.t**3)) == 0


def test_unknown_profile_is_refused():
    with pytest.raises(ml.InvalidInputError, match="profile must be one of 'cubic', 'quintic'"):
        symbolic.coefficients("septic")
    with pytest.raises(ml.InvalidInputError, match="the trapezoid profile is not one polynomial.*trapezoid_phases"):
        symbolic.coefficients("trapezoid")


def test_the_closed_form_peak_factors_are_the_planners():
    """From rest to rest the cubic peaks at 3/2 of the mean speed, the quintic at 15/8, the
    trapezoid at its cruise factor: the numeric planner's peaks, with boundary speeds of 0."""
    factors = {"cubic": symbolic.peak_factor("cubic"), "quintic": symbolic.peak_factor("quintic")}
    assert factors == {"cubic": sp.Rational(3, 2), "quintic": sp.Rational(15, 8)}
    V = symbolic.trapezoid_phases()["V"].subs({symbolic.v0: 0, symbolic.v1: 0})
    assert sp.simplify(V * symbolic.t1 / (symbolic.q1 - symbolic.q0) - symbolic.cruise) == 0
    rest = dict(boundary_margin=ml.PAPER.v_min)  # start and stop at 0
    for name, factor in [*factors.items(), ("trapezoid", 1.5), (ml.profile("trapezoid", cruise=1.8), 1.8)]:
        move = ml.ptp([0, 0], [60, 20], profile=name, **rest)
        mean = np.array([60, 20]) / move.duration
        np.testing.assert_allclose(move.peak_velocity(), float(factor) * mean, rtol=1e-12, err_msg=str(name))


def _travel_moves(rng, n):
    """Moves in the travel frame: q1 > q0, boundary speeds along the way below the mean speed."""
    q0 = rng.uniform(-90, 90, n)
    q1 = q0 + rng.uniform(1, 120, n)
    t1 = rng.uniform(0.05, 3, n)
    mean = (q1 - q0) / t1
    v0, v1 = rng.uniform(0, 1, (2, n)) * mean
    return q0, q1, v0, v1, t1


def _symbolic(expr, **values):
    """A derived expression evaluated on arrays (NaN where it has no real value: moves outside its case)."""
    names = {str(s): s for s in expr.free_symbols}
    with np.errstate(invalid="ignore"):
        used = [k for k in values if k in names]
        return sp.lambdify([names[k] for k in used], expr, "numpy")(*(values[k] for k in used))


def test_the_trapezoids_phase_times_are_the_planners():
    """V and the three phase times derived with sympy are those of the numeric trapezoid, its
    cruise given or its acceleration (then its least acceleration too)."""
    rng = np.random.default_rng(22)
    q0, q1, v0, v1, t1 = _travel_moves(rng, 300)
    rows = lambda x: x[:, None]  # noqa: E731 - one joint per segment
    for given, profile, extra in [("cruise", ml.profile("trapezoid", cruise=1.7), {"cruise": 1.7}),
                                  ("accel", ml.profile("trapezoid", accel=5000.0), {"accel": 5000.0})]:
        derived = symbolic.trapezoid_phases(given)
        values = dict(q0=q0, q1=q1, v0=v0, v1=v1, t1=t1, **extra)
        pieces = profile.pieces(rows(q0), rows(q1), rows(v0), rows(v1), t1)
        lengths = pieces.lengths[:, 0]
        fits = np.ones(len(q0), dtype=bool)
        if given == "accel":
            least = _symbolic(derived["least accel"], **values)
            needed = ml.profile("trapezoid", accel=1e-9).problems(rows(q0), rows(q1), rows(v0), rows(v1), t1)
            np.testing.assert_allclose(needed.numbers["needed"][:, 0], least, rtol=1e-9, err_msg="least accel")
            fits = least <= 5000.0
            V = _symbolic(derived["V"], **values)
            fits &= (V >= v0) & (V >= v1)  # the derivation's case: up, cruise, down
        assert fits.sum() > 100
        np.testing.assert_allclose(profile.peak_speed(rows(q0), rows(q1), rows(v0), rows(v1), t1)[fits, 0],
                                   np.broadcast_to(_symbolic(derived["V"], **values), q0.shape)[fits], rtol=1e-9)
        for k, name in enumerate(("ramp up", "cruise", "ramp down")):
            want = np.broadcast_to(_symbolic(derived[name], **values), q0.shape)
            np.testing.assert_allclose(lengths[fits, k], want[fits],
                                       rtol=1e-9, atol=1e-12, err_msg=f"{given}: {name}")


def test_the_s_curves_phases_are_the_planners():
    """From speed v0 back to v0, the S-curve's cruise speed and seven phase times derived with sympy
    (full ramps: a quadratic; short ones: a cubic) are those the numeric S-curve finds by bisection."""
    rng = np.random.default_rng(7)
    q0, q1, v0, _, t1 = _travel_moves(rng, 200)
    profile = ml.profile("scurve", accel=3000.0, jerk=40000.0)
    ends = (q0[:, None], q1[:, None], v0[:, None], v0[:, None], t1)
    problems = profile.problems(*ends)
    fits = np.ones(len(q0), dtype=bool) if problems is None else ~problems.joints[:, 0]
    derived = symbolic.scurve_numeric(q0, q1, v0, t1, 3000.0, 40000.0)
    short = derived["accel"] == 0
    assert fits.sum() > 100 and short[fits].any() and not short[fits].all()  # both kinds of ramp
    np.testing.assert_allclose(profile.peak_speed(*ends)[fits, 0], derived["V"][fits], rtol=1e-9)
    lengths = profile.pieces(*ends).lengths[fits, 0]
    phases = ("jerk", "accel", "jerk", "cruise", "jerk", "accel", "jerk")
    expected = np.stack([derived[k][fits] for k in phases], axis=1)
    np.testing.assert_allclose(lengths, expected, rtol=1e-7, atol=1e-10)
