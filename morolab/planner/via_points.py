"""Velocities at via points, paper eq 18-19: written once, used by the public
:func:`via_velocities` and by the planner for what the robot really does."""

from __future__ import annotations

import numpy as np

from .._checks import as_float_array, as_vector
from ..errors import InvalidInputError

__all__ = ["via_velocities", "through_velocities"]


def through_velocities(slopes: np.ndarray, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq 18-19 on per-segment ``slopes`` d_k (shape (segments, joints), °/s).

    At the via point between segments k-1 and k a joint keeps ``(d_{k-1} + d_k) / 2`` where it
    goes on in the same direction, and gets ``rest`` (shape (segments, joints): the speed it has
    to start or stop at in that segment) where it turns back or rests on either side.
    Returns each segment's start and end velocity; a move's two ends get ``rest``.
    """
    v_start, v_end = rest.astype(float), rest.astype(float)
    direction = np.sign(slopes)
    through = (direction[:-1] == direction[1:]) & (direction[1:] != 0)
    mean = 0.5 * (slopes[:-1] + slopes[1:])
    v_end[:-1] = np.where(through, mean, rest[:-1])
    v_start[1:] = np.where(through, mean, rest[1:])
    return v_start, v_end


def via_velocities(q, t) -> np.ndarray:
    """Velocities at the via points by the heuristic of paper eq 18-19.

    ``q`` has shape (points, joints) (or (points,) for one joint), ``t`` the time (s) of each
    point. With the slopes ``d_k = (q_k - q_{k-1}) / (t_k - t_{k-1})``, the velocity at via
    point k is 0 where the direction changes (or a joint rests on either side) and
    ``(d_k + d_{k+1}) / 2`` where it keeps its direction. Start and end get 0.

    The planner uses the same rule (:func:`through_velocities`), with the joints' rest speed
    v_min - boundary_margin instead of 0 where they turn back.

    >>> import morolab as ml
    >>> ml.via_velocities([0, 10, 30, 20], [0, 1, 2, 3])
    array([ 0., 15.,  0.,  0.])
    """
    q = as_float_array(q, "q", unit="°")
    one_joint = q.ndim == 1
    if one_joint:
        q = q[:, None]
    if q.ndim != 2:
        raise InvalidInputError(f"q must have shape (points, joints), got {q.shape}.")
    t = as_vector(t, "t", length=q.shape[0], unit="s")
    if q.shape[0] < 2:
        raise InvalidInputError(f"need at least two points (start and goal), got {q.shape[0]}.")
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0))
        raise InvalidInputError(
            f"the times must increase from point to point, but t[{k + 1}] = {t[k + 1]:g} s "
            f"follows t[{k}] = {t[k]:g} s."
        )
    slopes = np.diff(q, axis=0) / dt[:, None]
    v_start, v_end = through_velocities(slopes, np.zeros_like(slopes))
    v = np.vstack([v_start, v_end[-1:]])
    return v[:, 0] if one_joint else v
