"""Profiles compared on the same motors: each profile's plans of the same moves, scheduled with
the same floor and PWM, played on many sets of simulated motors at once (the batch simulator),
judged by the same metrics. Lesson 11 and ``benchmarks/bench_profiles.py`` both use it.

>>> import morolab as ml
>>> goals = [(53, 18, 30), (60, 20, -45)]
>>> comparison = ml.compare_profiles(goals, ["cubic", "trapezoid"], seeds=range(10), ruckig=False)
>>> comparison                                       # doctest: +ELLIPSIS
ProfileComparison(2 profiles x 2 moves x 10 motor sets on the rrr-scara: final TCP error median cubic 2.27 mm, ...)
>>> round(float(comparison.summary()[0]["worst_mm"]), 2)      # the cubic's worst run, in mm
9.88
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ._checks import as_count, as_float_array
from .errors import InvalidInputError, MorolabError, MorolabWarning
from .peers import ruckig_available, ruckig_ptp
from .planner import continuous_ptp, ptp, schedule
from .profiles import PROFILES, profile as get_profile
from .robots import robot as get_robot
from .sim import simulate_many

__all__ = ["ProfileComparison", "compare_profiles"]

#: The columns of :meth:`ProfileComparison.summary`, with their headings in :meth:`ProfileComparison.table`.
COLUMNS = {
    "duration_s": "t1 s",
    "peak_speed": "peak °/s",
    "median_mm": "median mm",
    "p90_mm": "p90 mm",
    "worst_mm": "worst mm",
    "peak_jerk": "jerk mm/s³",
    "stops": "stops",
}


@dataclass(frozen=True, repr=False)
class ProfileComparison:
    """How each profile's plans of the same moves played on the same motor sets.

    ``names`` are the profiles as planned (``str(profile)``, and ``'ruckig'``); ``moves`` the
    moves (each a goal from ``start``, or waypoints); ``seeds`` the motor seeds (or
    ``servo_sets``, the motor sets given instead, with ``seeds`` None). Per profile and
    move: ``duration_s`` (the plan's, s) and ``peak_speed`` (its fastest joint's peak, °/s), NaN
    where the profile refused the move (``notes`` say why). Per profile, move and motor set:
    ``final_tcp_error_mm``, ``peak_jerk`` (mm/s³ of the TCP) and ``stops`` (stop-and-go), as
    ``Recording.metrics()`` has them.
    """

    names: tuple[str, ...]
    moves: tuple
    start: np.ndarray
    seeds: np.ndarray | None
    robot: Any
    slots: int
    duration_s: np.ndarray
    peak_speed: np.ndarray
    final_tcp_error_mm: np.ndarray
    peak_jerk: np.ndarray
    stops: np.ndarray
    notes: tuple[str, ...] = ()
    servo_sets: tuple | None = None

    @property
    def motor_sets(self) -> int:
        """How many sets of motors each move was played on."""
        return len(self.seeds) if self.seeds is not None else len(self.servo_sets)

    def summary(self) -> list[dict]:
        """One row per profile: its mean plan duration and peak speed over the moves, the final
        TCP error's median, 90th percentile and worst over every run, the played peak jerk's
        median, and how many runs had stop-and-go (NaN where it planned none of the moves)."""
        rows = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a profile that planned nothing: NaN
            for k, name in enumerate(self.names):
                error = self.final_tcp_error_mm[k]
                rows.append({
                    "profile": name, "duration_s": np.nanmean(self.duration_s[k]),
                    "peak_speed": np.nanmean(self.peak_speed[k]), "median_mm": np.nanmedian(error),
                    "p90_mm": np.nanpercentile(error, 90), "worst_mm": np.nanmax(error),
                    "peak_jerk": np.nanmedian(self.peak_jerk[k]), "stops": int((self.stops[k] > 0).sum()),
                })
        return rows

    def table(self) -> str:
        """:meth:`summary` as a text table, a row per profile: the plans' mean duration (t1) and
        peak joint speed; the final TCP error's median, 90th percentile and worst over every run;
        the TCP's peak jerk as played (median); the runs with stop-and-go."""
        width = max(len(n) for n in self.names) + 1
        lines = [f"{'profile':{width}}" + "".join(f"{h:>11}" for h in COLUMNS.values())]
        for row in self.summary():
            cells = [f"{row[k]:.3g}" if k == "peak_jerk" else (f"{row[k]}" if k == "stops" else f"{row[k]:.2f}")
                     for k in COLUMNS]
            lines.append(f"{row['profile']:{width}}" + "".join(f"{c:>11}" for c in cells))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain lists for JSON (NaN as None): the summary and every run's metrics."""

        def plain(a):
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, None).tolist()

        summary = [{k: (v if isinstance(v, (str, int)) else (None if not np.isfinite(v) else float(v)))
                    for k, v in row.items()} for row in self.summary()]
        return {"profiles": list(self.names), "seeds": None if self.seeds is None else self.seeds.tolist(),
                "slots": self.slots, "robot": self.robot.name, "summary": summary, "duration_s": plain(self.duration_s),
                "peak_speed": plain(self.peak_speed), "final_tcp_error_mm": plain(self.final_tcp_error_mm),
                "peak_jerk": plain(self.peak_jerk), "stops": self.stops.tolist(), "notes": list(self.notes)}

    def plot(self, **kwargs):
        """Each profile's final TCP errors over every move and motor set (boxes), beside its
        peak speed; returns the Plot."""
        from .viz import plot_profile_comparison

        return plot_profile_comparison(self, **kwargs)

    def __repr__(self) -> str:
        medians = ", ".join(f"{row['profile']} {row['median_mm']:.3g} mm" for row in self.summary())
        return (f"ProfileComparison({len(self.names)} profiles x {len(self.moves)} moves x "
                f"{self.motor_sets} motor sets "
                f"on the {self.robot.name}: final TCP error median {medians})")


def compare_profiles(moves: Sequence, profiles: Sequence | None = None, *, start=None, robot="rrr-scara",
                     seeds=range(100), servo_sets=None, slots: int = 10, ruckig: bool | None = None,
                     servo="paper") -> ProfileComparison:
    """Plan ``moves`` with each of ``profiles`` (names or ``ml.profile(...)``; default: every
    registered one), schedule them with ``slots`` commands per segment and play each on the
    motor sets of ``seeds`` (or on ``servo_sets``, a list of motor sets, one tuple of
    ServoDynamics per joint each) with ``simulate_many``; ``servo`` is the planner's
    calibration.

    A move is a goal (joint angles, °) reached from ``start`` (default: the robot's home) by
    ``ptp``, or waypoints (a list of joint-angle rows, ``start`` first) by ``continuous_ptp``.
    With ``ruckig`` (None: where it is installed) Ruckig's time-optimal move of each point to
    point move joins as one more profile (``ml.peers.ruckig_ptp``, same boundary speeds and the
    servo's top speed). A move a profile refuses counts as NaN, with a note.
    """
    r = get_robot(robot)
    home = r.home if start is None else as_float_array(start, "start", unit="°").reshape(-1)
    chosen = [get_profile(p) for p in (list(PROFILES) if profiles is None else profiles)]
    k = as_count(slots, "slots")
    motors = _motors(seeds, servo_sets)
    items = [np.asarray(m, dtype=float) for m in moves]
    if not items:
        raise InvalidInputError("give at least one move: a goal, or a list of waypoints.")
    planners = [(str(p), lambda m, p=p: _plan(m, home, p, servo)) for p in chosen]
    if ruckig or (ruckig is None and ruckig_available()):
        planners.append(("ruckig", lambda m: _ruckig(m, home, servo)))
    rows, notes = [], []
    for name, plan in planners:
        plans = []
        for i, m in enumerate(items):
            try:
                plans.append(plan(m))
            except MorolabError as err:
                plans.append(None)
                notes.append(f"{name}, move {i + 1}: {err}")
        rows.append(_play(plans, r, motors, k))
    arrays = {key: np.array([row[key] for row in rows]) for key in rows[0]}
    return ProfileComparison(tuple(n for n, _ in planners), tuple(items), home, motors.get("seeds"), r, k, **arrays,
                             notes=tuple(notes), servo_sets=motors.get("servo_sets"))


def _motors(seeds, servo_sets) -> dict:
    """The motor sets to play on, as simulate_many takes them: {"seeds": array} or {"servo_sets": tuple}."""
    if servo_sets is not None:
        sets = tuple(tuple(s) for s in servo_sets)
        if not sets:
            raise InvalidInputError(
                "servo_sets must hold at least one set of motors (a tuple of ServoDynamics per joint).")
        return {"servo_sets": sets}
    seeds = np.asarray(list(seeds), dtype=int)
    if seeds.size == 0:
        raise InvalidInputError("seeds must name at least one set of motors, such as range(100).")
    return {"seeds": seeds}


def _plan(move: np.ndarray, home: np.ndarray, profile, servo):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MorolabWarning)  # held joints, turns: the plan's own notes
        if move.ndim == 1:
            return ptp(home, move, profile=profile, servo=servo)
        return continuous_ptp(move, profile=profile, servo=servo)


def _ruckig(move: np.ndarray, home: np.ndarray, servo):
    if move.ndim != 1:
        raise InvalidInputError("Ruckig's free version plans no via points: a point to point move only.")
    return ruckig_ptp(home, move, servo=servo)


def _play(plans: list, robot, motors: dict, slots: int) -> dict:
    """One profile's plans on every motor set: the plans' durations and peak speeds, and each
    run's metrics, NaN where a move was refused."""
    sets = motors.get("seeds", motors.get("servo_sets"))
    n, s = len(plans), len(sets)
    out = {"duration_s": np.full(n, np.nan), "peak_speed": np.full(n, np.nan),
           "final_tcp_error_mm": np.full((n, s), np.nan), "peak_jerk": np.full((n, s), np.nan),
           "stops": np.zeros((n, s), dtype=int)}
    planned = [i for i, p in enumerate(plans) if p is not None]
    if not planned:
        return out
    schedules = [schedule(plans[i], slots) for i in planned]
    every = [sc for sc in schedules for _ in range(s)]  # each move on every motor set
    if "seeds" in motors:
        played = simulate_many(every, robot, seeds=np.tile(motors["seeds"], len(planned)))
    else:
        played = simulate_many(every, robot, servo_sets=list(motors["servo_sets"]) * len(planned))
    for name in ("final_tcp_error_mm", "peak_jerk", "stops"):
        out[name][planned] = getattr(played, name).reshape(len(planned), s)
    out["duration_s"][planned] = [plans[i].duration for i in planned]
    out["peak_speed"][planned] = [plans[i].peak_velocity().max() for i in planned]
    return out
