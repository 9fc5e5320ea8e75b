"""Cubic and quintic joint profiles (paper section 4.2, eq 1-15), numeric and vectorised.

A profile is a polynomial in the time ``t`` elapsed since the start of a move
(``0 <= t <= t1``), one per joint, with coefficients ``c0..c3`` (cubic) or ``c0..c5`` (quintic)
in ascending powers. Degrees and seconds throughout: ``q`` in °, ``v`` in °/s, ``a`` in °/s²,
jerk in °/s³.

The coefficients follow the paper's equations, with ``c0 = q0`` where eq 3 and eq 10 print θ0
(the paper's θ0 is the start angle q0)::

    >>> import morolab as ml
    >>> ml.cubic_coefficients(q0=0, q1=10, v0=25, v1=25, t1=0.3).round(2)
    array([   0.  ,   25.  ,   83.33, -185.19])

Every function broadcasts over its arguments, so many joints (or many moves) are planned in one
call: pass arrays of equal shape and get one row of coefficients per element.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from ._checks import as_count, as_float_array
from .errors import InvalidInputError

__all__ = [
    "ProfileKind",
    "PROFILES",
    "cubic_coefficients",
    "quintic_coefficients",
    "evaluate",
    "at_fractions",
    "speed_bound",
    "State",
    "Segment",
    "cubic",
    "quintic",
]

ProfileKind = Literal["cubic", "quintic"]
PROFILES: tuple[str, ...] = ("cubic", "quintic")


def _common_shape(names: tuple[str, ...], arrays: list[np.ndarray]) -> tuple[int, ...]:
    """The shape the boundary values broadcast to, or a clear error naming each shape."""
    try:
        return np.broadcast_shapes(*(a.shape for a in arrays))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
        raise InvalidInputError(
            f"the boundary values have shapes that do not fit together ({shapes}): "
            "give each one value per joint, or a single value for all joints."
        ) from None


def _broadcast(names: tuple[str, ...], values: tuple) -> list[np.ndarray]:
    arrays = [as_float_array(v, n, unit=u) for n, v, u in zip(names, values, _UNITS[len(values)])]
    shape = _common_shape(names, arrays)
    arrays = [np.broadcast_to(a, shape) for a in arrays]
    t1 = arrays[-1]
    if (t1 <= 0).any():
        bad = float(t1[t1 <= 0].flat[0])
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {bad}: a move needs time to happen.")
    return arrays


_UNITS = {5: ("°", "°", "°/s", "°/s", "s"), 7: ("°", "°", "°/s", "°/s", "°/s²", "°/s²", "s")}


def cubic_coefficients(q0, q1, v0, v1, t1) -> np.ndarray:
    """Coefficients ``c0..c3`` of the cubic through (q0, v0) at 0 and (q1, v1) at t1 (eq 3-6).

    Arguments broadcast together; the result has their common shape plus a last axis of 4.

    ``c0 = q0``, ``c1 = v0``,
    ``c2 = (3 (q1 - q0) - (2 v0 + v1) t1) / t1²``,
    ``c3 = (-2 (q1 - q0) + (v0 + v1) t1) / t1³``.

    >>> cubic_coefficients([0, 10], [90, 20], 0, 0, 2.0)
    array([[  0. ,   0. ,  67.5, -22.5],
           [ 10. ,   0. ,   7.5,  -2.5]])
    """
    return _cubic(*_broadcast(("q0", "q1", "v0", "v1", "t1"), (q0, q1, v0, v1, t1)))


def _cubic(q0, q1, v0, v1, t1) -> np.ndarray:
    """Eq 3-6 on clean, broadcast-compatible arrays (the one copy of the formulas)."""
    dq = q1 - q0
    c2 = (3 * dq - (2 * v0 + v1) * t1) / t1**2
    c3 = (-2 * dq + (v0 + v1) * t1) / t1**3
    return _stack_last((q0, v0, c2, c3))


def quintic_coefficients(q0, q1, v0, v1, a0, a1, t1) -> np.ndarray:
    """Coefficients ``c0..c5`` of the quintic with position, velocity and acceleration given
    at 0 and at t1 (eq 10-15).

    ``c0 = q0``, ``c1 = v0``, ``c2 = a0 / 2``,
    ``c3 = (20 (q1 - q0) - (12 v0 + 8 v1) t1 - (3 a0 - a1) t1²) / (2 t1³)``,
    ``c4 = (30 (q0 - q1) + (16 v0 + 14 v1) t1 + (3 a0 - 2 a1) t1²) / (2 t1⁴)``,
    ``c5 = (12 (q1 - q0) - 6 (v0 + v1) t1 - (a0 - a1) t1²) / (2 t1⁵)``.

    >>> quintic_coefficients(0, 10, 0, 0, 0, 0, 1.0)
    array([   0.,    0.,    0.,  100., -150.,   60.])
    """
    return _quintic(
        *_broadcast(("q0", "q1", "v0", "v1", "a0", "a1", "t1"), (q0, q1, v0, v1, a0, a1, t1))
    )


def _quintic(q0, q1, v0, v1, a0, a1, t1) -> np.ndarray:
    """Eq 10-15 on clean, broadcast-compatible arrays (the one copy of the formulas)."""
    dq = q1 - q0
    c3 = (20 * dq - (12 * v0 + 8 * v1) * t1 - (3 * a0 - a1) * t1**2) / (2 * t1**3)
    c4 = (-30 * dq + (16 * v0 + 14 * v1) * t1 + (3 * a0 - 2 * a1) * t1**2) / (2 * t1**4)
    c5 = (12 * dq - 6 * (v0 + v1) * t1 - (a0 - a1) * t1**2) / (2 * t1**5)
    return _stack_last((q0, v0, a0 / 2, c3, c4, c5))


def _stack_last(arrays: tuple) -> np.ndarray:
    """The arrays (broadcast together) stacked on a new last axis, laid out as they are: a batch
    laid out joint by joint (column-major, as the batch planner keeps it) gives one block per
    coefficient, which every later step reads at full speed."""
    arrays = np.broadcast_arrays(*arrays)
    column_major = any(a.ndim > 1 and a.flags.f_contiguous and not a.flags.c_contiguous for a in arrays)
    out = np.empty(arrays[0].shape + (len(arrays),), order="F" if column_major else "C")
    for k, a in enumerate(arrays):
        out[..., k] = a
    return out


def _derivative_coefficients(c: np.ndarray, derivative: int) -> np.ndarray:
    """Coefficients (ascending) of the ``derivative``-th time derivative, same last-axis length."""
    c = np.asarray(c, dtype=float)
    out = np.zeros(c.shape)
    n = c.shape[-1]
    if derivative < n:
        powers = np.arange(derivative, n, dtype=float)
        factor = np.ones(n - derivative)
        for step in range(derivative):  # the falling factorial k (k - 1) ... of each power k
            factor *= powers - step
        out[..., : n - derivative] = c[..., derivative:] * factor
    return out


def evaluate(coefficients, t, derivative: int = 0, *, outer: bool = True, out: np.ndarray | None = None) -> np.ndarray:
    """Evaluate polynomials (ascending coefficients on the last axis) at times ``t``.

    ``coefficients`` has shape ``(..., n + 1)`` (for example ``(joints, 4)``). With ``outer``
    (the default) every polynomial is evaluated at every time: the result has shape
    ``t.shape + coefficients.shape[:-1]``, one row per time, one column per joint. With
    ``outer=False`` the times broadcast element by element against ``coefficients.shape[:-1]``
    instead (each polynomial at its own times: many segments at once).
    ``derivative`` 0 gives position, 1 velocity, 2 acceleration, 3 jerk. ``out``, an array of
    the result's shape, receives the values instead of a new array.

    >>> c = cubic_coefficients([0, 0], [10, -10], 0, 0, 1.0)
    >>> evaluate(c, [0.0, 0.5, 1.0])
    array([[  0.,   0.],
           [  5.,  -5.],
           [ 10., -10.]])
    >>> evaluate(c, 0.5, derivative=1)
    array([ 15., -15.])
    >>> evaluate(c, [0.5, 1.0], outer=False)    # joint 1 at 0.5 s, joint 2 at 1 s
    array([  5., -10.])
    """
    c = as_float_array(coefficients, "coefficients")
    if c.ndim == 0 or c.shape[-1] < 1:
        raise InvalidInputError("coefficients must have the polynomial's coefficients on their last axis.")
    _check_derivative(derivative)
    t = as_float_array(t, "t", unit="s")
    if not outer:
        try:
            np.broadcast_shapes(t.shape, c.shape[:-1])
        except ValueError:
            raise InvalidInputError(
                f"with outer=False, t (shape {t.shape}) must broadcast against the coefficients' "
                f"leading shape {c.shape[:-1]}."
            ) from None
    return _horner(_derivative_coefficients(c, derivative), t, outer, out)


def _check_derivative(derivative) -> None:
    if isinstance(derivative, bool) or derivative not in (0, 1, 2, 3):
        raise InvalidInputError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}.")


def at_fractions(coefficients, t1, fractions, derivative: int = 0, *, out: np.ndarray | None = None) -> np.ndarray:
    """Each segment's polynomials at the same fractions of its own travel time, all at once.

    ``coefficients`` has shape (segments, ..., n + 1) (for example (moves, joints, 4)), ``t1``
    one travel time per segment (s), ``fractions`` the instants as fractions of it (0 to 1).
    Each polynomial is rewritten in the fraction s = t / t1 (the k-th coefficient times
    t1^k), so that every segment is evaluated at the same s: one pass per power over a block
    of all the segments, however many there are, a fraction at a time (a block that stays in
    the cache: a quarter faster than all the fractions in one pass, and the same bits). The
    result has shape ``fractions.shape + coefficients.shape[:-1]``: a block per fraction.
    ``derivative`` and ``out`` as in :func:`evaluate`.

    >>> c = cubic_coefficients([0, 0], [10, 40], 0, 0, [[1.0], [2.0]])  # 2 segments, 2 joints
    >>> at_fractions(c, [1.0, 2.0], [0.5], derivative=1)  # the velocities half way through
    array([[[15. , 60. ],
            [ 7.5, 30. ]]])
    """
    c, t = _per_segment(coefficients, t1)
    _check_derivative(derivative)
    s = as_float_array(fractions, "fractions")
    lead = c.shape[:-1]
    terms = _fraction_terms(c, t, derivative) or [np.zeros(lead)]
    out = np.empty(s.shape + lead) if out is None else out
    for at in np.ndindex(s.shape):
        _horner_terms(terms, s[at], lead, out[at])
    return out


def speed_bound(coefficients, t1) -> np.ndarray:
    """An upper bound on the |v| (°/s) each segment's polynomials reach over [0, t1], at the cost
    of a few passes: the largest |Bernstein coefficient| of the velocity (a polynomial on
    [0, 1] stays within its Bernstein coefficients), about twice the true peak at worst for
    the planner's moves. Where even the bound is within a servo, :func:`peak_speeds` need not
    be asked. ``coefficients`` and ``t1`` as in :func:`at_fractions`.

    >>> c = cubic_coefficients([[0, 0]], [[10, -30]], 0, 0, [[1.0]])  # one segment, 2 joints: peaks 15, 45 °/s
    >>> speed_bound(c, [1.0])
    array([[30., 90.]])
    """
    c, t = _per_segment(coefficients, t1)
    terms = _fraction_terms(c, t, 1)  # the velocity's coefficients in s, its degree n = len - 1
    if not terms:
        return np.zeros(c.shape[:-1])
    n, bound = len(terms) - 1, np.abs(terms[0])
    for i in range(1, n + 1):  # Bernstein coefficient i = sum over j <= i of C(i, j) / C(n, j) b_j
        beta = terms[0].copy(order="K")
        for j in range(1, i + 1):
            weight = math.comb(i, j) / math.comb(n, j)
            beta += terms[j] if weight == 1 else terms[j] * weight
        np.maximum(bound, np.abs(beta, out=beta), out=bound)
    return bound


def _per_segment(coefficients, t1) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (segments, ..., n + 1) and one travel time per segment, checked."""
    c = as_float_array(coefficients, "coefficients")
    if c.ndim < 2 or c.shape[-1] < 1:
        raise InvalidInputError(
            f"coefficients must have shape (segments, ..., n + 1), one row of polynomials per segment, got {c.shape}."
        )
    t = as_float_array(t1, "t1", unit="s")
    if t.shape != c.shape[:1]:
        raise InvalidInputError(f"t1 needs one travel time per segment ({c.shape[0]}), got shape {t.shape}.")
    return c, t


def _fraction_terms(c: np.ndarray, t: np.ndarray, derivative: int) -> list:
    """The ``derivative``-th time derivative of each polynomial as one in the fraction s = t / t1:
    its coefficient of s^k is (k + derivative)! / k! c[k + derivative] t1^k, one array per power,
    laid out as the polynomials are."""
    times = np.empty_like(c[..., 0])  # one t1 per polynomial
    times[...] = t.reshape(t.shape + (1,) * (c.ndim - 2))
    terms, power = [], None
    for k in range(c.shape[-1] - derivative):
        term = c[..., k + derivative] * float(math.prod(range(k + 1, k + derivative + 1)))
        if k:
            power = times if k == 1 else power * times
            term *= power
        terms.append(term)
    return terms


def _horner(d: np.ndarray, t: np.ndarray, outer: bool = True, out: np.ndarray | None = None) -> np.ndarray:
    """Evaluate ascending coefficients ``d`` at ``t`` (no checks; see :func:`evaluate`), into
    ``out`` when given (an array of the result's shape)."""
    if outer:
        tt = t.reshape(t.shape + (1,) * (d.ndim - 1))
        shape = t.shape + d.shape[:-1]
    else:
        tt = t
        shape = np.broadcast_shapes(t.shape, d.shape[:-1])
    top = d.shape[-1] - 1
    while top > 0 and not d[..., top].any():  # a derivative's zero padding costs nothing
        top -= 1
    return _horner_terms([d[..., k] for k in range(top + 1)], tt, shape, out)


def _horner_terms(terms: list, t: np.ndarray, shape: tuple, out: np.ndarray | None = None) -> np.ndarray:
    """Horner's rule, in place, from the highest power down: ``terms`` are the coefficients of
    the powers 0, 1, ... (arrays that broadcast against ``t``), the result of ``shape`` goes
    into ``out`` when given."""
    out = np.empty(shape) if out is None else out
    if len(terms) == 1:
        out[...] = terms[0]
        return out
    np.multiply(terms[-1], t, out=out)
    out += terms[-2]
    for term in terms[-3::-1]:
        out *= t
        out += term
    return out


class State(NamedTuple):
    """Position, velocity, acceleration and jerk at some times: arrays of shape (times, joints)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True, repr=False)
class Segment:
    """One polynomial move of every joint from ``q0`` to ``q1`` in ``t1`` seconds.

    ``coefficients`` has one row per joint, ascending powers ``c0..cn`` of the time since the
    segment's start. Build one with :func:`cubic` or :func:`quintic`.

    >>> seg = cubic(q0=[0, 0], q1=[10, 20], v0=0, v1=0, t1=1.0)
    >>> seg
    Segment(cubic, 2 joints, t1 = 1 s, q0 = [0, 0]° -> q1 = [10, 20]°)
    >>> seg.at(0.5).v
    array([15., 30.])
    """

    profile: str
    coefficients: np.ndarray
    t1: float
    q0: np.ndarray
    q1: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    a0: np.ndarray
    a1: np.ndarray

    @property
    def joints(self) -> int:
        return self.coefficients.shape[0]

    @property
    def duration(self) -> float:
        """The segment's travel time t1 in seconds."""
        return self.t1

    def _times(self, t) -> np.ndarray:
        t = as_float_array(t, "t", unit="s")
        tol = 1e-9 * max(1.0, self.t1)
        if (t < -tol).any() or (t > self.t1 + tol).any():
            bad = t[(t < -tol) | (t > self.t1 + tol)].flat[0]
            raise InvalidInputError(
                f"t = {bad:g} s is outside this segment, which runs from 0 to t1 = {self.t1:g} s."
            )
        return np.clip(t, 0.0, self.t1)

    def at(self, t) -> State:
        """q, v, a and jerk at times ``t`` (s, from the segment's start): shape (times, joints)."""
        t = self._times(t)
        return State(t, *(_horner(_derivative_coefficients(self.coefficients, d), t) for d in range(4)))

    def peak_velocity(self) -> np.ndarray:
        """The largest |v| each joint reaches over [0, t1] (°/s), found from the roots of a(t)."""
        return peak_speeds(self.coefficients, self.t1)

    def __repr__(self) -> str:
        return (
            f"Segment({self.profile}, {self.joints} joint{'s' if self.joints != 1 else ''}, "
            f"t1 = {self.t1:.4g} s, q0 = {_fmt(self.q0)}° -> q1 = {_fmt(self.q1)}°)"
        )

    @property
    def breaks(self) -> np.ndarray:
        """Start and end time (s): [0, t1]."""
        return np.array([0.0, self.t1])

    def sample(self, points: int = 200) -> State:
        """The state at ``points`` evenly spaced times from 0 to t1 (for plots)."""
        points = as_count(points, "points", minimum=2)
        return self.at(np.linspace(0.0, self.t1, points))

    def plot(self, quantities: str = "qvaj", *, points: int = 400):
        """Draw q, v, a and jerk (or the ``quantities`` picked from ``q v a j``) against time;
        returns the matplotlib Figure."""
        from .viz import plot_trajectory

        return plot_trajectory(self, quantities, points=points)


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(values).ravel()) + "]"


def _roots_up_to_cubic(poly: np.ndarray) -> np.ndarray:
    """Real roots of each row's polynomial of degree at most 3 (ascending coefficients, shape
    (rows, 4)), in closed form: shape (rows, 3), NaN where a root is missing or complex.

    Rows are solved all at once: a row's true degree decides its formula (linear, quadratic, or
    the trigonometric / Cardano cubic), and one Newton step polishes each cubic root.
    """
    rows = poly.shape[0]
    out = np.full((rows, 3), np.nan)
    scale = np.abs(poly).max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    tiny = 1e-12 * scale
    d, c, b, a = (poly[:, k] for k in range(4))
    cubic = np.abs(a) > tiny
    quad = ~cubic & (np.abs(b) > tiny)
    line = ~cubic & ~quad & (np.abs(c) > tiny)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[line, 0] = -d[line] / c[line]
        disc = c[quad] ** 2 - 4 * b[quad] * d[quad]
        root = np.sqrt(np.where(disc >= 0, disc, np.nan))
        out[quad, 0] = (-c[quad] + root) / (2 * b[quad])
        out[quad, 1] = (-c[quad] - root) / (2 * b[quad])
        out[cubic] = _cubic_roots(b[cubic] / a[cubic], c[cubic] / a[cubic], d[cubic] / a[cubic])
    return out


def _cubic_roots(b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Real roots of x³ + b x² + c x + d per element: shape (n, 3), NaN for complex ones."""
    p = c - b**2 / 3
    q = 2 * b**3 / 27 - b * c / 3 + d
    disc = (q / 2) ** 2 + (p / 3) ** 3
    out = np.full((b.size, 3), np.nan)
    three = disc <= 0  # three real roots: the trigonometric form
    m = 2 * np.sqrt(np.maximum(-p[three] / 3, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        arg = np.clip(np.where(m > 0, 3 * q[three] / (p[three] * m), 0.0), -1.0, 1.0)
    theta = np.arccos(arg) / 3
    for k in range(3):
        out[three, k] = m * np.cos(theta - 2 * np.pi * k / 3)
    one = ~three
    root = np.sqrt(disc[one])
    out[one, 0] = np.cbrt(-q[one] / 2 + root) + np.cbrt(-q[one] / 2 - root)
    out -= (b / 3)[:, None]
    f = ((out + b[:, None]) * out + c[:, None]) * out + d[:, None]
    df = (3 * out + 2 * b[:, None]) * out + c[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        step = np.where(np.abs(df) > 1e-300, f / df, 0.0)
    return out - step


def _cubic_peaks(c: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """max |v| over [0, t1] of cubics ``c`` (rows, 4): at the ends, or where a = 2 c2 + 6 c3 t = 0."""
    c1, c2, c3 = c[:, 1], c[:, 2], c[:, 3]
    end = np.abs(c1 + t1 * (2 * c2 + 3 * c3 * t1))
    peaks = np.maximum(np.abs(c1), end)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -c2 / (3 * c3)
        inside = (root > 0) & (root < t1)  # False where c3 = 0 (NaN or infinite root)
        at_root = np.abs(c1 + root * (2 * c2 + 3 * c3 * root))
    return np.where(inside, np.maximum(peaks, at_root), peaks)


def _acceleration_roots(acc: list) -> list:
    """Real roots of accelerations of degree at most 3 (their coefficients ``acc``, ascending,
    one array per power over all rows), one array per root, NaN where missing. One that is 0 at
    t = 0, as every quintic the planner makes (a0 = 0), is t (d1 + d2 t + d3 t²): its other
    roots come from that quadratic in closed form; the rest go through the cubic formula."""
    acc = acc + [np.zeros_like(acc[0])] * (4 - len(acc))
    still = acc[0] == 0
    if still.all():
        return _deflated_roots(*acc[1:])
    roots = np.full((len(still), 3), np.nan)
    roots[still, :2] = np.stack(_deflated_roots(*(a[still] for a in acc[1:])), axis=1)
    roots[~still] = _roots_up_to_cubic(np.stack([a[~still] for a in acc], axis=1))
    return list(roots.T)


def _deflated_roots(c: np.ndarray, b: np.ndarray, a: np.ndarray) -> list:
    """The two roots of c + b t + a t² in the stable form, which loses no digits when b² dwarfs
    4 a c; NaN where complex or missing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        q = -0.5 * (b + np.copysign(np.sqrt(b * b - 4 * a * c), b))
        return [np.where(a != 0, q / a, -c / b), c / q]


def peak_speeds(coefficients, t1) -> np.ndarray:
    """The largest |v| (°/s) each polynomial reaches over [0, t1]: exact, from the roots of its
    acceleration (cubics and quintics, whose accelerations are at most cubic).

    ``coefficients`` has shape (..., n + 1) with n at most 5, ``t1`` (s) one time for all or one
    per polynomial (shape ``coefficients.shape[:-1]`` or broadcastable to it). This is the
    planner's speed check, for one segment or ten thousand at once.

    >>> import morolab as ml
    >>> c = ml.cubic_coefficients([0, 0], [10, -30], 0, 0, 1.0)
    >>> peak_speeds(c, 1.0)                  # 1.5 Δq / t1 at the middle
    array([15., 45.])
    """
    c = as_float_array(coefficients, "coefficients")
    if c.ndim == 0 or not 2 <= c.shape[-1] <= 6:
        raise InvalidInputError(f"peak_speeds takes cubic or quintic coefficients on the last axis, got shape {c.shape}.")
    lead = c.shape[:-1]
    order = "F" if c.flags.f_contiguous and not c.flags.c_contiguous else "C"  # rows as they lie, no copy
    flat = c.reshape(-1, c.shape[-1], order=order)
    hi = np.broadcast_to(as_float_array(t1, "t1", unit="s"), lead).reshape(-1, order=order)
    if flat.shape[1] <= 4:  # a cubic: its acceleration is a line, with one root in closed form
        flat = flat if flat.shape[1] == 4 else np.pad(flat, ((0, 0), (0, 4 - flat.shape[1])))
        return _cubic_peaks(flat, hi).reshape(lead, order=order)
    vel = [k * flat[:, k] for k in range(1, flat.shape[1])]  # one array per power, over all rows
    peaks = np.maximum(np.abs(vel[0]), np.abs(_horner_terms(vel, hi, hi.shape)))  # the ends
    for root in _acceleration_roots([k * vel[k] for k in range(1, len(vel))]):
        inside = (root > 0) & (root < hi)
        np.maximum(peaks, np.abs(_horner_terms(vel, np.where(inside, root, 0.0), hi.shape)) * inside, out=peaks)
    return peaks.reshape(lead, order=order)


def _segment(profile: str, q0, q1, v0, v1, a0, a1, t1) -> Segment:
    names = ("q0", "q1", "v0", "v1", "a0", "a1")
    arrays = []
    for name, value in zip(names, (q0, q1, v0, v1, a0, a1)):
        arr = as_float_array(value, name)
        if arr.ndim > 1:
            raise InvalidInputError(
                f"{name} must be one value per joint (a flat list), got an array of shape {arr.shape}."
            )
        arrays.append(np.atleast_1d(arr))
    t1_arr = as_float_array(t1, "t1", unit="s")
    if t1_arr.size != 1:
        raise InvalidInputError(
            f"t1 must be one travel time for all joints (they are synchronised), got shape {t1_arr.shape}."
        )
    t1f = float(t1_arr.reshape(()))
    if not t1f > 0:
        raise InvalidInputError(f"t1 must be a positive time in seconds, got {t1f}: a move needs time to happen.")
    shape = _common_shape(names, arrays)
    return build_segment(profile, *(np.broadcast_to(a, shape) for a in arrays), t1f)


def segment_coefficients(profile: str, q0, q1, v0, v1, a0, a1, t1):
    """Coefficients of many segments at once, and the accelerations they start and end with:
    ``q0 .. a1`` of shape (segments, joints), ``t1`` of shape (segments,). Returns
    ``(coefficients, a0, a1)``, the first of shape (segments, joints, 4 or 6); a cubic's end
    accelerations follow from its coefficients, a quintic's are the ones given.

    No checks but the profile's name: the planner's fast path (students use :func:`cubic` and
    :func:`quintic`).
    """
    if profile not in PROFILES:
        raise InvalidInputError(f"profile must be one of {', '.join(map(repr, PROFILES))}, got {profile!r}.")
    t = np.asarray(t1, dtype=float)[..., None]
    if profile == "cubic":
        coeffs = _cubic(q0, q1, v0, v1, t)
        a0 = coeffs[..., 2] * 2
        a1 = 2 * coeffs[..., 2] + 6 * coeffs[..., 3] * t
        return coeffs, a0, a1
    return _quintic(q0, q1, v0, v1, a0, a1, t), np.asarray(a0, dtype=float), np.asarray(a1, dtype=float)


def build_segment(profile: str, q0, q1, v0, v1, a0, a1, t1: float) -> Segment:
    """A Segment from clean 1-D arrays of equal length and a positive t1 (no checks: the
    planner's fast path; students use :func:`cubic` and :func:`quintic`)."""
    row = [np.asarray(x, dtype=float)[None, :] for x in (q0, q1, v0, v1, a0, a1)]
    coeffs, a0s, a1s = segment_coefficients(profile, *row, np.array([t1], dtype=float))
    copy = [np.array(x[0], dtype=float) for x in row[:4]]
    a0_row = np.broadcast_to(a0s, row[0].shape)[0].copy()
    a1_row = np.broadcast_to(a1s, row[0].shape)[0].copy()
    return Segment(profile, coeffs[0], float(t1), *copy, a0_row, a1_row)


def cubic(q0, q1, v0, v1, t1) -> Segment:
    """A cubic segment (eq 1-6): position q0 → q1 (°) in t1 (s), velocities v0 and v1 (°/s).

    Each of q0, q1, v0, v1 is one value per joint or one value for all joints.

    >>> seg = cubic(0, 10, 25, 25, 0.3)
    >>> seg.coefficients.round(2)
    array([[   0.  ,   25.  ,   83.33, -185.19]])
    >>> float(seg.at(0.3).q[0])
    10.0
    """
    return _segment("cubic", q0, q1, v0, v1, 0.0, 0.0, t1)


def quintic(q0, q1, v0, v1, a0, a1, t1) -> Segment:
    """A quintic segment (eq 7-15): position, velocity and acceleration given at both ends.

    >>> seg = quintic(0, 10, 0, 0, 0, 0, 1.0)
    >>> seg.at([0.0, 0.5, 1.0]).q.ravel()
    array([ 0.,  5., 10.])
    """
    return _segment("quintic", q0, q1, v0, v1, a0, a1, t1)


