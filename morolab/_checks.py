"""Input validation shared by every public function (private module).

Each helper turns what a student may pass (a number, a list, a numpy array) into a clean float
array, or raises :class:`~morolab.errors.InvalidInputError` naming the argument, the value and
what was expected.
"""

from __future__ import annotations

import numbers
from typing import Any, Sequence

import numpy as np

from .errors import InvalidInputError


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def as_float_array(value: Any, name: str, *, unit: str = "") -> np.ndarray:
    """Return ``value`` as a float ndarray, refusing non-numbers, NaN and infinities."""
    if isinstance(value, (str, bytes)):
        raise InvalidInputError(f"{name} must be a number or an array of numbers, got the text {value!r}.")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"{name} must be a number or an array of numbers, got {_describe(value)}."
        ) from None
    if arr.dtype == object:  # pragma: no cover - numpy raises above for ragged input
        raise InvalidInputError(f"{name} must be numeric, got {_describe(value)}.")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad)[0]
        pos = f" at index {tuple(int(i) for i in where)}" if arr.ndim else ""
        raise InvalidInputError(
            f"{name} must be finite{f' ({unit})' if unit else ''}, got {arr[tuple(where)] if arr.ndim else float(arr)}{pos}: "
            "replace NaN or infinite values with real numbers."
        )
    return arr


def as_scalar(value: Any, name: str, *, unit: str = "") -> float:
    """Return ``value`` as a finite float; arrays of more than one element are refused."""
    arr = as_float_array(value, name, unit=unit)
    if arr.size != 1:
        raise InvalidInputError(f"{name} must be a single number, got an array of shape {arr.shape}.")
    return float(arr.reshape(()))


def as_positive(value: Any, name: str, *, unit: str = "s", why: str = "") -> float:
    """A finite number strictly greater than zero."""
    x = as_scalar(value, name, unit=unit)
    if x <= 0:
        hint = f": {why}" if why else "."
        raise InvalidInputError(f"{name} must be a positive {_unit_word(unit)}, got {x}{hint}")
    return x


def _unit_word(unit: str) -> str:
    return {"s": "time in seconds", "mm": "length in millimetres", "°/s": "velocity in °/s"}.get(
        unit, f"number ({unit})" if unit else "number"
    )


def as_vector(value: Any, name: str, *, length: int | None = None, unit: str = "°") -> np.ndarray:
    """A 1-D float array (a scalar becomes length 1), optionally of a given length."""
    arr = as_float_array(value, name, unit=unit)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise InvalidInputError(
            f"{name} must be a flat list with one value per joint, got an array of shape {arr.shape}."
        )
    if arr.size == 0:
        raise InvalidInputError(f"{name} is empty: give one value per joint.")
    if length is not None and arr.size != length:
        raise InvalidInputError(
            f"{name} has {arr.size} value{'s' if arr.size != 1 else ''} but {length} "
            f"{'were' if length != 1 else 'was'} expected (one per joint)."
        )
    return arr


def as_count(value: Any, name: str, *, minimum: int = 1) -> int:
    """A whole number >= ``minimum`` (bools and fractional numbers are refused)."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise InvalidInputError(f"{name} must be a whole number >= {minimum}, got {_describe(value)}.")
    value = int(value)
    if value < minimum:
        raise InvalidInputError(f"{name} must be at least {minimum}, got {value}.")
    return value


def as_choice(value: Any, name: str, choices: Sequence[str]) -> str:
    """One of a fixed set of words."""
    if not isinstance(value, str) or value not in choices:
        options = ", ".join(repr(c) for c in choices)
        raise InvalidInputError(f"{name} must be one of {options}, got {_describe(value)}.")
    return value
