"""Profiles compared on the same motors: each profile's plans of the same moves, scheduled with
the same floor and PWM, played on many sets of simulated motors at once (the batch simulator),
judged by the same metrics. Lesson 11 and ``benchmarks/bench_profiles.py`` both use it.

>>> import morolab as ml
>>> goals = [(53, 18, 30), (60, 20, -45)]
>>> comparison = ml.compare_profiles(goals, ["cubic", "trapezoid"], seeds=range(10), ruckig=False)
>>> comparison
ProfileComparison(2 profiles x 2 moves x 10 motor sets on the rrr-scara: final TCP error median cubic 2.27 mm, trapezoid 1.98 mm)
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
    "duration_s": "duration [s]",
    "peak_speed": "peak speed [°/s]",
    "median_mm": "final error median [mm]",
    "p90_mm": "p90 [mm]",
    "worst_mm": "worst [mm]",
    "peak_jerk": "peak jerk median [mm/s³]",
    "stops": "runs with stops",
}


@dataclass(frozen=True, repr=False)
class ProfileComparison:
    """How each profile's plans of the same moves played on the same motor sets.

    ``names`` are the profiles as planned (``str(profile)``, and ``'ruckig'``); ``moves`` the
    moves (each a goal from ``start``, or waypoints); ``seeds`` the motor seeds. Per profile and
    move: ``duration_s`` (the plan's, s) and ``peak_speed`` (its fastest joint's peak, °/s), NaN
    where the profile refused the move (``notes`` say why). Per profile, move and motor set:
    ``final_tcp_error_mm``, ``peak_jerk`` (mm/s³ of the TCP) and ``stops`` (stop-and-go), as
    ``Recording.metrics()`` has them.
    """

    names: tuple[str, ...]
    moves: tuple
    start: np.ndarray
    seeds: np.ndarray
    robot: Any
    slots: int
    duration_s: np.ndarray
    peak_speed: np.ndarray
    final_tcp_error_mm: np.ndarray
    peak_jerk: np.ndarray
    stops: np.ndarray
    notes: tuple[str, ...] = ()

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
                    "profile": name, "duration_s": np.nanmean(self.duration_s[k]), "peak_speed": np.nanmean(self.peak_speed[k]),
                    "median_mm": np.nanmedian(error), "p90_mm": np.nanpercentile(error, 90), "worst_mm": np.nanmax(error),
                    "peak_jerk": np.nanmedian(self.peak_jerk[k]), "stops": int((self.stops[k] > 0).sum()),
                })
        return rows

    def table(self) -> str:
        """:meth:`summary` as a text table, a row per profile."""
        width = max(len(n) for n in self.names) + 2
        lines = [f"{'profile':{width}}" + "".join(f"{h:>{max(11, len(h) + 2)}}" for h in COLUMNS.values())]
        for row in self.summary():
            cells = []
            for key, head in COLUMNS.items():
                value = row[key]
                text = f"{value:.3g}" if key == "peak_jerk" else (f"{value}" if key == "stops" else f"{value:.2f}")
                cells.append(f"{text:>{max(11, len(head) + 2)}}")
            lines.append(f"{row['profile']:{width}}" + "".join(cells))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain lists for JSON (NaN as None): the summary and every run's metrics."""

        def plain(a):
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, None).tolist()

        summary = [{k: (v if isinstance(v, (str, int)) else (None if not np.isfinite(v) else float(v)))
                    for k, v in row.items()} for row in self.summary()]
        return {"profiles": list(self.names), "seeds": self.seeds.tolist(), "slots": self.slots,
                "robot": self.robot.name, "summary": summary, "duration_s": plain(self.duration_s),
                "peak_speed": plain(self.peak_speed), "final_tcp_error_mm": plain(self.final_tcp_error_mm),
                "peak_jerk": plain(self.peak_jerk), "stops": self.stops.tolist(), "notes": list(self.notes)}

    def plot(self, **kwargs):
        """Each profile's final TCP errors over every move and motor set (boxes), beside its
        peak speed; returns the Plot."""
        from .viz import plot_profile_comparison

        return plot_profile_comparison(self, **kwargs)

    def __repr__(self) -> str:
        medians = ", ".join(f"{row['profile']} {row['median_mm']:.3g} mm" for row in self.summary())
        return (f"ProfileComparison({len(self.names)} profiles x {len(self.moves)} moves x {len(self.seeds)} motor sets "
                f"on the {self.robot.name}: final TCP error median {medians})")


def compare_profiles(moves: Sequence, profiles: Sequence | None = None, *, start=None, robot="rrr-scara",
                     seeds=range(100), slots: int = 10, ruckig: bool | None = None, servo="paper") -> ProfileComparison:
    """Plan ``moves`` with each of ``profiles`` (names or ``ml.profile(...)``; default: every
    registered one), schedule them with ``slots`` commands per segment and play each on the
    motor sets of ``seeds`` with ``simulate_many``.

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
    seeds = np.asarray(list(seeds), dtype=int)
    if seeds.size == 0:
        raise InvalidInputError("seeds must name at least one set of motors, such as range(100).")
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
        rows.append(_play(plans, r, seeds, k))
    arrays = {key: np.array([row[key] for row in rows]) for key in rows[0]}
    return ProfileComparison(tuple(n for n, _ in planners), tuple(items), home, seeds, r, k, **arrays, notes=tuple(notes))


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


def _play(plans: list, robot, seeds: np.ndarray, slots: int) -> dict:
    """One profile's plans on every motor set: the plans' durations and peak speeds, and each
    run's metrics, NaN where a move was refused."""
    n, s = len(plans), len(seeds)
    out = {"duration_s": np.full(n, np.nan), "peak_speed": np.full(n, np.nan), "final_tcp_error_mm": np.full((n, s), np.nan),
           "peak_jerk": np.full((n, s), np.nan), "stops": np.zeros((n, s), dtype=int)}
    planned = [i for i, p in enumerate(plans) if p is not None]
    if not planned:
        return out
    schedules = [schedule(plans[i], slots) for i in planned]
    played = simulate_many([sc for sc in schedules for _ in seeds], robot, seeds=np.tile(seeds, len(planned)))
    for name in ("final_tcp_error_mm", "peak_jerk", "stops"):
        out[name][planned] = getattr(played, name).reshape(len(planned), s)
    out["duration_s"][planned] = [plans[i].duration for i in planned]
    out["peak_speed"][planned] = [plans[i].peak_velocity().max() for i in planned]
    return out
