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
