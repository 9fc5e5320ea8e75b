"""The result of planning many moves in one call: :class:`MoveBatch`, plain arrays with one row
per move (made by :func:`morolab.ptp_many`). Row i holds exactly what ``ml.ptp`` and
``ml.schedule`` give for move i alone; a move they would refuse is marked, with their reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import InvalidInputError
from .profiles import Pieces, Segment, peak_speeds
from .trajectory import Schedule, Trajectory

__all__ = ["MoveBatch", "Reasons", "Refusal", "Notes", "Note"]


def _row(numbers: Mapping[str, np.ndarray], k: int) -> dict:
    """Row k of each array of ``numbers``, by name: one move's numbers, as its words take them."""
    return {name: values[k] for name, values in numbers.items()}


@dataclass(frozen=True)
class Refusal:
    """One way moves are refused: the ``error`` the single call raises and the ``words`` it
    says, a function of one move's ``numbers``. Each array of ``numbers`` holds one row per move
    of the batch, or, with ``rows`` (move indices, ascending), one row per move listed there.

    >>> import numpy as np
    >>> too_long = Refusal(ValueError, lambda t: f"t = {t:g} s is too long", {"t": np.array([2.5, 4.0])},
    ...                    rows=np.array([3, 7]))
    >>> too_long.reason(7)
    't = 4 s is too long'
    """

    error: type
    words: Callable[..., str]
    numbers: Mapping[str, np.ndarray]
    rows: np.ndarray | None = None

    def reason(self, i: int) -> str:
        """The sentence for move i (one of ``rows``, when they are given)."""
        return self.words(**_row(self.numbers, i if self.rows is None else int(np.searchsorted(self.rows, i))))


class _Worded(Sequence):
    """A sentence (or tuple of them) per move, worded on first reading and kept."""

    def __init__(self, n: int):
        self._n, self._read = n, {}

    def _words(self, i: int):
        raise NotImplementedError  # pragma: no cover - each subclass words its moves

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self._n))]
        if not -self._n <= i < self._n:
            raise IndexError(f"move {i} is not in this batch of {self._n}.")
        i = int(i) % self._n
        if i not in self._read:
            self._read[i] = self._words(i)
        return self._read[i]

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and len(other) == len(self) and all(a == b for a, b in zip(self, other))


class Reasons(_Worded):
    """Why each move was refused ("" for a planned move), the single call's error message.

    Kept as a code per move, ``codes`` (0: planned; c: refused for ``kinds[c - 1]``, a
    :class:`Refusal` holding the numbers in arrays), and worded only when read: a batch of ten
    thousand moves pays nothing for the sentences nobody asks for. ``errors[i]`` is the error
    class of move i (None for a planned move).

    >>> import morolab as ml
    >>> reasons = ml.ptp_many([0, 0, 0], [[53, 18, 30], [90, 1, 1], [0.2, 0, 0]]).reasons
    >>> reasons
    Reasons(3 moves, 2 refused)
    >>> reasons.codes, [kind.error.__name__ for kind in reasons.kinds]
    (array([0, 2, 1], dtype=uint8), ['NoMotionError', 'MotorLimitError'])
    >>> reasons[1].split(", but")[0]
    'joint 1 would need 3712.2 °/s to move 90° in 0.03625 s'
    >>> reasons.errors[1].__name__, reasons[0]
    ('MotorLimitError', '')
    """

    def __init__(self, codes: np.ndarray, kinds: Sequence[Refusal]):
        super().__init__(len(codes))
        self.codes = np.asarray(codes)
        self.kinds = tuple(kinds)
        self.errors = _Errors(self.codes, (None,) + tuple(k.error for k in self.kinds))

    def _words(self, i: int) -> str:
        code = int(self.codes[i])
        return self.kinds[code - 1].reason(i) if code else ""

    def __repr__(self) -> str:
        return f"Reasons({len(self)} moves, {int(np.count_nonzero(self.codes))} refused)"


class _Errors(Sequence):
    """The error class of each move's code (None for a planned move)."""

    def __init__(self, codes: np.ndarray, classes: tuple):
        self._codes, self._classes = codes, classes

    def __len__(self) -> int:
        return len(self._codes)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._classes[c] for c in self._codes[i]]
        return self._classes[self._codes[i]]

    def __iter__(self):
        return iter(np.array(self._classes, dtype=object)[self._codes].tolist())

    def __repr__(self) -> str:
        return repr(tuple(self))


@dataclass(frozen=True)
class Note:
    """One more note some moves get: the moves ``rows`` (ascending), the sentence ``words`` says
    from one move's ``numbers`` (arrays with one row per move listed)."""

    rows: np.ndarray
    words: Callable[..., str]
    numbers: Mapping[str, np.ndarray]

    def on(self, i: int) -> tuple[str, ...]:
        """The sentence for move i, or () where it has none."""
        k = int(np.searchsorted(self.rows, i))
        return (self.words(**_row(self.numbers, k)),) if k < len(self.rows) and self.rows[k] == i else ()


class Notes(_Worded):
    """The notes on each move (a tuple of sentences; () where it has none): first on its held
    joints, the moves ``held`` (a mask), worded when read by ``words`` from one move's
    ``numbers``, arrays with one row per move; then each of ``more`` (:class:`Note`)."""

    def __init__(self, held: np.ndarray, words: Callable[..., tuple[str, ...]], numbers: Mapping[str, np.ndarray],
                 more: Sequence[Note] = ()):
        super().__init__(len(held))
        self.held, self.words, self.numbers, self.more = held, words, numbers, tuple(more)

    def _words(self, i: int) -> tuple[str, ...]:
        held = self.words(**_row(self.numbers, i)) if self.held[i] else ()
        return held + tuple(sentence for note in self.more for sentence in note.on(i))

    def __repr__(self) -> str:
        return f"Notes({len(self)} moves, {int(np.count_nonzero(self.held))} with held joints)"


@dataclass(frozen=True, repr=False)
class MoveBatch:
    """N synchronised point-to-point moves and their schedules, as arrays.

    Per move (first axis N): ``start`` and ``goal`` (°, joints; a joint held for moving less
    than a step keeps its start), ``moving``, ``t1`` (s, NaN where refused) and ``t1_max`` (s),
    the boundary velocities ``v0``, ``v1`` and accelerations ``a0``, ``a1``, and each joint's
    ``pieces`` (breaks (N, joints, pieces + 1), coefficients (N, joints, pieces, n + 1); for a
    profile of one polynomial per joint also ``coefficients``, (N, joints, 4 or 6)). Per move
    and slot (N, k, joints): the schedule's
    ``planned`` and commanded ``velocity``, ``pwm`` and ``raised``; ``slot_t`` and ``sample_t``
    (N, k). ``ok`` marks the moves that were planned; ``reasons[i]`` says why move i was
    refused (the single call's error message, worded when read from a code per move and its
    numbers: :class:`Reasons`) and ``errors[i]`` names that error; ``notes[i]`` holds the
    notes ``ml.ptp`` makes on the move's held joints.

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
    pieces: Pieces
    slot_t: np.ndarray
    sample_t: np.ndarray
    planned: np.ndarray
    velocity: np.ndarray
    pwm: np.ndarray
    raised: np.ndarray
    ok: np.ndarray
    reasons: Reasons
    notes: Sequence[tuple[str, ...]] = field(default=())
    robot: Any = None
    poses: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ok)

    @property
    def joints(self) -> int:
        return self.start.shape[1]

    @property
    def errors(self) -> Sequence[type | None]:
        """The error class each move was refused with (None for a planned move)."""
        return self.reasons.errors

    @property
    def refused(self) -> list[tuple[int, str, str]]:
        """(index, error name, reason) of every move that was not planned."""
        return [(int(i), self.errors[i].__name__, self.reasons[i]) for i in np.flatnonzero(~self.ok)]

    @property
    def coefficients(self) -> np.ndarray:
        """Each move's polynomial per joint, (N, joints, n + 1), for a profile of one piece per
        joint (NaN where refused); a piecewise profile's batch has :attr:`pieces`."""
        if self.pieces.count != 1:
            raise InvalidInputError(
                f"a {self.profile} batch has {self.pieces.count} pieces per joint, not one polynomial: read "
                "batch.pieces (their breaks and coefficients)."
            )
        return self.pieces.coefficients[:, :, 0, :]

    def peak_velocity(self) -> np.ndarray:
        """The largest |v| (°/s) of each joint in each move, shape (N, joints); NaN where refused."""
        peaks = peak_speeds(np.nan_to_num(self.pieces.coefficients), self.pieces.lengths).max(axis=-1)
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
        seg = Segment(self.profile, self.pieces.take(i), float(self.t1[i]), self.start[i], self.goal[i],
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
        """Histograms of the travel times and of each joint's peak velocity; returns a :class:`~morolab.viz.Plot`."""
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
