"""The cubic and quintic coefficients derived with sympy, for lessons and for checking.

This is the one second copy of the profile math: it solves the boundary conditions from scratch,
and the tests prove the result equals both :mod:`morolab.profiles` and the paper's printed
equations (eq 3-6 and 10-15, with q0 where the paper prints θ0 in eq 3 and 10).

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
from .profiles import PROFILES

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
]

t = sp.Symbol("t", real=True, nonnegative=True)
t1 = sp.Symbol("t1", positive=True)
q0, q1, v0, v1, a0, a1 = sp.symbols("q0 q1 v0 v1 a0 a1", real=True)


def order(profile: str) -> int:
    """The polynomial's degree: 3 for ``'cubic'``, 5 for ``'quintic'``."""
    return {"cubic": 3, "quintic": 5}[as_choice(profile, "profile", PROFILES)]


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
