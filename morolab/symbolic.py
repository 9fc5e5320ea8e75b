"""The profiles' math derived with sympy, for lessons and for checking.

This is the one second copy of the profile math: it solves the conditions from scratch, and the
tests prove the result equals :mod:`morolab.profiles` (and, for the cubic and the quintic, the
paper's printed equations, eq 3-6 and 10-15, with q0 where the paper prints θ0 in eq 3 and 10).

- :func:`coefficients`: a profile of one polynomial per joint (the cubic, the quintic, the
  spline's segments) from its boundary conditions; :func:`peak_factor`, its rest-to-rest peak
  speed over the mean speed (3/2 for a cubic, 15/8 for a quintic).
- :func:`trapezoid_phases`: the trapezoid's cruise speed V and its three phase times, its cruise
  or its acceleration given (rest to rest, V = cruise Δq / t1).
- :func:`scurve_phases`: the S-curve's cruise speed and its seven phase times, from and to one
  speed, with full ramps (reaching the acceleration limit: a quadratic) or short ones (a cubic).

The trapezoid and the S-curve are derived in the travel frame: q1 > q0, and v0, v1 the speeds
along the way.

>>> from morolab import symbolic
>>> c = symbolic.coefficients("cubic")
>>> c["c2"]
(-3*q0 + 3*q1 - 2*t1*v0 - t1*v1)/t1**2
>>> symbolic.boundary_conditions("cubic")
[Eq(c0, q0), Eq(c0 + c1*t1 + c2*t1**2 + c3*t1**3, q1), Eq(c1, v0), Eq(c1 + 2*c2*t1 + 3*c3*t1**2, v1)]
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import sympy as sp

from ._checks import as_choice
from .errors import InvalidInputError
from .profiles import profile as get_profile

__all__ = [
    "t",
    "t1",
    "q0",
    "q1",
    "v0",
    "v1",
    "a0",
    "a1",
    "order",
    "coefficient_symbols",
    "polynomial",
    "boundary_conditions",
    "coefficients",
    "paper_coefficients",
    "numeric",
    "peak_factor",
    "cruise",
    "accel",
    "jerk",
    "V",
    "trapezoid_phases",
    "scurve_phases",
    "scurve_numeric",
]

t = sp.Symbol("t", real=True, nonnegative=True)
t1 = sp.Symbol("t1", positive=True)
q0, q1, v0, v1, a0, a1 = sp.symbols("q0 q1 v0 v1 a0 a1", real=True)
#: The trapezoid's and the S-curve's parameters, and the cruise speed V they solve for.
cruise, accel, jerk = sp.symbols("cruise accel jerk", positive=True)
V = sp.Symbol("V", real=True)


def order(profile) -> int:
    """The polynomial's degree of a profile of one polynomial per joint, whose boundary
    conditions are q and v at both ends (degree 3: the cubic, the spline) or q, v and a
    (degree 5: the quintic); any other is refused."""
    chosen = get_profile(profile)
    if chosen.pieces_per_joint != 1 or chosen.degree not in (3, 5):
        raise InvalidInputError(
            f"the {chosen.name} profile is not one polynomial of degree 3 or 5 per joint, whose coefficients "
            "follow from its boundary conditions: see symbolic.trapezoid_phases and symbolic.scurve_phases."
        )
    return chosen.degree


def coefficient_symbols(profile: str) -> list[sp.Symbol]:
    """The unknowns ``c0 .. cn``."""
    return list(sp.symbols(f"c0:{order(profile) + 1}", real=True))


def polynomial(profile: str) -> sp.Expr:
    """q(t) = c0 + c1 t + ... + cn t^n (eq 1 or eq 7)."""
    return sum(c * t**k for k, c in enumerate(coefficient_symbols(profile)))


def boundary_conditions(profile: str) -> list[sp.Eq]:
    """q, v (and for a quintic a) at t = 0 and t = t1 equal the given boundary values."""
    q = polynomial(profile)
    v = sp.diff(q, t)
    conditions = [
        sp.Eq(q.subs(t, 0), q0),
        sp.Eq(q.subs(t, t1), q1),
        sp.Eq(v.subs(t, 0), v0),
        sp.Eq(v.subs(t, t1), v1),
    ]
    if order(profile) == 5:
        a = sp.diff(v, t)
        conditions += [sp.Eq(a.subs(t, 0), a0), sp.Eq(a.subs(t, t1), a1)]
    return conditions


def coefficients(profile: str) -> dict[str, sp.Expr]:
    """Solve the boundary conditions for ``c0 .. cn``: {'c0': expr, ...}, each simplified."""
    unknowns = coefficient_symbols(profile)
    solution = sp.solve(boundary_conditions(profile), unknowns, dict=True)
    if len(solution) != 1:  # pragma: no cover - the linear system is always regular for t1 > 0
        raise RuntimeError(f"expected one solution for the {profile} coefficients, got {len(solution)}")
    return {str(c): sp.simplify(solution[0][c]) for c in unknowns}


def paper_coefficients(profile: str) -> dict[str, sp.Expr]:
    """The coefficients exactly as the paper prints them (eq 3-6, 10-15), with q0 for θ0."""
    if order(profile) == 3:
        return {
            "c0": q0,  # eq 3 prints θ0
            "c1": v0,  # eq 4
            "c2": (3 * (q1 - q0) - (2 * v0 + v1) * t1) / t1**2,  # eq 5
            "c3": (-2 * (q1 - q0) + (v0 + v1) * t1) / t1**3,  # eq 6
        }
    return {
        "c0": q0,  # eq 10 prints θ0
        "c1": v0,  # eq 11
        "c2": a0 / 2,  # eq 12
        "c3": (20 * (q1 - q0) - (12 * v0 + 8 * v1) * t1 - (3 * a0 - a1) * t1**2) / (2 * t1**3),  # eq 13
        "c4": (30 * (q0 - q1) + (16 * v0 + 14 * v1) * t1 + (3 * a0 - 2 * a1) * t1**2) / (2 * t1**4),  # eq 14
        "c5": (12 * (q1 - q0) - 6 * (v0 + v1) * t1 - (a0 - a1) * t1**2) / (2 * t1**5),  # eq 15
    }


def numeric(profile: str) -> Callable[..., np.ndarray]:
    """A numpy function of the derived coefficients, with the numeric functions' signature:
    ``(q0, q1, v0, v1, t1)`` for a cubic, ``(q0, q1, v0, v1, a0, a1, t1)`` for a quintic;
    returns an array with the coefficients on its last axis.

    >>> numeric("cubic")(0, 10, 25, 25, 0.3).round(2)
    array([   0.  ,   25.  ,   83.33, -185.19])
    """
    args = [q0, q1, v0, v1, t1] if order(profile) == 3 else [q0, q1, v0, v1, a0, a1, t1]
    exprs = list(coefficients(profile).values())
    f = sp.lambdify(args, exprs, modules="numpy")

    def evaluate(*values):
        arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values))
        return np.stack([np.broadcast_to(np.asarray(c, dtype=float), arrays[0].shape) for c in f(*arrays)], axis=-1)

    return evaluate


def peak_factor(profile) -> sp.Expr:
    """A one-polynomial profile's peak speed from rest to rest over its mean speed (q1 - q0) /
    t1, where its acceleration is 0 inside the move.

    >>> peak_factor("cubic"), peak_factor("quintic")
    (3/2, 15/8)
    """
    rest = {v0: 0, v1: 0, a0: 0, a1: 0}
    q = polynomial(profile).subs({sp.Symbol(k, real=True): e for k, e in coefficients(profile).items()}).subs(rest)
    v = sp.diff(q, t)
    inside = [r for r in sp.solve(sp.diff(v, t), t) if 0 < float((r / t1).subs({q0: 0, q1: 1})) < 1]
    return sp.nsimplify(sp.simplify(v.subs(t, inside[0]) * t1 / (q1 - q0)))


#: A move to tell a derivation's roots apart by (the one whose cruise lasts).
_SAMPLE = {q0: 0, q1: 10, v0: 1, v1: 2, t1: 1, accel: 100, jerk: 1000, cruise: 1.5}


def _cruise_root(roots: list, cruise_time) -> sp.Expr:
    """The root V whose cruise lasts (cruise_time(V) >= 0) on a sample move; the other makes the
    ramps overlap."""
    return next(r for r in roots if float(cruise_time(r).subs(_SAMPLE)) >= 0)


def trapezoid_phases(given: str = "cruise") -> dict[str, sp.Expr]:
    """The trapezoid's cruise speed ``V`` and phase times (``ramp up``, ``cruise``, ``ramp
    down``), from the distance its phases cover, ``(v0 + V) / 2`` per second of a ramp up and
    ``(V + v1) / 2`` of a ramp down: with its ``cruise`` r given (each ramp (1 - 1/r) t1), or its
    ``accel`` (the ramps' (V - v0) / accel and (V - v1) / accel; with ``least accel``, the
    smallest that covers the distance, a triangle).

    >>> sp.factor(trapezoid_phases()["V"].subs({v0: 0, v1: 0}))      # from rest to rest
    -cruise*(q0 - q1)/t1
    """
    given = as_choice(given, "given", ("cruise", "accel"))
    if given == "cruise":
        ramp = (1 - 1 / cruise) * t1
        covered = (v0 + V) / 2 * ramp + V * (t1 - 2 * ramp) + (V + v1) / 2 * ramp
        speed = sp.simplify(sp.solve(sp.Eq(covered, q1 - q0), V)[0])
        return {"V": speed, "ramp up": ramp, "cruise": sp.simplify(t1 - 2 * ramp), "ramp down": ramp}
    up, down = (V - v0) / accel, (V - v1) / accel
    covered = (v0 + V) / 2 * up + V * (t1 - up - down) + (V + v1) / 2 * down
    speed = _cruise_root(sp.solve(sp.Eq(covered, q1 - q0), V), lambda r: (t1 - up - down).subs(V, r))
    least = sp.Symbol("least", positive=True)  # the acceleration at which the cruise vanishes
    triangle = sp.solve(sp.Eq(((v0 + V) / 2 * up + (V + v1) / 2 * down).subs(V, (least * t1 + v0 + v1) / 2)
                              .subs(accel, least), q1 - q0), least)
    return {"V": sp.simplify(speed), "ramp up": sp.simplify(up.subs(V, speed)),
            "cruise": sp.simplify((t1 - up - down).subs(V, speed)), "ramp down": sp.simplify(down.subs(V, speed)),
            "least accel": sp.simplify(max(triangle, key=lambda r: float(r.subs(_SAMPLE))))}


def scurve_phases() -> dict[str, dict[str, sp.Expr]]:
    """The S-curve from speed v0 back to v0 (a point to point move): its cruise speed ``V`` and
    phase times (``jerk`` phases, ``accel`` phases of constant acceleration, the ``cruise``),
    where its ramps are ``full`` (V - v0 >= accel² / jerk, the ``switch``: each ramp takes (V -
    v0) / accel + accel / jerk, and V solves a quadratic) or ``short`` (each ramp two jerk phases
    of sqrt((V - v0) / jerk): with w = sqrt(V - v0), the distance is a cubic in w, whose root
    in [0, t1 sqrt(jerk) / 4] is ``w``'s ``equation``).

    >>> scurve_phases()["full"]["jerk"]
    accel/jerk
    """
    ramp = (V - v0) / accel + accel / jerk
    full = _cruise_root(sp.solve(sp.Eq(V * t1 - (V - v0) * ramp, q1 - q0), V), lambda r: (t1 - 2 * ramp).subs(V, r))
    w = sp.Symbol("w", nonnegative=True)
    short = sp.Eq((v0 + w**2) * t1 - 2 * w**3 / sp.sqrt(jerk), q1 - q0)
    return {
        "full": {"V": sp.simplify(full), "jerk": accel / jerk, "accel": sp.simplify((full - v0) / accel - accel / jerk),
                 "cruise": sp.simplify((t1 - 2 * ramp).subs(V, full))},
        "short": {"equation": short, "w": w, "V": v0 + w**2, "jerk": w / sp.sqrt(jerk), "accel": sp.Integer(0),
                  "cruise": t1 - 4 * w / sp.sqrt(jerk)},
        "switch": accel**2 / jerk,
    }


def scurve_numeric(start, goal, speed, time, a_max, j_max) -> dict[str, np.ndarray]:
    """:func:`scurve_phases` evaluated on arrays (the travel frame: goal > start): the cruise
    speed ``V`` and the ``jerk``, ``accel`` and ``cruise`` phase times, from the full ramps'
    closed form where it holds, else the short ramps' cubic (its root in range, by numpy)."""
    phases = scurve_phases()
    values = {q0: start, q1: goal, v0: speed, t1: time, accel: a_max, jerk: j_max}
    args = [q0, q1, v0, t1, accel, jerk]
    arrays = np.broadcast_arrays(*(np.asarray(values[a], dtype=float) for a in args))
    with np.errstate(invalid="ignore"):  # NaN where the ramps are short (their quadratic has no root)
        full = {k: np.broadcast_to(sp.lambdify(args, phases["full"][k], "numpy")(*arrays), arrays[0].shape)
                for k in ("V", "jerk", "accel", "cruise")}
    out = {k: np.array(v, dtype=float) for k, v in full.items()}
    short = ~(full["V"] - arrays[2] >= arrays[4] ** 2 / arrays[5])
    poly = sp.Poly(phases["short"]["equation"].lhs - phases["short"]["equation"].rhs, phases["short"]["w"])
    coeffs = sp.lambdify(args, poly.all_coeffs(), "numpy")
    for i in np.flatnonzero(short.ravel()):
        at = [a.ravel()[i] for a in arrays]
        roots = np.roots([float(c) for c in coeffs(*at)])
        top = at[3] * np.sqrt(at[5]) / 4
        inside = [r.real for r in roots if abs(r.imag) < 1e-9 and -1e-12 <= r.real <= top * (1 + 1e-9)]
        w = min(inside, default=np.nan)  # the one root in range, or none where the limits cannot make the move
        for k in ("V", "jerk", "accel", "cruise"):
            expr = phases["short"][k]
            out[k].ravel()[i] = float(expr.subs({phases["short"]["w"]: w, jerk: at[5], t1: at[3], v0: at[2]}))
    return out
