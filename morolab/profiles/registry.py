"""What a profile is, and the registry of the profiles there are.

A profile shapes each joint's move over a segment: given its boundary positions ``q0``, ``q1``
(°) and speeds ``v0``, ``v1`` (°/s) and the travel time ``t1`` (s), with its own parameters (a
trapezoid's cruise, an S-curve's limits), it gives each joint's polynomial :class:`Pieces`, its
peak speed and its lowest speed along the way. Everything downstream (the floor, the PWM, the
simulator, the relay's segments, the command line, the panels) works on the pieces and never
names a profile, so a new profile is one module: a :class:`Profile` subclass with its math,
registered with :func:`register_profile`.

>>> import morolab as ml
>>> list(ml.profiles.PROFILES)[:5]           # the package's own, in the order they register
['cubic', 'quintic', 'trapezoid', 'scurve', 'spline']
>>> ml.profile("trapezoid", cruise=1.5)
Trapezoid(cruise=1.5, accel=None)
>>> str(ml.profile("trapezoid", cruise=1.8))     # the name, and the parameters not at their defaults
'trapezoid(cruise=1.8)'
"""

from __future__ import annotations

import dataclasses
import math
import re
from abc import ABC, abstractmethod
from types import MappingProxyType
from typing import Any, ClassVar, NamedTuple

import numpy as np

from ..errors import InvalidInputError
from .polynomials import _horner_terms, evaluate_pieces, lowest_speeds, peak_speeds, piece_index, shift_origin

__all__ = ["Pieces", "one_piece", "ShapeProblems", "Profile", "PROFILES", "register_profile", "unregister_profile",
           "profile", "parameters", "parameter"]


class Pieces(NamedTuple):
    """Each joint's polynomial pieces over a segment, as plain arrays.

    ``breaks`` (..., joints, pieces + 1): where each piece starts, and the last one ends, in
    seconds from the segment's start (0 first, t1 last). ``coefficients`` (..., joints, pieces,
    n + 1): each piece a polynomial in the time since its own start, ascending powers. A
    profile of one polynomial per joint (cubic, quintic) has one piece; a trapezoid three; an
    S-curve seven; pieces may be of zero length.

    >>> import morolab as ml
    >>> q0, q1, v0, v1, t1 = np.array([[0.0]]), np.array([[30.0]]), np.zeros((1, 1)), np.zeros((1, 1)), np.array([1.0])
    >>> pieces = ml.profile("trapezoid").pieces(q0, q1, v0, v1, t1)     # one segment, one joint
    >>> pieces.breaks.round(4)              # a third of t1 to speed up, a third to slow down
    array([[[0.    , 0.3333, 0.6667, 1.    ]]])
    >>> pieces.at(0.5, derivative=1)        # cruising at 1.5 times the mean speed
    array([[45.]])
    """

    breaks: np.ndarray
    coefficients: np.ndarray

    @property
    def count(self) -> int:
        """Pieces per joint."""
        return self.coefficients.shape[-2]

    @property
    def lengths(self) -> np.ndarray:
        """Each piece's duration (s): shape (..., joints, pieces)."""
        return self.breaks[..., 1:] - self.breaks[..., :-1]

    def take(self, rows) -> "Pieces":
        """The pieces of some segments (an index or mask on the first axis)."""
        return Pieces(self.breaks[rows], self.coefficients[rows])

    def at(self, t, derivative: int = 0) -> np.ndarray:
        """Each joint's position (or ``derivative``) at times ``t`` (s from the segment's start),
        ``t`` broadcast against the leading shape (..., joints)."""
        return evaluate_pieces(self.coefficients, self.breaks, t, derivative)

    def between(self, times) -> np.ndarray:
        """One segment's pieces (breaks (joints, pieces + 1)) cut at common ``times`` (s, from 0
        to the end, ascending): every joint's polynomial on each interval between them, in the
        time since the interval's start, (intervals, joints, n + 1); each the piece that holds
        the interval's middle, so a time between two breaks of a piece costs nothing. With every
        joint's breaks among the times, each interval is one polynomial for all joints, as the
        relay's segments are."""
        times = np.asarray(times, dtype=float)
        middle = (times[:-1] + times[1:])[:, None] / 2  # (intervals, 1) against (joints,)
        index = piece_index(self.breaks, middle)[..., None]  # (intervals, joints, 1)
        joints = np.arange(self.breaks.shape[0])
        start = self.breaks[joints, index[..., 0]]
        return shift_origin(self.coefficients[joints, index[..., 0]], times[:-1, None] - start)


def one_piece(coefficients: np.ndarray, t1) -> Pieces:
    """The pieces of a profile of one polynomial per joint: ``coefficients`` (S, J, n + 1), each
    from 0 to its ``t1`` (s, broadcast against (S, J)). The breaks are a read-only view that
    repeats each t1 across the joints (a batch of ten thousand moves makes no array for them)."""
    end = np.asarray(t1, dtype=float)
    pair = np.zeros(end.shape + (2,))  # (0, t1), as small as t1 is
    pair[..., 1] = end
    return Pieces(np.broadcast_to(pair, coefficients.shape[:-1] + (2,)), coefficients[..., None, :])


class ShapeProblems(NamedTuple):
    """The joints a profile cannot shape within its parameters: ``joints`` (segments, joints),
    and ``numbers``, arrays of that shape whose values at one joint are what the profile's
    :meth:`~Profile.problem_words` say why with."""

    joints: np.ndarray
    numbers: dict


@dataclasses.dataclass(frozen=True)
class Profile(ABC):
    """The interface every profile meets. A subclass is a frozen dataclass whose fields are its
    parameters (checked in ``__post_init__``), with class attributes ``name`` (the word it is
    registered and chosen by), ``degree`` (of its pieces' polynomials, at most 5) and
    ``pieces_per_joint``.

    Every method takes the boundary values of S segments of J joints: ``q0``, ``q1``, ``v0``,
    ``v1`` of shape (S, J) and ``t1`` of shape (S,); a joint whose ``q1`` equals its ``q0``
    does not move. Only :meth:`pieces` must be written; the others derive from it, and a
    profile overrides them with its closed forms where it has them.
    """

    name: ClassVar[str] = ""
    degree: ClassVar[int] = 3
    pieces_per_joint: ClassVar[int] = 1

    @abstractmethod
    def pieces(self, q0, q1, v0, v1, t1) -> Pieces:
        """Each joint's pieces: breaks (S, J, pieces + 1) and coefficients (S, J, pieces,
        degree + 1), starting at (q0, v0) and ending at (q1, v1) after t1."""

    def peak_speed(self, q0, q1, v0, v1, t1, pieces: Pieces | None = None) -> np.ndarray:
        """The largest |v| (°/s) of each joint over the segment, (S, J): exact, from the pieces
        (``pieces``, where the caller has made them already)."""
        p = self.pieces(q0, q1, v0, v1, t1) if pieces is None else pieces
        return peak_speeds(p.coefficients, p.lengths).max(axis=-1)

    def lowest_speed(self, q0, q1, v0, v1, t1, pieces: Pieces | None = None) -> np.ndarray:
        """The lowest speed (°/s) of each joint along its way (the sign of q1 - q0; forwards for a
        joint that stays), (S, J): negative where it turns back inside the segment. Exact, from
        the pieces (``pieces``, where the caller has made them already)."""
        p = self.pieces(q0, q1, v0, v1, t1) if pieces is None else pieces
        way = np.where(np.asarray(q1, dtype=float) < q0, -1.0, 1.0)[..., None]  # a joint that stays: forwards
        return lowest_speeds(p.coefficients, p.lengths, way).min(axis=-1)

    def end_accelerations(self, pieces: Pieces) -> tuple[np.ndarray, np.ndarray]:
        """The accelerations (°/s²) each joint starts and ends with, (S, J)."""
        c = pieces.coefficients
        if c.shape[-1] < 3:
            zero = np.zeros(c.shape[:-2])
            return zero, zero.copy()
        last = c[..., -1, :]
        terms = [last[..., k] * float(k * (k - 1)) for k in range(2, c.shape[-1])]  # a = 2 c2 + 6 c3 t + ...
        end = pieces.breaks[..., -1] if pieces.count == 1 else pieces.breaks[..., -1] - pieces.breaks[..., -2]
        return 2 * c[..., 0, 2], _horner_terms(terms, end, end.shape)

    def problems(self, q0, q1, v0, v1, t1) -> ShapeProblems | None:
        """The joints this profile cannot shape within its parameters (None: it shapes them all)."""
        return None

    def problem_words(self, joint: int, where: str, **numbers) -> str:
        """Why the profile cannot shape ``joint`` (numbered from 0) ``where`` (" in segment 2",
        or ""), from that joint's :class:`ShapeProblems` numbers."""
        raise NotImplementedError(f"the {self.name} profile reports problems but does not word them")

    def via_velocities(self, slopes: np.ndarray, times: np.ndarray, rest: np.ndarray):
        """The velocities each segment of a continuous move starts and ends with, ``(v_start,
        v_end)`` (S, J), from the segments' ``slopes`` Δq / t1 (°/s), ``times`` (s) and the
        ``rest`` speed each joint starts and stops at (signed with its direction); None for the
        planner's eq 18-19, the paper's heuristic, which every profile but a spline takes."""
        return None

    def __str__(self) -> str:
        """The name, with the parameters that differ from their defaults."""
        fields = dataclasses.fields(self)
        if not fields:
            return self.name
        default = _default(type(self))
        changed = [f"{f.name}={getattr(self, f.name)!r}" for f in fields
                   if getattr(self, f.name) != getattr(default, f.name)]
        return f"{self.name}({', '.join(changed)})" if changed else self.name


_DEFAULTS: dict[type, Profile] = {}


def _default(cls: type[Profile]) -> Profile:
    """A profile with its default parameters (made once per class: profiles are frozen)."""
    if cls not in _DEFAULTS:
        _DEFAULTS[cls] = cls()
    return _DEFAULTS[cls]


_REGISTRY: dict[str, type[Profile]] = {}
#: The registered profiles, by name (read-only: :func:`register_profile` adds one).
PROFILES = MappingProxyType(_REGISTRY)
_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


def register_profile(cls: type[Profile]) -> type[Profile]:
    """Register a :class:`Profile` subclass under its ``name`` (use it as a class decorator).
    From then on every planning call, ``ptp_many``, the command line's ``--profile`` and the
    panels take it. Registering the same class again (a module run twice) replaces it; another
    class under a taken name is refused.

    >>> import dataclasses, numpy as np, morolab as ml
    >>> @ml.register_profile
    ... @dataclasses.dataclass(frozen=True)
    ... class Line(ml.Profile):
    ...     '''Constant speed Δq / t1 (the boundary speeds are ignored).'''
    ...     name = "constant"
    ...     degree = 1
    ...     def pieces(self, q0, q1, v0, v1, t1):
    ...         t = np.broadcast_to(np.asarray(t1, float)[:, None], np.shape(q0))
    ...         c = np.stack([q0, (np.asarray(q1) - q0) / t], axis=-1)[..., None, :]
    ...         return ml.profiles.Pieces(np.stack([0 * t, t], axis=-1), c)
    >>> ml.ptp([0], [10], profile="constant").at(0.1).v
    array([27.59])
    >>> ml.profiles.unregister_profile("constant")
    """
    if not (isinstance(cls, type) and issubclass(cls, Profile)) or not dataclasses.is_dataclass(cls):
        raise InvalidInputError(f"register_profile takes a frozen dataclass that subclasses ml.Profile, got {cls!r}.")
    name = getattr(cls, "name", "")
    if not isinstance(name, str) or not _NAME.match(name):
        raise InvalidInputError(f"a profile's name must be a lowercase word (letters, digits, _), got {name!r}.")
    if not isinstance(cls.degree, int) or not 1 <= cls.degree <= 5:
        raise InvalidInputError(f"profile {name!r}: degree must be a whole number from 1 to 5, got {cls.degree!r}.")
    if not isinstance(cls.pieces_per_joint, int) or cls.pieces_per_joint < 1:
        raise InvalidInputError(
            f"profile {name!r}: pieces_per_joint must be a whole number >= 1, got {cls.pieces_per_joint!r}.")
    taken = _REGISTRY.get(name)
    if taken is not None and (taken.__module__, taken.__qualname__) != (cls.__module__, cls.__qualname__):
        raise InvalidInputError(
            f"a profile named {name!r} is registered already ({taken.__module__}.{taken.__qualname__}).")
    _REGISTRY[name] = cls
    _DEFAULTS.pop(cls, None)
    return cls


def unregister_profile(name: str) -> None:
    """Remove a registered profile (for tests and lessons that add one for a while)."""
    if _REGISTRY.pop(name, None) is None:
        raise InvalidInputError(f"no profile named {name!r} is registered: {_names()}.")


def _names() -> str:
    return ", ".join(repr(n) for n in _REGISTRY)


def parameters(kind: str | type[Profile]) -> dict[str, Any]:
    """A profile's parameters and their defaults, by name."""
    cls = _REGISTRY[kind] if isinstance(kind, str) else kind
    return {f.name: f.default for f in dataclasses.fields(cls)}


def profile(spec: Any = "cubic", **params) -> Profile:
    """The profile named ``spec`` with ``params`` (its own parameters), checked; a Profile
    passes through as it is.

    >>> import morolab as ml
    >>> ml.profile("scurve", jerk=20000)
    SCurve(accel=2000.0, jerk=20000.0)
    >>> ml.profile("trapezoid", cruse=1.5)
    Traceback (most recent call last):
    ...
    morolab.errors.InvalidInputError: the trapezoid profile has no parameter 'cruse': its parameters are cruise, accel.
    """
    if isinstance(spec, Profile):
        if params:
            raise InvalidInputError(
                f"give a profile's parameters by name, ml.profile('{spec.name}', ...), not beside a Profile.")
        return spec
    cls = _REGISTRY.get(spec) if isinstance(spec, str) else None
    if cls is None:
        raise InvalidInputError(f"profile must be one of {_names()} (or a Profile), got {spec!r}.")
    known = parameters(cls)
    unknown = [p for p in params if p not in known]
    if unknown:
        listed = ", ".join(known) if known else "none"
        raise InvalidInputError(f"the {cls.name} profile has no parameter {unknown[0]!r}: its parameters are {listed}.")
    return cls(**params) if params else _default(cls)


def parameter(value: Any, name: str, owner: str, *, unit: str, optional: bool = False, above: float = 0.0,
              most: float = math.inf) -> float | None:
    """A profile's parameter as a float in (``above``, ``most``], or None where ``optional``;
    anything else is refused naming the profile, the parameter and its range."""
    if value is None and optional:
        return None
    number = not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))
    if not number or not math.isfinite(value) or not above < value <= most:
        limit = f"more than {above:g}" + ("" if math.isinf(most) else f" and at most {most:g}")
        raise InvalidInputError(f"the {owner} profile's {name} must be a number {limit} ({unit}), got {value!r}.")
    return float(value)
