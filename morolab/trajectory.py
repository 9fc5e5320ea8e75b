"""Result objects of the planner: :class:`Trajectory` (piecewise polynomials per joint) and
:class:`Schedule` (the PWM commands sent slot by slot).

Both are frozen dataclasses holding plain numpy arrays, with a readable repr, a ``.plot()`` that
returns a :class:`~morolab.viz.Plot`, and ``to_dict()`` for JSON. The planner (:mod:`morolab.planner`)
builds them; nothing here plans, and nothing here calls the planner: a Trajectory becomes a
Schedule by ``ml.schedule(trajectory, slots)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Iterator

import numpy as np

from ._checks import as_count, as_float_array
from .errors import InvalidInputError, UnreachableError
from .motor import Servo
from .profiles import Pieces, Segment, State, evaluate_pieces
from .robots import robot as get_robot

__all__ = ["Trajectory", "Schedule", "motion_limit_message"]


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


#: How a Schedule's repr names the three standard sampling instants; any other is quoted as given.
_SAMPLING_WORDS = {"midpoint": "slot midpoints", "start": "slot starts", "end": "slot ends"}


def _t1_max_text(limits: np.ndarray) -> str:
    """t1,max is always one segment's longest travel time (eq 16): one value, a list, or a range."""
    if limits.size == 1:
        return f"t1,max {limits[0]:.4g} s"
    if limits.size <= 3:
        return "t1,max per segment " + ", ".join(f"{x:.4g}" for x in limits) + " s"
    return f"t1,max per segment {limits.min():.4g} to {limits.max():.4g} s"


def motion_limit_message(robot, t: float, q: np.ndarray) -> str:
    """Why a move whose waypoints are inside ``robot``'s limits is refused: between them, at
    time ``t`` (s), its joints reach the angles ``q`` (°), outside the limits."""
    return (
        f"the planned motion breaks the {robot.name}'s limits at t = {t:.4g} s although every "
        f"waypoint is inside: {robot.limit_problem(q)}. Move the via points away from the "
        "limit, or use fewer of them."
    )


@dataclass(frozen=True, repr=False)
class Trajectory:
    """A synchronised move of every joint: one :class:`~morolab.profiles.Segment` (each joint's
    polynomial pieces) after another, each starting where the last one ended.

    ``moving[i, j]`` tells whether joint j moves in segment i (a joint that does not move gets
    no PWM); ``t1_max[i]`` is segment i's longest allowed travel time (eq 16); ``servos`` the
    calibration the plan was made for. Times are seconds from the start of the whole move.
    A move planned from poses also keeps its ``robot``, the task-space ``poses`` its waypoints
    came from, and for a linear move the ``path`` (a :class:`~morolab.planner.LinePath`).

    >>> import morolab as ml
    >>> move = ml.ptp([0, 0, 0], [53, 18, 30])
    >>> move
    Trajectory(cubic, 3 joints, 1 segment, 0.6524 s (t1,max 0.6524 s), [0, 0, 0]° -> [53, 18, 30]°)
    >>> move.at(move.duration).q.round(6)
    array([53., 18., 30.])
    """

    segments: tuple[Segment, ...]
    servos: tuple[Servo, ...] | None = None
    moving: np.ndarray | None = None
    t1_max: np.ndarray | None = None
    boundary_margin: float | None = None
    notes: tuple[str, ...] = field(default=())
    robot: Any = None
    poses: np.ndarray | None = None
    path: Any = None

    def __post_init__(self) -> None:
        if not self.segments:
            raise InvalidInputError("a Trajectory needs at least one segment.")
        joints = {s.joints for s in self.segments}
        if len(joints) != 1:
            raise InvalidInputError(f"all segments must move the same joints, got joint counts {sorted(joints)}.")
        if self.moving is None:
            object.__setattr__(
                self, "moving", np.array([np.abs(s.q1 - s.q0) > 0 for s in self.segments])
            )

    # ---- shape and time ------------------------------------------------------------------
    @property
    def joints(self) -> int:
        return self.segments[0].joints

    @property
    def profile(self) -> str:
        kinds = {s.profile for s in self.segments}
        return kinds.pop() if len(kinds) == 1 else "mixed"

    @property
    def durations(self) -> np.ndarray:
        """Each segment's travel time t1 (s)."""
        return np.array([s.t1 for s in self.segments])

    @property
    def breaks(self) -> np.ndarray:
        """Start time of each segment, then the end time (s): length segments + 1."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    @property
    def duration(self) -> float:
        """Total travel time (s)."""
        return float(self.breaks[-1])

    @property
    def waypoints(self) -> np.ndarray:
        """Joint positions (°) at the breaks: shape (segments + 1, joints)."""
        return np.vstack([self.segments[0].q0] + [s.q1 for s in self.segments])

    # ---- evaluation ----------------------------------------------------------------------
    @cached_property
    def pieces(self) -> Pieces:
        """Every segment's pieces, stacked: breaks (segments, joints, pieces + 1), s from each
        segment's start, and coefficients (segments, joints, pieces, n + 1), ascending powers of
        the time since each piece's start. Segments of fewer pieces (or lower degree) are padded
        with pieces of zero length at their start (and zero coefficients on top)."""
        count = max(s.pieces.count for s in self.segments)
        width = max(s.pieces.coefficients.shape[-1] for s in self.segments)
        breaks = np.zeros((len(self.segments), self.joints, count + 1))
        stack = np.zeros((len(self.segments), self.joints, count, width))
        for i, s in enumerate(self.segments):
            pad = count - s.pieces.count
            breaks[i, :, pad:] = s.pieces.breaks
            stack[i, :, pad:, : s.pieces.coefficients.shape[-1]] = s.pieces.coefficients
            stack[i, :, :pad, : s.pieces.coefficients.shape[-1]] = s.pieces.coefficients[:, :1]  # its start, no time
        return Pieces(breaks, stack)

    @property
    def coefficients(self) -> np.ndarray:
        """Every segment's coefficients, shape (segments, joints, n + 1), ascending powers of the
        time since its segment's start (a cubic among quintics is padded with zeros), for a move of
        one polynomial per joint and segment; a piecewise profile's move has :attr:`pieces`."""
        pieces = self.pieces
        if pieces.count != 1:
            raise InvalidInputError(
                f"this {self.profile} move has {pieces.count} pieces per joint and segment, not one polynomial: "
                "read trajectory.pieces (their breaks and coefficients)."
            )
        return pieces.coefficients[:, :, 0, :]

    def at(self, t) -> State:
        """q (°), v (°/s), a (°/s²) and jerk (°/s³) at times ``t`` (s, from the move's start).

        A scalar ``t`` gives one value per joint; an array gives shape (times, joints). At a
        break between segments the later segment applies.

        >>> import morolab as ml
        >>> ml.ptp([0], [10], t1=0.3).at([0.0, 0.15, 0.3]).v.ravel().round(3)
        array([25. , 37.5, 25. ])
        """
        t = as_float_array(t, "t", unit="s")
        end = self.duration
        tol = 1e-9 * max(1.0, end)
        if (t < -tol).any() or (t > end + tol).any():
            bad = t[(t < -tol) | (t > end + tol)].flat[0]
            raise InvalidInputError(f"t = {bad:g} s is outside the move, which runs from 0 to {end:g} s.")
        t = np.clip(t, 0.0, end)
        breaks = self.breaks
        index = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(self.segments) - 1)
        local = (t - breaks[index])[..., None]  # each time against its own segment's pieces
        pieces = self.pieces
        c, b = pieces.coefficients[index], pieces.breaks[index]  # t.shape + (joints, pieces, ...)
        return State(t, *(evaluate_pieces(c, b, local, d) for d in range(4)))

    def sample(self, points: int = 200) -> State:
        """The state at ``points`` evenly spaced times from 0 to the end (for plots)."""
        points = as_count(points, "points", minimum=2)
        return self.at(np.linspace(0.0, self.duration, points))

    def on(self, robot) -> "Trajectory":
        """This joint-space move, for ``robot`` (a Robot or its name): the waypoints and the
        motion between them are checked against its joint limits, and the TCP becomes
        available (:meth:`tcp`, :meth:`plot_path`, a Recording's target).

        >>> import morolab as ml
        >>> ml.ptp([0, 0, 0], [53, 18, 30]).on("rrr-scara").tcp(0.0).round(2)
        array([210.42,   0.  ,   0.  ])
        """
        r = get_robot(robot)
        r.check_joints(self.waypoints, "the waypoints")
        # between in-limit waypoints the polynomials may still swing out (a via point near a limit)
        t = np.concatenate([begin + np.linspace(0, seg.t1, 33) for begin, seg in zip(self.breaks[:-1], self.segments)])
        q = self.at(t).q
        bad = ~r.within_limits(q)
        if bad.any():
            k = int(np.argmax(bad))
            raise UnreachableError(motion_limit_message(r, float(t[k]), q[k]))
        return replace(self, robot=r, poses=r.fk(self.waypoints))

    def tcp(self, t) -> np.ndarray:
        """The planned TCP pose at times ``t`` (s), through the robot's forward kinematics."""
        if self.robot is None:
            raise InvalidInputError(
                "this trajectory was planned in joint space without a robot: use trajectory.on(robot) "
                "(or plan from poses with robot=...) to follow its TCP."
            )
        return self.robot.fk(self.at(t).q)

    def peak_velocity(self) -> np.ndarray:
        """The largest |v| (°/s) of each joint over the whole move."""
        return np.max([s.peak_velocity() for s in self.segments], axis=0)

    # ---- drawing and saving --------------------------------------------------------------
    def __getattr__(self, name: str):
        if name == "schedule":  # the method this class once had: say where it went
            raise AttributeError(
                "a Trajectory is a result and does not plan: make its Schedule with "
                "ml.schedule(trajectory, slots=10)."
            )
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def plot(self, quantities: str = "qvaj", *, points: int = 400):
        """Stacked plots of position, velocity, acceleration and jerk per joint.

        ``quantities`` picks and orders the panels from ``q``, ``v``, ``a``, ``j``.
        Returns a :class:`~morolab.viz.Plot` (its figure, axes and lines).
        """
        from .viz import plot_trajectory

        return plot_trajectory(self, quantities, points=points)

    def plot_path(self, *, points: int = 400, ax=None):
        """The planned TCP path in the robot's view, with the waypoints (needs a robot)."""
        from .viz import plot_tcp_path

        return plot_tcp_path(self, points=points, ax=ax)

    def to_dict(self) -> dict:
        """Plain lists for JSON: per segment its duration, boundary values and pieces (and its
        coefficients, for a profile of one polynomial per joint)."""
        segments = []
        for i, s in enumerate(self.segments):
            segment = {
                "start": float(self.breaks[i]),
                "duration": s.t1,
                "t1_max": None if self.t1_max is None else float(self.t1_max[i]),
                "profile": s.profile,
                "q0": s.q0.tolist(),
                "q1": s.q1.tolist(),
                "v0": s.v0.tolist(),
                "v1": s.v1.tolist(),
                "a0": s.a0.tolist(),
                "a1": s.a1.tolist(),
                "moving": self.moving[i].tolist(),
                "breaks": s.pieces.breaks.tolist(),
                "pieces": s.pieces.coefficients.tolist(),
            }
            if s.pieces.count == 1:
                segment["coefficients"] = s.coefficients.tolist()
            segments.append(segment)
        return {
            "profile": self.profile,
            "joints": self.joints,
            "duration": self.duration,
            "boundary_margin": self.boundary_margin,
            "servo": None if self.servos is None else [s.name for s in self.servos],
            "segments": segments,
            "notes": list(self.notes),
            "robot": None if self.robot is None else self.robot.name,
            "joints_deg": self.waypoints.tolist(),
            "poses": None if self.poses is None else np.asarray(self.poses).tolist(),
            "points": None if self.path is None else np.asarray(self.poses).tolist(),
        }

    def __repr__(self) -> str:
        wp = self.waypoints
        tmax = "" if self.t1_max is None else f" ({_t1_max_text(self.t1_max)})"
        path = " -> ".join(
            "[" + ", ".join(f"{x:.4g}" for x in row) + "]°" for row in (wp if len(wp) <= 3 else wp[[0, -1]])
        )
        return (
            f"Trajectory({self.profile}, {_plural(self.joints, 'joint')}, "
            f"{_plural(len(self.segments), 'segment')}, {self.duration:.4g} s{tmax}, {path})"
        )


@dataclass(frozen=True, repr=False)
class Schedule:
    """The commands that play a Trajectory on the servos, one row per slot.

    ``slots`` is the paper's k, the commands per segment; ``rows`` counts them all
    (segments x slots).

    At time ``t[i]`` (s) every joint j gets ``pwm[i, j]``, held until ``t[i + 1]``; at
    ``duration`` every joint gets PWM 0 (the final stop). ``sample_t[i]`` is the instant whose
    planned velocity the slot commands, ``planned[i, j]`` that velocity (°/s), ``velocity[i, j]``
    the one commanded after the velocity floor (°/s), and ``raised[i, j]`` marks the slots where
    the floor lifted a planned speed below v_min up to v_min. ``segment[i]`` is the slot's segment.
    ``start`` and ``goal`` are the planned joint angles (°) at 0 and at ``duration``, and ``robot``
    the robot the plan was made for (if any): what a backend needs to play and judge it.

    >>> import morolab as ml
    >>> sched = ml.schedule(ml.ptp([0], [10], t1=0.3), slots=5)
    >>> sched
    Schedule(1 segment x 5 slots, 1 joint, 0.3 s, sampling at slot midpoints, PWM 8..8, 0 raised to v_min)
    >>> sched.rows
    5
    >>> sched.t.round(2).tolist(), sched.pwm[:, 0].tolist()
    ([0.0, 0.06, 0.12, 0.18, 0.24], [8, 8, 8, 8, 8])
    """

    t: np.ndarray
    sample_t: np.ndarray
    planned: np.ndarray
    velocity: np.ndarray
    pwm: np.ndarray
    raised: np.ndarray
    segment: np.ndarray
    duration: float
    slots: int
    sampling: str
    servos: tuple[Servo, ...]
    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    robot: Any = None

    @property
    def joints(self) -> int:
        return self.pwm.shape[1]

    @property
    def segments(self) -> int:
        """How many segments the plan has (each cut into ``slots`` commands)."""
        return int(self.segment[-1]) + 1 if len(self.segment) else 0

    @property
    def rows(self) -> int:
        """How many commands there are before the final stop: segments x slots."""
        return len(self.t)

    @property
    def slot_duration(self) -> np.ndarray:
        """How long each row's command is held (s)."""
        return np.diff(np.append(self.t, self.duration))

    def commands(self) -> Iterator[tuple[float, np.ndarray]]:
        """Each (time, PWM per joint) to send, ending with the all-zero stop at ``duration``."""
        for t, row in zip(self.t, self.pwm):
            yield float(t), row.copy()
        yield self.duration, np.zeros(self.joints, dtype=int)

    def plot(self, trajectory: Trajectory | None = None, **kwargs):
        """Commanded velocity steps and PWM per joint, with v_min and the dead band shaded;
        pass the Trajectory to draw the planned velocity curve under the dots (paper Fig. 5)."""
        from .viz import plot_schedule

        return plot_schedule(self, trajectory, **kwargs)

    def to_dict(self) -> dict:
        return {
            "t": self.t.tolist(),
            "sample_t": self.sample_t.tolist(),
            "velocity": self.velocity.tolist(),
            "planned_velocity": self.planned.tolist(),
            "pwm": self.pwm.tolist(),
            "raised": self.raised.tolist(),
            "segment": self.segment.tolist(),
            "duration": self.duration,
            "slots": self.slots,
            "sampling": self.sampling,
            "start": None if self.start is None else self.start.tolist(),
            "goal": None if self.goal is None else self.goal.tolist(),
        }

    def __repr__(self) -> str:
        moving = self.pwm != 0
        if moving.any():
            mags = np.abs(self.pwm[moving])
            span = f"PWM {mags.min()}..{mags.max()}"
        else:
            span = "no PWM"
        where = _SAMPLING_WORDS.get(self.sampling, repr(self.sampling))
        return (
            f"Schedule({_plural(self.segments, 'segment')} x {_plural(self.slots, 'slot')}, {_plural(self.joints, 'joint')}, "
            f"{self.duration:.4g} s, sampling at {where}, {span}, {int(self.raised.sum())} raised to v_min)"
        )
