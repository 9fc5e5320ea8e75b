"""Polynomials in time, the one kind of math every profile is made of: evaluation (one
polynomial per joint, or a joint's polynomial pieces), derivatives, and the exact extremes of
the velocity (its peak, and its lowest value along the direction of travel).

Coefficients are ascending on the last axis (``c0 + c1 t + c2 t² + ...``), in degrees and
seconds: ``q`` in °, ``v`` in °/s, ``a`` in °/s², jerk in °/s³. Every function broadcasts, so
one joint, many joints and ten thousand moves go through the same code.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_float_array
from ..errors import InvalidInputError

#: Polynomials from which on :func:`at_fractions` takes one fraction at a time (a block of all of
#: them that stays in the cache); fewer go in one pass for all the fractions, with one call.
BLOCK = 4096

__all__ = ["evaluate", "at_fractions", "fractions_at", "speed_bounds", "peak_speeds", "lowest_speeds", "piece_index",
           "evaluate_pieces", "shift_origin"]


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

    >>> import morolab as ml
    >>> c = ml.cubic_coefficients([0, 0], [10, -10], 0, 0, 1.0)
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
    of all the segments, however many there are, a fraction at a time from :data:`BLOCK`
    polynomials on (a block that stays in the cache: a quarter faster than all the fractions in
    one pass, and the same bits). The
    result has shape ``fractions.shape + coefficients.shape[:-1]``: a block per fraction.
    ``derivative`` and ``out`` as in :func:`evaluate`.

    >>> import morolab as ml
    >>> c = ml.cubic_coefficients([0, 0], [10, 40], 0, 0, [[1.0], [2.0]])  # 2 segments, 2 joints
    >>> at_fractions(c, [1.0, 2.0], [0.5], derivative=1)  # the velocities half way through
    array([[[15. , 60. ],
            [ 7.5, 30. ]]])
    """
    c, t = _per_segment(coefficients, t1)
    _check_derivative(derivative)
    return fractions_at(c, t, as_float_array(fractions, "fractions"), derivative, out)


def fractions_at(c: np.ndarray, t1: np.ndarray, fractions: np.ndarray, derivative: int,
                 out: np.ndarray | None = None) -> np.ndarray:
    """:func:`at_fractions` on clean arrays, without its checks: the planner's fast path."""
    lead = c.shape[:-1]
    terms = _fraction_terms(c, t1.reshape(t1.shape + (1,) * (c.ndim - 2)), derivative) or [np.zeros(lead)]
    out = np.empty(fractions.shape + lead) if out is None else out
    if math.prod(lead) < BLOCK:  # a few segments: all the fractions in one pass, the same bits
        return _horner_terms(terms, fractions.reshape(fractions.shape + (1,) * len(lead)), out.shape, out)
    for at in np.ndindex(fractions.shape):
        _horner_terms(terms, fractions[at], lead, out[at])
    return out


def speed_bounds(coefficients, t1, direction) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on the velocity of each polynomial over [0, t1], at the cost of a few passes: an
    upper bound on its |v| (°/s) and a lower bound on its speed along ``direction`` (+1, -1, or
    0 for a joint that does not move). A polynomial on [0, 1] stays within its Bernstein
    coefficients, so their largest magnitude bounds the peak (about twice the true one at
    worst for the planner's moves) and their least value along the way bounds the lowest
    speed. Where the bounds are within a servo, :func:`peak_speeds` and :func:`lowest_speeds`
    need not be asked. ``t1`` (s) and ``direction`` broadcast against
    ``coefficients.shape[:-1]``.

    >>> import morolab as ml
    >>> c = ml.cubic_coefficients([0, 0], [10, -30], 25, -25, 1.0)   # joint 2 starts the wrong way
    >>> speed_bounds(c, 1.0, [1, -1])
    (array([30., 90.]), array([-25., -25.]))
    """
    c = np.asarray(coefficients, dtype=float)  # no checks: the planner's fast path, on its own arrays
    terms = _fraction_terms(c, t1, 1)  # the velocity's coefficients in s, its degree n = len - 1
    if not terms:
        return np.zeros(c.shape[:-1]), np.zeros(c.shape[:-1])
    n, least, most = len(terms) - 1, terms[0].copy(order="K"), terms[0].copy(order="K")
    for i in range(1, n + 1):  # Bernstein coefficient i = sum over j <= i of C(i, j) / C(n, j) b_j
        beta = terms[0].copy(order="K")
        for j in range(1, i + 1):
            weight = math.comb(i, j) / math.comb(n, j)
            beta += terms[j] if weight == 1 else terms[j] * weight
        np.minimum(least, beta, out=least)
        np.maximum(most, beta, out=most)
    top = np.maximum(most, -least)
    least *= direction  # the least along the way, either way: the smaller of the two, signed
    most *= direction
    return top, np.minimum(least, most, out=least)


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
    laid out as the polynomials are; ``t`` broadcasts against ``c.shape[:-1]``."""
    times = np.empty_like(c[..., 0])  # one t1 per polynomial
    times[...] = t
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


# ---- the velocity's extremes, exact ---------------------------------------------------------------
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
        out[cubic] = cubic_roots(b[cubic] / a[cubic], c[cubic] / a[cubic], d[cubic] / a[cubic])
    return out


def cubic_roots(b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Real roots of x³ + b x² + c x + d per element: shape (n, 3), NaN for complex ones."""
    b, c, d = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (b, c, d))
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


def _velocity_candidates(flat: np.ndarray, hi: np.ndarray) -> tuple[list, list]:
    """Where each row's velocity can be extreme over [0, hi]: its values at the two ends, and
    (value, inside) at each root of its acceleration, ``inside`` marking a root within the
    interval. A cubic's acceleration is a line, with one root in closed form; a quintic's is a
    cubic (:func:`_acceleration_roots`)."""
    if flat.shape[1] <= 4:
        flat = flat if flat.shape[1] == 4 else np.pad(flat, ((0, 0), (0, 4 - flat.shape[1])))
        c1, c2, c3 = flat[:, 1], flat[:, 2], flat[:, 3]
        ends = [c1, c1 + hi * (2 * c2 + 3 * c3 * hi)]
        with np.errstate(divide="ignore", invalid="ignore"):
            root = -c2 / (3 * c3)
            inside = (root > 0) & (root < hi)  # False where c3 = 0 (NaN or infinite root)
            return ends, [(c1 + root * (2 * c2 + 3 * c3 * root), inside)]
    vel = [k * flat[:, k] for k in range(1, flat.shape[1])]  # one array per power, over all rows
    ends = [vel[0], _horner_terms(vel, hi, hi.shape)]
    interior = []
    for root in _acceleration_roots([k * vel[k] for k in range(1, len(vel))]):
        inside = (root > 0) & (root < hi)
        interior.append((_horner_terms(vel, np.where(inside, root, 0.0), hi.shape), inside))
    return ends, interior


def _rows(coefficients, t1, what: str) -> tuple[np.ndarray, np.ndarray, tuple, str]:
    """Polynomials of degree 1 to 5 as rows as they lie in memory (no copy), their times, their
    leading shape and memory order."""
    c = as_float_array(coefficients, "coefficients")
    if c.ndim == 0 or not 2 <= c.shape[-1] <= 6:
        raise InvalidInputError(f"{what} takes polynomials of degree 1 to 5 on the last axis, got shape {c.shape}.")
    lead = c.shape[:-1]
    order = "F" if c.flags.f_contiguous and not c.flags.c_contiguous else "C"
    flat = c.reshape(-1, c.shape[-1], order=order)
    hi = np.broadcast_to(as_float_array(t1, "t1", unit="s"), lead).reshape(-1, order=order)
    return flat, hi, lead, order


def peak_speeds(coefficients, t1) -> np.ndarray:
    """The largest |v| (°/s) each polynomial reaches over [0, t1]: exact, from the roots of its
    acceleration (polynomials up to quintics, whose accelerations are at most cubic).

    ``coefficients`` has shape (..., n + 1) with n at most 5, ``t1`` (s) one time for all or one
    per polynomial (shape ``coefficients.shape[:-1]`` or broadcastable to it). This is the
    planner's speed check, for one segment or ten thousand at once.

    >>> import morolab as ml
    >>> c = ml.cubic_coefficients([0, 0], [10, -30], 0, 0, 1.0)
    >>> peak_speeds(c, 1.0)                  # 1.5 Δq / t1 at the middle
    array([15., 45.])
    """
    flat, hi, lead, order = _rows(coefficients, t1, "peak_speeds")
    ends, interior = _velocity_candidates(flat, hi)
    peaks = np.maximum(np.abs(ends[0]), np.abs(ends[1]))
    for value, inside in interior:
        peaks = np.where(inside, np.maximum(peaks, np.abs(value)), peaks)
    return peaks.reshape(lead, order=order)


def lowest_speeds(coefficients, t1, direction) -> np.ndarray:
    """The lowest speed (°/s) along ``direction`` (+1 or -1, broadcast against the
    polynomials) each polynomial has over [0, t1]: exact, as :func:`peak_speeds`. Negative
    where the motion turns back against its direction, 0 where it stops on the way.

    >>> import morolab as ml
    >>> c = ml.cubic_coefficients([0, 0], [10, -30], [25, -25], [25, -25], 1.0)
    >>> lowest_speeds(c, 1.0, [1, -1])       # 10° in 1 s from and to 25 °/s: it slows to 2.5 °/s
    array([ 2.5, 25. ])
    """
    flat, hi, lead, order = _rows(coefficients, t1, "lowest_speeds")
    sign = np.broadcast_to(as_float_array(direction, "direction"), lead).reshape(-1, order=order)
    ends, interior = _velocity_candidates(flat, hi)
    lowest = np.minimum(ends[0] * sign, ends[1] * sign)
    for value, inside in interior:
        lowest = np.where(inside, np.minimum(lowest, value * sign), lowest)
    return lowest.reshape(lead, order=order)


# ---- pieces -----------------------------------------------------------------------------------------
def piece_index(breaks: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Which piece holds time ``t``: how many of the pieces' inner breaks (``breaks`` on the last
    axis, from 0 to the end) lie at or before it. A break belongs to the piece it starts, the end
    to the last piece; a piece of zero length is never chosen but at its instant, where the
    pieces around it agree."""
    inner = breaks[..., 1:-1]
    index = np.zeros(np.broadcast_shapes(breaks.shape[:-1], np.shape(t)), dtype=np.intp)
    for k in range(inner.shape[-1]):
        index += inner[..., k] <= t
    return index


def evaluate_pieces(coefficients, breaks, t, derivative: int = 0) -> np.ndarray:
    """Piecewise polynomials at times ``t``: ``coefficients`` (..., pieces, n + 1), each piece in
    the time since its own start, ``breaks`` (..., pieces + 1) where the pieces start and the
    last ends (s), ``t`` (s) broadcast against the leading shape (...). ``derivative`` as in
    :func:`evaluate`. One piece needs no search.

    >>> c = [[[0.0, 0.0, 50.0], [25.0, 50.0, -50.0]]]   # speeds up at 100 °/s² for 0.5 s, then slows down
    >>> evaluate_pieces(c, [[0.0, 0.5, 1.0]], [[0.25], [0.5], [1.0]], 1)
    array([[25.],
           [50.],
           [ 0.]])
    """
    c = np.asarray(coefficients, dtype=float)
    b = np.asarray(breaks, dtype=float)
    t = np.asarray(t, dtype=float)
    _check_derivative(derivative)
    d = _derivative_coefficients(c, derivative)
    if c.shape[-2] == 1:
        return _horner(d[..., 0, :], t, outer=False)
    lead = np.broadcast_shapes(t.shape, b.shape[:-1])
    b = np.broadcast_to(b, lead + b.shape[-1:])
    index = piece_index(b, t)[..., None]
    start = np.take_along_axis(b, index, axis=-1)[..., 0]
    d = np.take_along_axis(np.broadcast_to(d, lead + d.shape[-2:]), index[..., None], axis=-2)[..., 0, :]
    return _horner(d, t - start, outer=False)


def shift_origin(coefficients, s) -> np.ndarray:
    """The same polynomials counted from ``s`` later: the coefficients of p(t + s), which at t = 0
    is p at ``s`` (s broadcast against the leading shape). Used to cut a piece where another
    joint's piece begins.

    >>> shift_origin([0.0, 0.0, 1.0], 2.0)      # t² from t = 2: 4 + 4 t + t²
    array([4., 4., 1.])
    """
    c = np.asarray(coefficients, dtype=float)
    s = np.asarray(s, dtype=float)[..., None]
    n = c.shape[-1]
    out = np.zeros(np.broadcast_shapes(c.shape, s.shape))
    for k in range(n):  # c_k (t + s)^k = sum over m <= k of C(k, m) s^(k - m) c_k t^m
        for m in range(k + 1):
            out[..., m] += math.comb(k, m) * c[..., k] * s[..., 0] ** (k - m)
    return out
