"""The result of planning many moves in one call: :class:`MoveBatch`, plain arrays with one row
per move (made by :func:`morolab.ptp_many`). Row i holds exactly what ``ml.ptp`` and
``ml.schedule`` give for move i alone; a move they would refuse is marked, with their reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .profiles import Segment, peak_speeds
from .trajectory import Schedule, Trajectory

__all__ = ["MoveBatch", "Reasons"]


class Reasons(Sequence):
    """Why each move was refused ("" for a planned move), worded on first reading: the words for
    an unreachable pose cost an IK explanation each, which a map of thousands of targets need
    not pay unless someone asks."""

    def __init__(self, texts: list[str], later: dict[int, Callable[[], str]] | None = None):
        self._texts = list(texts)
        self._later = dict(later or {})

    def __len__(self) -> int:
        return len(self._texts)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if i in self._later or (i < 0 and i + len(self) in self._later):
            k = i % len(self)
            self._texts[k] = self._later.pop(k)()
        return self._texts[i]

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and len(other) == len(self) and all(a == b for a, b in zip(self, other))

    def __repr__(self) -> str:
        return f"Reasons({len(self)} moves, {sum(1 for i in range(len(self)) if i in self._later or self._texts[i])} refused)"


@dataclass(frozen=True, repr=False)
class MoveBatch:
    """N synchronised point-to-point moves and their schedules, as arrays.

    Per move (first axis N): ``start`` and ``goal`` (°, joints; a joint held for moving less
    than a step keeps its start), ``moving``, ``t1`` (s, NaN where refused) and ``t1_max`` (s),
    the boundary velocities ``v0``, ``v1`` and accelerations ``a0``, ``a1``, and the polynomial
    ``coefficients`` (N, joints, 4 or 6). Per move and slot (N, k, joints): the schedule's
    ``planned`` and commanded ``velocity``, ``pwm`` and ``raised``; ``slot_t`` and ``sample_t``
    (N, k). ``ok`` marks the moves that were planned; ``reasons[i]`` says why move i was
    refused (the single call's error message) and ``errors[i]`` names that error.

    >>> import morolab as ml
    >>> batch = ml.ptp_many([0, 0, 0], [[53, 18, 30], [10, 0.4, 5], [0.2, 0, 0]], slots=10)
    >>> batch
    MoveBatch(3 cubic PTP moves, 3 joints, k = 10: 2 planned, 1 refused; t1 0.1812 to 0.6524 s)
    >>> batch.refused
    [(2, 'NoMotionError', 'no joint moves at least 1° in this move: from [0.0, 0.0, 0.0] to [0.2, 0.0, 0.0]. Drop the repeated point or move it further.')]
    >>> batch.pwm[0, :3]
    array([[ 9,  8,  8],
           [17,  8,  9],
           [23,  8, 11]])
    >>> batch.trajectory(0)
    Trajectory(cubic, 3 joints, 1 segment, 0.6524 s (t1,max 0.6524 s), [0, 0, 0]° -> [53, 18, 30]°)
    """

    profile: str
    servos: tuple
    boundary_margin: float
    slots: int
    sampling: str
    start: np.ndarray
    goal: np.ndarray
    moving: np.ndarray
    t1: np.ndarray
    t1_max: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    a0: np.ndarray
    a1: np.ndarray
    coefficients: np.ndarray
    slot_t: np.ndarray
    sample_t: np.ndarray
    planned: np.ndarray
    velocity: np.ndarray
    pwm: np.ndarray
    raised: np.ndarray
    ok: np.ndarray
    reasons: Sequence[str]
    errors: tuple[type | None, ...]
    notes: tuple[tuple[str, ...], ...] = field(default=())
    robot: Any = None
    poses: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ok)

    @property
    def joints(self) -> int:
        return self.start.shape[1]

    @property
    def refused(self) -> list[tuple[int, str, str]]:
        """(index, error name, reason) of every move that was not planned."""
        return [(int(i), self.errors[i].__name__, self.reasons[i]) for i in np.flatnonzero(~self.ok)]

    def peak_velocity(self) -> np.ndarray:
        """The largest |v| (°/s) of each joint in each move, shape (N, joints); NaN where refused."""
        peaks = peak_speeds(np.nan_to_num(self.coefficients), np.where(self.ok, self.t1, 1.0)[:, None])
        return np.where(self.ok[:, None], peaks, np.nan)

    def _planned(self, i: int) -> int:
        if not -len(self) <= i < len(self):
            raise IndexError(f"move {i} is not in this batch of {len(self)}.")
        i = i % len(self)
        if not self.ok[i]:
            raise self.errors[i](self.reasons[i])
        return i

    def trajectory(self, i: int) -> Trajectory:
        """Move i as the Trajectory ``ml.ptp`` gives for it alone (its error if it was refused)."""
        i = self._planned(i)
        seg = Segment(self.profile, self.coefficients[i], float(self.t1[i]), self.start[i], self.goal[i],
                      self.v0[i], self.v1[i], self.a0[i], self.a1[i])
        poses = None if self.poses is None else self.poses[i]
        return Trajectory((seg,), self.servos, self.moving[i][None, :], self.t1_max[i : i + 1],
                          self.boundary_margin, self.notes[i] if self.notes else (), self.robot, poses)

    def schedule(self, i: int) -> Schedule:
        """Move i's Schedule, as ``ml.schedule(ml.ptp(...), slots)`` gives it."""
        i = self._planned(i)
        return Schedule(self.slot_t[i], self.sample_t[i], self.planned[i], self.velocity[i], self.pwm[i],
                        self.raised[i], np.zeros(self.slots, dtype=int), float(self.t1[i]), self.slots,
                        self.sampling, self.servos, start=self.start[i].copy(), goal=self.goal[i].copy(),
                        robot=self.robot)

    def schedules(self) -> list[Schedule]:
        """The Schedule of every planned move, in order."""
        return [self.schedule(int(i)) for i in np.flatnonzero(self.ok)]

    def to_dict(self) -> dict:
        """Plain lists for JSON (refused moves keep their row, with NaN turned into None)."""

        def plain(a):
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, np.nan).tolist()

        return {
            "profile": self.profile,
            "slots": self.slots,
            "sampling": self.sampling,
            "start": self.start.tolist(),
            "goal": self.goal.tolist(),
            "t1": [None if not ok else float(t) for ok, t in zip(self.ok, self.t1)],
            "t1_max": plain(self.t1_max),
            "pwm": self.pwm.tolist(),
            "ok": self.ok.tolist(),
            "refused": [{"move": i, "error": e, "reason": r} for i, e, r in self.refused],
        }

    def plot(self, **kwargs):
        """Histograms of the travel times and of each joint's peak velocity; returns the Figure."""
        from .viz import plot_move_batch

        return plot_move_batch(self, **kwargs)

    def __repr__(self) -> str:
        n = len(self)
        planned = int(self.ok.sum())
        span = ""
        if planned:
            t = self.t1[self.ok]
            span = f"; t1 {t.min():.4g} to {t.max():.4g} s"
        return (
            f"MoveBatch({n} {self.profile} PTP move{'' if n == 1 else 's'}, {self.joints} joints, "
            f"k = {self.slots}: {planned} planned, {n - planned} refused{span})"
        )
