"""Many simulated moves in one call: :func:`simulate_many` plays N schedules (or one schedule
on N sets of motors) on the same stepper the single simulator uses, and returns the metrics of
every move as arrays (:class:`BatchMetrics`).

Each move is played exactly as :meth:`SimBackend.run <morolab.sim.SimBackend.run>` plays it:
every command waits for the same whole number of steps, the final stop, then ``settle``
seconds; the metrics are the same array functions as :meth:`Recording.metrics
<morolab.recording.Recording.metrics>`, fed a block of samples at a time
(:class:`~morolab.recording.MotionStats`), so no history is kept.

Moves are sorted by length and stepped together in chunks of ``RUNS_PER_CHUNK``; a move that has ended
leaves its chunk's stepper, so none is stepped far past its end. Memory is a few arrays of
``BLOCK x RUNS_PER_CHUNK x joints`` floats (some 25 MB at the peak) however many moves there are.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._checks import as_positive, as_scalar
from ..errors import InvalidInputError
from ..recording import MotionStats, final_errors
from ..robots import robot as get_robot
from ..move_batch import MoveBatch
from ..trajectory import Schedule
from .servo import ServoArray, ServoDynamics, servo_set, steady_speed
from .stepper import ServoStepper, check_dt

__all__ = ["simulate_many", "BatchMetrics"]

#: Moves stepped together (more amortise numpy's cost per call, fewer stay in the CPU's cache).
RUNS_PER_CHUNK = 1024
#: Samples handed to the metrics at a time.
BLOCK = 64


@dataclass(frozen=True)
class _Programs:
    """N moves' commands, padded: ``pwm[n, k]`` is sent after ``step[n, k]`` steps where
    ``valid[n, k]``; move n ends after ``end[n]`` steps."""

    pwm: np.ndarray
    step: np.ndarray
    valid: np.ndarray
    end: np.ndarray
    start: np.ndarray
    goal: np.ndarray


@dataclass(frozen=True, repr=False)
class BatchMetrics:
    """The metrics of N simulated moves, an array per metric (one value per move), with the
    definitions of :func:`morolab.metrics`:

    ``duration_s`` (s, the recording's length), ``final_joint_error_deg`` (moves x joints, °)
    and ``max_final_joint_error_deg``, ``final_tcp_error_mm`` (mm; None without a robot),
    ``stops`` (stop-and-go), ``peak_jerk`` and ``rms_jerk`` (mm/s³ of the TCP while anything
    moves; None without a robot). ``seeds`` are the motor seeds used (None for given servos).
    A schedule without a ``goal`` has NaN final errors (its Recording's metrics leave them out).

    >>> import morolab as ml
    >>> sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10)
    >>> batch = ml.simulate_many(sched, seeds=range(20))
    >>> batch
    BatchMetrics(20 moves on the rrr-scara: final TCP error median 1.92 mm (0.194 to 9.24), max joint error median 2.12°, 0 with stop-and-go, peak jerk median 9.16e+05 mm/s³)
    >>> batch.final_tcp_error_mm.shape
    (20,)
    >>> batch[3]["stops"]
    0
    """

    duration_s: np.ndarray
    final_joint_error_deg: np.ndarray
    max_final_joint_error_deg: np.ndarray
    final_tcp_error_mm: np.ndarray | None
    stops: np.ndarray
    peak_jerk: np.ndarray | None
    rms_jerk: np.ndarray | None
    seeds: np.ndarray | None = None
    robot: Any = None

    #: The per-move metric names, as Recording.metrics() spells them.
    NAMES = ("duration_s", "final_joint_error_deg", "max_final_joint_error_deg", "final_tcp_error_mm",
             "stops", "peak_jerk", "rms_jerk")

    def __len__(self) -> int:
        return len(self.duration_s)

    def __getitem__(self, i: int) -> dict:
        """Move ``i``'s metrics as a dict, as ``Recording.metrics()`` gives them."""
        if not isinstance(i, (int, np.integer)) or not -len(self) <= i < len(self):
            raise InvalidInputError(f"a move's index must be a whole number from 0 to {len(self) - 1}, got {i!r}.")
        out = {}
        for name in self.NAMES:
            values = getattr(self, name)
            if values is not None:
                value = values[i]
                out[name] = value.tolist() if np.ndim(value) else value.item()
        return out

    def plot(self, metric: str = "final_tcp_error_mm", **kwargs):
        """A histogram of ``metric`` (one of ``NAMES``) over the moves, with its median;
        returns a :class:`~morolab.viz.Plot`.

        >>> import morolab as ml
        >>> sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10)
        >>> fig = ml.simulate_many(sched, seeds=range(30)).plot("final_tcp_error_mm")
        """
        from ..viz import plot_batch_metrics

        return plot_batch_metrics(self, metric, **kwargs)

    def to_dict(self) -> dict:
        """Plain lists per metric, for JSON."""
        out = {name: None if getattr(self, name) is None else getattr(self, name).tolist() for name in self.NAMES}
        out["seeds"] = None if self.seeds is None else self.seeds.tolist()
        out["robot"] = None if self.robot is None else self.robot.name
        return out

    def __repr__(self) -> str:
        n = len(self)
        where = f" on the {self.robot.name}" if self.robot is not None else ""
        parts = []
        if self.final_tcp_error_mm is not None:
            e = self.final_tcp_error_mm
            parts.append(f"final TCP error median {np.median(e):.3g} mm ({e.min():.3g} to {e.max():.3g})")
        parts.append(f"max joint error median {np.median(self.max_final_joint_error_deg):.3g}°")
        parts.append(f"{int((self.stops > 0).sum())} with stop-and-go")
        if self.peak_jerk is not None:
            parts.append(f"peak jerk median {np.median(self.peak_jerk):.3g} mm/s³")
        return f"BatchMetrics({n} move{'' if n == 1 else 's'}{where}: " + ", ".join(parts) + ")"


def simulate_many(schedules, robot="rrr-scara", *, seeds=0, servo_sets=None, settle: float = 0.5,
                  final_stop: bool = True, dt: float = 0.001) -> BatchMetrics:
    """Simulate many moves at once and return their metrics as arrays (:class:`BatchMetrics`).

    ``schedules`` is a Schedule (``ml.schedule(move, 10)``) or a list of them, of any lengths
    and durations, or the MoveBatch of ``ml.ptp_many`` (its planned moves, in order). Motors:
    ``seeds`` (one seed for all moves, or one per move; one schedule with
    N seeds plays it on N sets of motors, as ``SimBackend(robot, seed=s)`` would), or
    ``servo_sets`` (one tuple of ServoDynamics per joint, or a list of such sets) instead.
    ``robot`` is a Robot, its name, or None for bare servos (then no TCP metrics). ``settle``,
    ``final_stop`` and ``dt`` mean what they mean for ``SimBackend`` and ``Backend.run``.

    The same moves played one by one on ``SimBackend`` give the same numbers: its loop and the
    batch's numpy stepper are the dynamics written twice for speed (see :mod:`morolab.sim.sim_backend`)
    and agree to the last bit; the metrics are the same functions (the jerk agrees to 1e-13).

    >>> import morolab as ml
    >>> moves = [ml.schedule(ml.ptp([0, 0, 0], goal, profile=p), 10)
    ...          for goal in [(53, 18, 30), (60, 20, -45)] for p in ("cubic", "quintic")]
    >>> ml.simulate_many(moves).final_tcp_error_mm.round(2)
    array([2.2 , 5.22, 2.02, 7.69])

    Every move on every motor set (a table's spread over the motors): repeat the moves and
    pair each copy with its seed.

    >>> seeds = range(25)
    >>> spread = ml.simulate_many([m for m in moves for _ in seeds], seeds=[s for _ in moves for s in seeds])
    >>> spread.final_tcp_error_mm.reshape(len(moves), len(seeds)).mean(axis=1).round(1)
    array([2.7, 4.9, 2.9, 7.2])
    """
    r = None if robot is None else get_robot(robot)
    items = _as_schedules(schedules)
    joints = _check_joints(items, r)
    settle = as_scalar(settle, "settle", unit="s")
    if settle < 0:
        raise InvalidInputError(f"settle must be 0 s or more, got {settle}.")
    dt = check_dt(as_positive(dt, "dt"))
    if not isinstance(final_stop, (bool, np.bool_)):
        raise InvalidInputError(f"final_stop must be True or False, got {final_stop!r}.")
    servos, seed_list = _servos(len(items), joints, seeds, servo_sets)
    if len(items) == 1 and len(servos.sets) > 1:
        items = items * len(servos.sets)
    programs = _programs(**_padded(items, joints), settle=settle, dt=dt, final_stop=bool(final_stop))
    columns = _run_chunks(programs, servos, dt, r)
    return BatchMetrics(**columns, seeds=seed_list, robot=r)


# ---- input -----------------------------------------------------------------------------------
def _as_schedules(schedules) -> list[Schedule]:
    if isinstance(schedules, Schedule):
        return [schedules]
    if isinstance(schedules, MoveBatch):  # ml.ptp_many's moves: every planned one, in order
        return schedules.schedules()
    if isinstance(schedules, (str, bytes)) or not hasattr(schedules, "__iter__"):
        hint = ": make it a Schedule with ml.schedule(move, 10)" if hasattr(schedules, "segments") else ""
        raise InvalidInputError(
            f"simulate_many plays Schedules (from ml.schedule(move, 10)): give one or a list of them, got "
            f"{type(schedules).__name__}{hint}."
        )
    items = list(schedules)
    if not items:
        raise InvalidInputError("simulate_many got no schedules: give at least one.")
    for i, s in enumerate(items):
        if not isinstance(s, Schedule):
            hint = " (a Trajectory: make it a Schedule with ml.schedule(move, 10))" if hasattr(s, "segments") else ""
            raise InvalidInputError(f"schedules[{i}] must be a Schedule{hint}, got {type(s).__name__}.")
    return items


def _check_joints(items: list[Schedule], robot) -> int:
    joints = items[0].joints
    for i, s in enumerate(items):
        if s.joints != joints:
            raise InvalidInputError(f"schedules[{i}] drives {s.joints} joints, schedules[0] drives {joints}: "
                                    "simulate moves of one robot at a time.")
    if robot is not None and robot.joints != joints:
        raise InvalidInputError(f"the schedules drive {joints} joints, the {robot.name} has {robot.joints}.")
    for i, s in enumerate(items):
        if s.robot is not None and robot is not None and s.robot.name != robot.name:
            raise InvalidInputError(f"schedules[{i}] was planned for the {s.robot.name}: simulate it with "
                                    f"robot={s.robot.name!r}, not on the {robot.name}.")
    return joints


def _servos(moves: int, joints: int, seeds, servo_sets):
    """The ServoArray (one set, or one per move) and the seeds behind it (None for given sets)."""
    if servo_sets is not None:
        if not (isinstance(seeds, int) and seeds == 0):  # 0 is the default
            raise InvalidInputError("give seeds or servo_sets, not both.")
        if isinstance(servo_sets, (ServoDynamics, str)) or not hasattr(servo_sets, "__iter__"):
            raise InvalidInputError(f"servo_sets must be a set of ServoDynamics (ml.servo_set({joints})) or a list "
                                    f"of such sets, got {type(servo_sets).__name__}.")
        sets = [tuple(servo_sets)] if all(isinstance(s, ServoDynamics) for s in servo_sets) else list(servo_sets)
        seed_list = None
    elif seeds is None:  # fresh random motors for every move, as SimBackend(seed=None)
        seed_list = None
        sets = [servo_set(joints, seed=None) for _ in range(moves)]
    else:
        seed_list = _seeds(seeds)
        sets = [servo_set(joints, seed=int(s)) for s in seed_list]
    for i, row in enumerate(sets):
        if not hasattr(row, "__len__") or len(row) != joints or not all(isinstance(s, ServoDynamics) for s in row):
            raise InvalidInputError(f"servo set {i} must be {joints} ServoDynamics, one per joint (ml.servo_set({joints})).")
    if len(sets) not in (1, moves) and moves != 1:
        raise InvalidInputError(
            f"{len(sets)} motor sets for {moves} schedules: give one set for all, one per schedule, "
            "or a single schedule to play on every set."
        )
    count = max(moves, len(sets))
    if seed_list is not None and len(seed_list) == 1:
        seed_list = np.repeat(seed_list, count)
    return ServoArray(sets if len(sets) == count else sets * count), seed_list


def _seeds(seeds) -> np.ndarray:
    values = np.atleast_1d(np.asarray(list(seeds) if not np.isscalar(seeds) else seeds))
    if values.size == 0 or values.dtype.kind not in "iu" or (values < 0).any():
        raise InvalidInputError(f"seeds must be whole numbers >= 0 (one, or one per move), got {seeds!r}.")
    return values.astype(np.int64)


def _padded(items: list[Schedule], joints: int) -> dict:
    """The schedules as padded arrays: ``t`` (moves, rows) and ``pwm`` (moves, rows, joints)
    with ``rows[n]`` of them real, ``duration`` (moves,), ``start`` and ``goal`` (moves,
    joints; 0 and NaN where a schedule has none). What :func:`_programs` needs, and all that a
    batch of schedules held as arrays would have to offer."""
    n, width = len(items), max(s.rows for s in items)
    out = {"t": np.zeros((n, width)), "pwm": np.zeros((n, width, joints), dtype=int),
           "rows": np.array([s.rows for s in items]), "duration": np.array([s.duration for s in items])}
    for i, s in enumerate(items):
        out["pwm"][i, : s.rows] = s.pwm
        out["t"][i, : s.rows] = s.t
    out["start"] = np.array([np.zeros(joints) if s.start is None else s.start for s in items], dtype=float)
    out["goal"] = np.array([np.full(joints, np.nan) if s.goal is None else s.goal for s in items], dtype=float)
    return out


def _programs(t, pwm, rows, duration, start, goal, *, settle: float, dt: float, final_stop: bool) -> _Programs:
    """Each command's step, counted as Backend.run counts them (``wait(t - now)`` whole steps),
    the final stop (PWM 0 at ``duration``) after each move's rows, then ``settle``."""
    n, width = t.shape
    index = np.arange(width + 1)
    valid = index[None, :] < (rows + final_stop)[:, None]
    t = np.hstack([t, np.zeros((n, 1))])
    t[np.arange(n), rows] = duration  # the final stop, on the column after the last row
    pwm = np.concatenate([pwm, np.zeros((n, 1, pwm.shape[2]), dtype=pwm.dtype)], axis=1)
    pwm[index[None, :] >= rows[:, None]] = 0
    step = np.zeros((n, width + 1), dtype=np.int64)
    now = np.zeros(n, dtype=np.int64)
    for k in range(width + 1):
        waited = now + np.rint(np.maximum(0.0, t[:, k] - now * dt) / dt).astype(np.int64)
        now = np.where(valid[:, k], waited, now)
        step[:, k] = now
    end = now + np.rint((np.maximum(0.0, duration - now * dt) + settle) / dt).astype(np.int64)
    return _Programs(pwm, step, valid, end, start, goal)


# ---- stepping --------------------------------------------------------------------------------
def _run_chunks(programs: _Programs, servos: ServoArray, dt: float, robot) -> dict:
    """Step the moves in chunks of similar length; the metrics of each, in the input order."""
    p = programs
    n = len(p.end)
    order = np.argsort(p.end, kind="stable")
    columns: dict[str, Any] = {}
    for first in range(0, n, RUNS_PER_CHUNK):
        idx = order[first: first + RUNS_PER_CHUNK]
        for name, values in _Chunk(p, idx, servos.take(idx), dt, robot).run().items():
            if name not in columns:
                columns[name] = None if values is None else np.empty((n,) + values.shape[1:], values.dtype)
            if values is not None:
                columns[name][idx] = values
    return columns


class _Chunk:
    """Moves stepped together, sorted by length; their samples go to :class:`MotionStats` a
    block at a time, so that nothing but a block of ``BLOCK`` samples is kept, and the moves
    that have ended leave the stepper (the first ``self.first``), so that none is stepped past
    its end for long."""

    def __init__(self, p: _Programs, idx: np.ndarray, servos: ServoArray, dt: float, robot):
        self.end, self.goal, self.dt, self.robot = p.end[idx], p.goal[idx], dt, robot
        self.stepper = ServoStepper(servos, dt)
        self.stepper.reset(p.start[idx])
        self.commands = _commands(p, idx, servos)
        moves, joints = len(idx), p.start.shape[1]
        # jerk with the step dt itself: a single Recording takes the median of its time steps,
        # which differs from dt in the last bit or two (a relative 1e-13 in the jerk)
        self.stats = MotionStats(self.end, dt, joints)
        self.q = np.empty((joints, BLOCK, moves))  # joint first: FK reads each joint's angles in one run
        self.v = np.zeros((BLOCK, moves, joints))
        self.fill = 0
        self.first = 0  # moves before this one have ended and left
        self.was_moving = np.ones(moves, dtype=bool)  # at the last sample of the block before
        self.last_tcp = None  # the pose at that sample
        self.out = {"q_end": np.empty((moves, joints)), "stops": np.zeros(moves, dtype=np.int64),
                    "peak": np.zeros(moves), "rms": np.zeros(moves)}
        if robot is not None:
            self.pos_cols = np.array([u == "mm" for u in robot.pose_units])
            self.out["tcp_end"] = np.empty((moves, len(robot.pose_units)))

    def run(self) -> dict:
        stepper, (cmd_step, sets, pwm, target) = self.stepper, self.commands
        steps = int(self.end.max())
        bounds = np.flatnonzero(np.diff(cmd_step, prepend=-1, append=steps + 1))
        due = cmd_step[bounds[:-1]].tolist() + [steps + 1]
        last_command = int(cmd_step.max()) if len(cmd_step) else -1
        self._record()
        b = 0
        for i in range(steps):
            if i == due[b]:
                lo, hi = bounds[b], bounds[b + 1]
                stepper.send(sets[lo:hi] - self.first, pwm[lo:hi], target[lo:hi])
                b += 1
            stepper.step()
            self._record()
            if self.fill == BLOCK:
                at_rest = i > last_command and stepper.braking.all() and not self.v[-MotionStats.CARRY - 1:].any()
                self._flush()
                if at_rest:  # every servo at rest on PWM 0: nothing changes any more
                    self._finish_at_rest()
                    break
                self._retire()
        self._flush()
        self._retire(len(self.end) - self.first)
        return self._metrics()

    def _record(self) -> None:
        self.q[:, self.fill] = self.stepper.pos.T
        self.v[self.fill] = self.stepper.vel
        self.fill += 1

    def _flush(self) -> None:
        if not self.fill:
            return
        q, v, first = np.moveaxis(self.q[:, : self.fill], 0, -1), self.v[: self.fill], self.stats.samples
        tcp = None if self.robot is None else self._tcp(q, v)
        end = self.end[self.first:]
        ending = np.flatnonzero((end >= first) & (end < first + self.fill))
        self.out["q_end"][self.first + ending] = q[end[ending] - first, ending]
        if tcp is not None:
            self.out["tcp_end"][self.first + ending] = tcp[end[ending] - first, ending]
        self.stats.feed(v, None if tcp is None else tcp[..., self.pos_cols])
        self.fill = 0

    def _tcp(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The robot's FK of the block's joint angles (time, move, joint); a move that stood
        still through the block and the sample before it keeps its last pose, uncomputed."""
        moving = (np.abs(v).max(axis=0) != 0.0).any(axis=-1) | self.was_moving
        self.was_moving = (v[-1] != 0.0).any(axis=-1)
        with np.errstate(invalid="ignore"):  # a linkage driven apart gives NaN, not an error
            if self.last_tcp is None or moving.mean() > 0.9:
                tcp = self.robot.fk(q, check=False)
            else:
                tcp = np.empty(q.shape[:2] + self.last_tcp.shape[1:])
                tcp[:, ~moving] = self.last_tcp[~moving]
                tcp[:, moving] = self.robot.fk(q[:, moving], check=False)
        self.last_tcp = tcp[-1]
        return tcp

    def _retire(self, count: int | None = None) -> None:
        """The moves that have ended hand in their metrics and leave the stepper; only when
        enough have (an eighth of those left), as leaving copies the others' state."""
        if count is None:
            count = int(np.searchsorted(self.end, self.stats.samples)) - self.first
            if count < max(1, (len(self.end) - self.first) // 8):
                return
        done = slice(self.first, self.first + count)
        self.out["stops"][done] = self.stats.stops[:count]
        peak, rms = self.stats.jerk()
        self.out["peak"][done], self.out["rms"][done] = peak[:count], rms[:count]
        if count < len(self.end) - self.first:
            self.stepper.drop(count)
            self.stats.drop(count)
            self.q = self.q[:, :, count:].copy()
            self.v = self.v[:, count:].copy()
            self.was_moving = self.was_moving[count:]
            self.last_tcp = None if self.last_tcp is None else self.last_tcp[count:]
        self.first += count

    def _finish_at_rest(self) -> None:
        left = self.first + np.flatnonzero(self.end[self.first:] >= self.stats.samples)
        pos = self.stepper.pos[left - self.first]
        self.out["q_end"][left] = pos
        if self.robot is not None:
            self.out["tcp_end"][left] = self.robot.fk(pos, check=False)
        self.stats.finish_at_rest()

    def _metrics(self) -> dict:
        """Recording.metrics for every move of the chunk."""
        out = self.out
        joint_err, tcp_err = final_errors(self.robot, out["q_end"], self.goal, out.get("tcp_end"))
        metrics: dict[str, Any] = {"duration_s": self.end * self.dt, "final_joint_error_deg": joint_err,
                                   "max_final_joint_error_deg": joint_err.max(axis=1), "final_tcp_error_mm": tcp_err,
                                   "stops": out["stops"], "peak_jerk": None, "rms_jerk": None}
        if self.robot is not None:
            short = self.end + 1 <= 5  # too short to tell, as Recording.metrics
            metrics["peak_jerk"] = np.where(short, np.nan, out["peak"])
            metrics["rms_jerk"] = np.where(short, np.nan, out["rms"])
        return metrics


def _commands(p: _Programs, idx: np.ndarray, servos: ServoArray):
    """The chunk's commands in the order they are sent: (step, set in the chunk, PWM row, its
    true speeds), only the last one where a move gets several at the same step."""
    valid = p.valid[idx] & (p.step[idx] < p.end[idx, None])  # one at the end changes none of its samples
    sets, k = np.nonzero(valid)
    step = p.step[idx][sets, k]
    # the last command of each (step, set) wins, as on the single simulator
    order = np.lexsort((-k, sets, step))
    sets, k, step = sets[order], k[order], step[order]
    first = np.ones(len(step), dtype=bool)
    first[1:] = (step[1:] != step[:-1]) | (sets[1:] != sets[:-1])
    sets, k, step = sets[first], k[first], step[first]
    pwm = p.pwm[idx][sets, k]
    return step, sets, pwm, steady_speed(pwm, servos.take(sets))
