"""The design sets (E7-E11), where a student uses the paper's math to choose something: the travel
time for a peak-speed limit (E7), what made a schedule (E8), the v_min at which synchronised
lines work (E9), the slots and the sampling instant (E10), and the eq 17 line fitted to
measurements, with where it fails near the dead band (E11).

Every expected value comes from the package's planner, schedule, fit and simulated servo: a
bisection on the planner's own exact peaks (E7), the schedule the grader drew (E8), the planner's
segments (E9), its schedules (E10) and :meth:`Servo.fit` (E11).
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np

from ..errors import MorolabError, SmallMoveWarning
from ..motor import PAPER, Servo
from ..planner import BOUNDARY_MARGIN, linear, ptp, schedule, t1_max
from ..robots import RRRScara
from ..sim import ServoDynamics
from .kit import Case, Exercise, Parameters, answer, close, drawn, fixed, on_grader, own
from .sets_robot import _random_line

ml = SimpleNamespace(MorolabError=MorolabError, PAPER=PAPER, Servo=Servo, BOUNDARY_MARGIN=BOUNDARY_MARGIN,
                     linear=linear, ptp=ptp, schedule=schedule, t1_max=t1_max, RRRScara=RRRScara,
                     ServoDynamics=ServoDynamics)

__all__ = ["DESIGN", "PEAK", "T1_PEAK", "READ", "SYNC", "SLOTS", "CHOOSE_SLOTS", "FIT", "TRUSTED"]


def _down(x: float, digits: int = 4) -> float:
    """``x`` rounded down to ``digits`` decimals: a drawn travel time never exceeds the t1,max it
    was drawn under."""
    return float(np.floor(x * 10**digits) / 10**digits)


def _quiet(fn, *args, **kwargs):
    """``fn`` with the planner's notes on held joints kept quiet (the grader's own calls)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SmallMoveWarning)
        return fn(*args, **kwargs)


# ---- E7: choosing t1 for a peak-speed limit (the closed-form peak) -------------------------------
def _peak_ref(start, goal, t1, profile):
    return float(_quiet(ml.ptp, start, goal, t1=t1, profile=profile).peak_velocity().max())


def _peak_at(start, goal, t1, profile) -> float:
    """The planner's fastest joint at ``t1``; infinite where the move is too fast to plan."""
    try:
        return _peak_ref(start, goal, t1, profile)
    except ml.MorolabError:
        return np.inf


def _t1_for_peak_ref(start, goal, v_peak, profile):
    """The shortest t1 at which the planner's move keeps every joint at or below ``v_peak``, found
    on the planner's own exact peaks (they fall as t1 grows) by regula falsi in 1/t1 (the Illinois
    way, so it never stalls at one end); t1,max where even that is too fast."""
    limit = ml.t1_max(start, goal)
    excess = lambda u: _peak_at(start, goal, 1.0 / u, profile) - v_peak  # rises with u = 1 / t1
    lo, hi = 1.0 / limit, 1.0 / (limit * 1e-3)
    f_lo, f_hi = excess(lo), excess(hi)
    if f_lo > 0:
        return limit
    while not np.isfinite(f_hi):  # too fast to plan at all: come closer
        hi, f_hi = 0.5 * (lo + hi), excess(0.5 * (lo + hi))
    side = 0
    for _ in range(200):
        u = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        f = excess(u)
        if abs(f) <= 1e-12 * v_peak or hi - lo <= 1e-15 * hi:
            return 1.0 / u
        if (f > 0) == (f_hi > 0):
            hi, f_hi = u, f
            f_lo, side = (f_lo / 2, 1) if side == 1 else (f_lo, 1)
        else:
            lo, f_lo = u, f
            f_hi, side = (f_hi / 2, -1) if side == -1 else (f_hi, -1)
    return 1.0 / u


def _move_draw(backwards=False, held=False, joints=3):
    def draw(rng):
        start = rng.uniform(-80, 80, joints)
        sign = -np.ones(joints) if backwards else rng.choice([-1, 1], joints)
        goal = start + sign * rng.uniform(5, 90, joints)
        if held:  # one joint (not the first) moves less than the servo's 1° step
            goal[1] = start[1] + rng.uniform(-0.4, 0.4)
        return start.round(2).tolist(), goal.round(2).tolist()

    return draw


#: The fastest peak a drawn move asks for (°/s): well within the paper's servo (903.9 °/s at PWM 255).
TOP = 600.0


def _drawn_move(pick, profile=None, **kwargs):
    """A draw of a move (see :func:`_move_draw`) and a profile with the number ``pick(rng, start,
    goal, profile)`` gives it (its t1 or its limit), drawn again where that gives None."""
    move = _move_draw(**kwargs)

    def draw(rng):
        while True:
            start, goal = move(rng)
            chosen = profile or str(rng.choice(["cubic", "quintic"]))
            number = pick(rng, start, goal, chosen)
            if number is not None:
                return [start, goal, number, chosen]

    return draw


def _peak_draw(profile=None, **kwargs):
    def pick(rng, start, goal, chosen):  # a t1 the servo can run: its fastest joint within TOP
        t1 = _down(_quiet(ml.t1_max, start, goal) * rng.uniform(0.4, 1.0))
        return t1 if _peak_at(start, goal, t1, chosen) <= TOP else None

    return _drawn_move(pick, profile, **kwargs)


def _limit_draw(profile=None, too_low=False, **kwargs):
    def pick(rng, start, goal, chosen):  # a limit within TOP, below or above the move's peak at t1,max
        floor_peak = _peak_ref(start, goal, _quiet(ml.t1_max, start, goal), chosen)
        v_peak = floor_peak * (rng.uniform(0.5, 0.95) if too_low else rng.uniform(1.1, 3.0))
        return round(float(v_peak), 2) if v_peak <= TOP else None

    return _drawn_move(pick, profile, **kwargs)


_PEAK_CASES = [
    ("Fig. 12's move as a cubic in t1 = 0.5 s: joint 1, the longest move, is the fastest",
     ([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 0.5, "cubic"), "the longest move", "the cubic"),
    ("Fig. 5's move, 10° in 0.3 s: the boundary speed v_min - 2.59 °/s counts",
     ([0.0], [10.0], 0.3, "cubic"), "the boundary speed", "the cubic"),
    ("the same move as a quintic peaks higher", ([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 0.5, "quintic"),
     "the quintic", "the quintic"),
    ("a move backwards counts by its distance", ([40.0, 10.0], [-20.0, 40.0], 0.8, "cubic"), "backwards", ""),
]

PEAK = Exercise(
    "peak-speed", "The fastest joint's peak speed in a planned move (closed form)", "peak_speed", 2.0,
    tuple(Case(name, fixed("peak_speed", [args], _peak_ref), rule=rule) for name, args, rule, _ in _PEAK_CASES)
    + (
        Case("quintic moves", drawn(_peak_draw("quintic"), _peak_ref, count=8), hidden=True, rule="the quintic"),
        Case("moves backwards", drawn(_peak_draw(backwards=True), _peak_ref, count=8), hidden=True, rule="backwards"),
        Case("random moves", drawn(_peak_draw(), _peak_ref, count=15), hidden=True, weight=2.0),
    ),
    forbidden=("ptp", "peak_velocity", "peak_speeds", "speed_bound", "schedule", "cubic", "quintic"),
    withheld=("profiles", "symbolic"),
)


def _own_move(params):
    return [(params["start"], params["goal"], params["v_peak"], profile) for profile in ("cubic", "quintic")]


def _move_of(rng) -> dict:
    start, goal = _move_draw()(rng)
    floor_peak = _peak_ref(start, goal, _quiet(ml.t1_max, start, goal), "quintic")
    return {"start": start, "goal": goal, "v_peak": round(float(floor_peak * rng.uniform(1.2, 2.5)), 1)}


_FIG12 = ([0.0, 0.0, 0.0], [53.0, 18.0, 30.0])
_T1_CASES = [
    ("Fig. 12's move kept within 150 °/s: the longest move sets t1", (*_FIG12, 150.0, "cubic"), "the longest move"),
    ("the quintic needs longer for the same limit", (*_FIG12, 150.0, "quintic"), "the quintic"),
    ("a move backwards counts by its distance", ([40.0, 10.0], [-20.0, 40.0], 90.0, "cubic"), "backwards"),
    ("a limit the floor cannot keep: t1,max, never longer", (*_FIG12, 60.0, "cubic"), "at most t1,max"),
    ("a joint that moves 0.4° is left out of t1,max", ([0.0, 0.0, 0.0], [60.0, 0.4, 20.0], 50.0, "cubic"),
     "less than 1°"),
]

T1_PEAK = Exercise(
    "t1-for-peak", "The shortest t1 for a peak-speed limit", "t1_for_peak", 3.0,
    (
        Case("your move (MOVE) at your speed limit, as a cubic and as a quintic", own("t1_for_peak", _own_move,
                                                                                      _t1_for_peak_ref),
             rule="the longest move"),
    )
    + tuple(Case(name, fixed("t1_for_peak", [args], _t1_for_peak_ref), rule=rule) for name, args, rule in _T1_CASES)
    + (
        Case("quintic moves", drawn(_limit_draw("quintic"), _t1_for_peak_ref, count=6), hidden=True,
             rule="the quintic"),
        Case("moves backwards", drawn(_limit_draw(backwards=True), _t1_for_peak_ref, count=6), hidden=True,
             rule="backwards"),
        Case("limits the floor cannot keep", drawn(_limit_draw(too_low=True), _t1_for_peak_ref, count=6), hidden=True,
             rule="at most t1,max"),
        Case("a joint that moves less than 1°", drawn(_limit_draw(held=True, too_low=True), _t1_for_peak_ref,
                                                     count=4), hidden=True, rule="less than 1°"),
        Case("random moves and limits", drawn(_limit_draw(), _t1_for_peak_ref, count=12), hidden=True, weight=2.0),
    ),
    forbidden=("ptp", "peak_velocity", "peak_speeds", "speed_bound", "schedule", "t1_max", "cubic", "quintic"),
    withheld=("profiles", "symbolic", "planner.timing"),
    parameters=Parameters("MOVE", {"start": [0.0, 0.0, 0.0], "goal": [53.0, 18.0, 30.0], "v_peak": 120.0},
                          _move_of, "your move: start and goal (°) and the speed limit v_peak (°/s)"),
)


# ---- E8: reading a schedule (which profile, boundary speed and k made it) ------------------------
#: How many instants the plot's curves are sampled at: (i + 1/2) t1 / 512, never on a slot's edge.
SAMPLES = 512


def _planned(q0, q1, profile: str, boundary: float, t1):
    return _quiet(ml.ptp, [q0], [q1], profile=profile, boundary_margin=ml.PAPER.v_min - boundary, t1=t1)


def _staircase(move, k: int, times: np.ndarray) -> np.ndarray:
    """The command in effect at each of ``times`` in ``move``'s schedule of ``k`` slots."""
    sched = ml.schedule(move, k)
    return sched.velocity[np.searchsorted(sched.t, times, side="right") - 1, 0]


def _instants(move) -> np.ndarray:
    return move.duration * (np.arange(SAMPLES) + 0.5) / SAMPLES


def schedule_plot(q0, q1, profile: str, boundary: float, k: int, t1=None) -> dict:
    """What a schedule's plot shows of one joint's move from ``q0`` to ``q1`` planned with
    ``profile``, leaving and arriving at ``boundary`` °/s, in ``k`` slots: the travel time,
    the instants, the planned velocity and the commanded velocity (the staircase) there."""
    move = _planned(q0, q1, profile, boundary, t1)
    times = _instants(move)
    return {"t1": float(move.duration), "times": times.tolist(), "planned": move.at(times).v[:, 0].tolist(),
            "commanded": _staircase(move, k, times).tolist()}


def _explained_by_one_k(q0, q1, profile, boundary, k, t1) -> bool:
    """No other number of slots from 1 to 60 draws the same staircase."""
    move = _planned(q0, q1, profile, boundary, t1)
    times = _instants(move)
    mine = _staircase(move, k, times)
    return not any(np.allclose(mine, _staircase(move, j, times), rtol=0, atol=1e-9) for j in range(1, 61) if j != k)


def _reading(choice) -> tuple:
    """A case's arguments and expected answer from a drawn choice."""
    q0, q1, profile, boundary, k, t1 = choice
    plot = schedule_plot(q0, q1, profile, boundary, k, t1)
    return (plot["t1"], plot["times"], plot["planned"], plot["commanded"]), (3 if profile == "cubic" else 5,
                                                                             boundary, k)


def _judge_reading(got, expected, what: str) -> dict:
    """Each criterion's verdict: the profile's degree, the boundary speed (within 0.001 °/s) and k."""
    try:
        degree, boundary, k = answer(got, (3,), what)
    except AssertionError as err:
        return {name: str(err) for name in ("profile", "boundary speed", "k")}
    want_degree, want_boundary, want_k = expected
    return {
        "profile": "" if degree == want_degree else f"{what}: the profile's degree is {want_degree}, not {degree:g}",
        "boundary speed": "" if abs(boundary - want_boundary) <= 1e-3 else
        f"{what}: it leaves at {want_boundary:.4g} °/s, not {boundary:.4g}",
        "k": "" if k == want_k else f"{what}: {want_k} slots, not {k:g}",
    }


def _reading_case(choices, hidden: bool = False):
    """Each schedule of ``choices`` (a list, or a function of the run's generator giving one)
    read by the student's function; a criterion is met where it is right for all of them."""

    def run(call, rng, params):
        drawn_ = [on_grader(choices, rng) for _ in range(6)] if callable(choices) else choices
        verdicts: dict = {}
        for choice in drawn_:
            args, expected = on_grader(_reading, choice)
            what = "a hidden schedule" if hidden else f"the schedule of {choice[0]:g}° -> {choice[1]:g}°"
            for name, why in _judge_reading(call(*args), expected, what).items():
                verdicts[name] = verdicts.get(name) or why
        return verdicts

    return run


def _choice_draw(profile=None, boundary=None, backwards=False, k_range=(2, 25)):
    def draw(rng):
        for _ in range(20):
            dq = rng.uniform(10, 90) * (-1 if backwards else rng.choice([-1, 1]))
            q0 = float(round(rng.uniform(-60, 60), 2))
            b = float(round(rng.uniform(0, ml.PAPER.v_min - 0.5), 2)) if boundary is None else boundary
            p = profile or str(rng.choice(["cubic", "quintic"]))
            k = int(rng.integers(*k_range))
            t1 = _down(abs(dq) / ml.PAPER.v_min * rng.uniform(0.5, 1.0))
            choice = (q0, float(round(q0 + dq, 2)), p, b, k, t1)
            if _explained_by_one_k(*choice):
                return choice
        raise ValueError("no schedule that one k explains was drawn")

    return draw


READ = Exercise(
    "read-schedule", "Which profile, boundary speed and k made this schedule", "read_schedule", 4.0,
    (
        Case("Fig. 5's schedule: 10° in 0.3 s", _reading_case([(0.0, 10.0, "cubic", 25.0, 10, 0.3)]),
             rule="the cubic"),
        Case("a quintic: 40° in 1.2 s in 7 slots", _reading_case([(0.0, 40.0, "quintic", 22.0, 7, 1.2)]),
             rule="the quintic"),
        Case("rest to rest: boundary speed 0", _reading_case([(10.0, 70.0, "cubic", 0.0, 12, 2.0)]),
             rule="rest to rest"),
        Case("a move backwards", _reading_case([(30.0, -20.0, "quintic", 15.0, 5, 1.5)]), rule="backwards"),
        Case("a slow move whose floor raises several slots to v_min",
             _reading_case([(0.0, 30.0, "cubic", 25.0, 16, 1.05)]), rule="the floor"),
        Case("quintic schedules", _reading_case(_choice_draw("quintic"), True), hidden=True, rule="the quintic"),
        Case("rest-to-rest schedules", _reading_case(_choice_draw(boundary=0.0), True), hidden=True,
             rule="rest to rest"),
        Case("moves backwards", _reading_case(_choice_draw(backwards=True), True), hidden=True, rule="backwards"),
        Case("many slots", _reading_case(_choice_draw(k_range=(20, 41)), True), hidden=True, rule="the floor"),
        Case("random schedules", _reading_case(_choice_draw(), True), hidden=True, weight=2.0),
    ),
    timeout=10.0,
    forbidden=("sample_slots",),  # ml.schedule draws the notebook's own example; in the sandbox it raises
    withheld=("profiles", "symbolic", "planner.sampling"),
    criteria=(("profile", 1.0), ("boundary speed", 1.0), ("k", 1.0)),
)


# ---- E9: the v_min at which synchronised lines work --------------------------------------------
def _sync_ref(start, goal, v_limit, resolution):
    """The largest v_min at which no joint of the synchronised line averages more than
    ``v_limit`` over a segment: per segment, t1 = the shortest moving joint's distance / v_min, so
    the fastest joint averages v_min times the ratio of the longest to the shortest move."""
    plan = _quiet(ml.linear, start, goal, robot=ml.RRRScara(), resolution=resolution)
    ratios = []
    for seg, moving in zip(plan.segments, plan.moving):
        way = np.abs(seg.q1 - seg.q0)[moving]
        ratios.append(way.min() / way.max())
    return v_limit * min(ratios)


def _sync_draw(reverse=False, resolution=None):
    def draw(rng):
        start, goal, _ = _random_line(rng)
        if reverse:
            start, goal = goal, start
        res = resolution if resolution is not None else round(float(rng.uniform(2, 15)), 1)
        return [start, goal, round(float(rng.uniform(40, 150)), 1), res]

    return draw


FIG10 = ([161.37, -113.63, 0.0], [161.37, 10.13, 0.0])
SYNC = Exercise(
    "sync-v-min", "The v_min at which a synchronised line keeps its joints' speeds", "sync_v_min", 4.0,
    (
        Case("your line (SYNC_LINE) at 5 mm", own("sync_v_min", lambda p: [(p["start"], p["goal"], p["v_limit"], 5.0)],
                                                  _sync_ref), rule="the shortest move sets t1"),
        Case("the paper's Fig. 10 line at 5 mm, within 60 °/s",
             fixed("sync_v_min", [(*FIG10, 60.0, 5.0)], _sync_ref), rule="the shortest move sets t1"),
        Case("the same line the other way: joints moving backwards count by their distance",
             fixed("sync_v_min", [(FIG10[1], FIG10[0], 60.0, 5.0)], _sync_ref), rule="backwards"),
        Case("a line along which joint 1 turns less than 1° a point: held, and carried on to where it moves",
             fixed("sync_v_min", [([188.92, -3.77, 0.0], [137.38, 67.23, 0.0], 80.0, 5.0)], _sync_ref),
             rule="less than 1°"),
        Case("a coarser resolution: 10 mm", fixed("sync_v_min", [(*FIG10, 60.0, 10.0)], _sync_ref),
             rule="the resolution"),
        Case("lines the other way", drawn(_sync_draw(reverse=True, resolution=5.0), _sync_ref, count=4), hidden=True,
             rule="backwards"),
        Case("other resolutions", drawn(_sync_draw(), _sync_ref, count=4), hidden=True, rule="the resolution"),
        Case("random lines at 5 mm", drawn(_sync_draw(resolution=5.0), _sync_ref, count=6), hidden=True, weight=2.0),
    ),
    timeout=10.0,
    forbidden=("linear", "ptp", "continuous_ptp", "split_moves", "plan_waypoints"),
    withheld=("profiles", "planner.moves"),
    parameters=Parameters("SYNC_LINE", {"start": FIG10[0], "goal": FIG10[1], "v_limit": 60.0},
                          lambda rng: dict(zip(("start", "goal", "v_limit"), _sync_draw(resolution=5.0)(rng)[:3])),
                          "your line: its start and goal poses (x, y in mm, rotZ in °) and the speed limit (°/s)"),
)


# ---- E10: choosing k and the sampling instant ---------------------------------------------------
SAMPLINGS = {0.0: "start", 0.5: "midpoint", 1.0: "end"}


def _slots_ref(q0, q1, t1, k, offset):
    move = _quiet(ml.ptp, [q0], [q1], t1=t1)
    return ml.schedule(move, int(k), sampling=SAMPLINGS[offset]).velocity[:, 0]


def _distance_error(q0, q1, t1, k, offset) -> float:
    return abs(float(_slots_ref(q0, q1, t1, k, offset).sum()) * t1 / k - (q1 - q0))


def _choose_ref(q0, q1, t1, offset, tolerance):
    """The fewest slots (1 to 100) whose commands cover the move's distance within ``tolerance``
    degrees; 100 where none does."""
    return next((k for k in range(1, 101) if _distance_error(q0, q1, t1, k, offset) <= tolerance), 100)


def _slot_draw(offsets=tuple(SAMPLINGS), backwards=False, floor=False, tolerance=False):
    def draw(rng):
        dq = rng.uniform(10, 90) * (-1 if backwards else rng.choice([-1, 1]))
        q0 = round(float(rng.uniform(-60, 60)), 2)
        share = rng.uniform(0.85, 1.0) if floor else rng.uniform(0.3, 1.0)  # near t1,max the floor raises slots
        t1 = _down(abs(dq) / ml.PAPER.v_min * share)
        off = float(rng.choice(offsets))
        if tolerance:  # choose-slots: (q0, q1, t1, offset, tolerance)
            return [q0, round(q0 + float(dq), 2), t1, off, round(float(10 ** rng.uniform(-2.5, 0)), 5)]
        return [q0, round(q0 + float(dq), 2), t1, int(rng.integers(1, 30)), off]  # slot-velocities: (.., k, offset)

    return draw


SLOTS = Exercise(
    "slot-velocities", "The commanded velocity of each slot (k slots, a sampling instant, the floor)",
    "slot_velocities", 2.0,
    (
        Case("Fig. 5's move in 10 slots at their midpoints", fixed("slot_velocities", [(0.0, 10.0, 0.3, 10, 0.5)],
                                                                   _slots_ref), rule="the midpoint"),
        Case("the published library's choice: each slot's end",
             fixed("slot_velocities", [(0.0, 10.0, 0.3, 10, 1.0)], _slots_ref), rule="the end"),
        Case("each slot's start", fixed("slot_velocities", [(0.0, 40.0, 1.0, 6, 0.0)], _slots_ref), rule="the start"),
        Case("a move backwards: the floor is -v_min",
             fixed("slot_velocities", [(20.0, -30.0, 1.7, 8, 0.5)], _slots_ref), rule="backwards"),
        Case("midpoint sampling", drawn(_slot_draw((0.5,)), _slots_ref, count=6), hidden=True, rule="the midpoint"),
        Case("end sampling", drawn(_slot_draw((1.0,)), _slots_ref, count=6), hidden=True, rule="the end"),
        Case("moves backwards", drawn(_slot_draw(backwards=True), _slots_ref, count=6), hidden=True, rule="backwards"),
        Case("random moves", drawn(_slot_draw(), _slots_ref, count=10), hidden=True, weight=2.0),
    ),
    forbidden=("schedule", "sample_slots"),
    withheld=("profiles", "symbolic", "planner.sampling"),
)

CHOOSE_SLOTS = Exercise(
    "choose-slots", "The fewest slots whose commands cover the move", "choose_slots", 3.0,
    (
        Case("Fig. 12's joint 1 at the midpoints, within 0.5°",
             fixed("choose_slots", [(0.0, 53.0, 0.6524, 0.5, 0.5)], _choose_ref, judge=close(0)), rule="the midpoint"),
        Case("the same at the slots' ends needs more slots",
             fixed("choose_slots", [(0.0, 53.0, 0.6524, 1.0, 0.5)], _choose_ref, judge=close(0)), rule="the end"),
        Case("the floor's extra distance never goes: no k up to 100 covers 18° within 0.05°, so 100",
             fixed("choose_slots", [(0.0, 18.0, 0.6524, 0.5, 0.05)], _choose_ref, judge=close(0)),
             rule="the floor"),
        Case("a move backwards", fixed("choose_slots", [(30.0, -30.0, 1.5, 0.5, 0.2)], _choose_ref, judge=close(0)),
             rule="backwards"),
        Case("moves near t1,max, where the floor raises slots",
             drawn(_slot_draw(floor=True, tolerance=True), _choose_ref, count=5, judge=close(0)), hidden=True,
             rule="the floor"),
        Case("end and start sampling",
             drawn(_slot_draw((0.0, 1.0), tolerance=True), _choose_ref, count=5, judge=close(0)),
             hidden=True, rule="the end"),
        Case("moves backwards", drawn(_slot_draw(backwards=True, tolerance=True), _choose_ref, count=5,
                                      judge=close(0)), hidden=True, rule="backwards"),
        Case("random moves and tolerances", drawn(_slot_draw(tolerance=True), _choose_ref, count=8, judge=close(0)),
             hidden=True, weight=2.0),
    ),
    timeout=10.0,
    forbidden=("schedule", "sample_slots"),
    withheld=("profiles", "symbolic", "planner.sampling"),
)


# ---- E11: fitting eq 17, and where it fails near the dead band ----------------------------------
#: The PWM values a student measures at (two inside the dead band, where the motor stands), up to
#: where the fastest of the servos drawn stays below the simulated servo's top speed.
MEASURED_PWM = (0, 4, 8, 9, 10, 11, 12, 14, 16, 20, 25, 30, 40, 50, 60, 70)


def measurements(rng, *, both_ways: bool = False) -> dict:
    """A servo's measured steady speeds: the simulator's true speed curve (a line that bends down
    to v_min near the dead band) of a motor drawn near the paper's, with a little noise."""
    servo = ml.ServoDynamics(v_min=float(rng.uniform(25, 28)), slope=float(rng.uniform(3.3, 3.7)),
                             intercept=float(rng.uniform(7, 11)), knee_pwm=float(rng.uniform(1.5, 3.0)),
                             gain=float(rng.uniform(0.95, 1.05)))
    pwm = np.array(MEASURED_PWM + tuple(-p for p in MEASURED_PWM[2::2]) * both_ways, dtype=float)
    speed = servo.steady_speed(pwm)
    speed = np.where(speed != 0, speed + rng.normal(0, 0.3, pwm.size), 0.0)
    return {"pwm": pwm.astype(int).tolist(), "velocity": speed.round(2).tolist()}


def _fit_ref(pwm, velocity):
    line = ml.Servo.fit(pwm, velocity, mirror=True).forward
    return [line.slope, line.intercept]


def _trusted_ref(pwm, velocity, tolerance):
    """The smallest measured PWM from which every forward measurement is within ``tolerance`` of
    the line fitted to them all (outside the dead band); 256 where none is."""
    slope, intercept = _fit_ref(pwm, velocity)
    p, v = np.asarray(pwm, dtype=float), np.asarray(velocity, dtype=float)
    keep = p >= 8
    p, v = p[keep], v[keep]
    off = np.abs(slope * p + intercept - v) > tolerance
    for candidate in np.sort(p):
        if not off[p >= candidate].any():
            return int(candidate)
    return 256


def _data_draw(tolerance=None, both_ways=False):
    def draw(rng):
        data = measurements(rng, both_ways=both_ways)
        args = [data["pwm"], data["velocity"]]
        return args if tolerance is None else args + [round(float(rng.uniform(*tolerance)), 2)]

    return draw


PAPER_PWM = [8, 8, 20, 40, 60]
PAPER_SPEEDS = [27.5, 27.7, 79.0, 149.0, 219.0]
#: Everyone's measurements where the assignment draws no variants: the paper's servo, as the
#: simulator models it (eq 17's line, bent down to Table 1's 27.59 °/s at PWM 8), without noise.
_NOMINAL = {"pwm": list(MEASURED_PWM),
            "velocity": ml.ServoDynamics().steady_speed(np.array(MEASURED_PWM, dtype=float)).round(2).tolist()}
_MEASURED = Parameters("MEASURED", _NOMINAL, lambda rng: measurements(rng),
                       "your servo's measurements: PWM and steady speed (°/s)")

FIT = Exercise(
    "fit-line", "The eq 17 line fitted to measurements", "fit_line", 2.0,
    (
        Case("your measurements (MEASURED)", own("fit_line", lambda p: [(p["pwm"], p["velocity"])], _fit_ref),
             rule="least squares"),
        Case("five measurements like Fig. 6's", fixed("fit_line", [(PAPER_PWM, PAPER_SPEEDS)], _fit_ref),
             rule="least squares"),
        Case("measurements inside the dead band (PWM below 8) are left out",
             fixed("fit_line", [([0, 4, *PAPER_PWM], [0.0, 0.0, *PAPER_SPEEDS])], _fit_ref), rule="the dead band"),
        Case("the reverse direction's measurements are left out: this is the forward line",
             fixed("fit_line", [([*PAPER_PWM, -20, -40], [*PAPER_SPEEDS, -78.0, -150.0])], _fit_ref),
             rule="forward only"),
        Case("measurements in both directions", drawn(_data_draw(both_ways=True), _fit_ref, count=5), hidden=True,
             rule="forward only"),
        Case("random servos", drawn(_data_draw(), _fit_ref, count=8), hidden=True, weight=2.0),
    ),
    forbidden=("fit", "Servo", "PwmLine", "paper", "PAPER"),
    withheld=("motor", "control"),
    parameters=_MEASURED,
)

TRUSTED = Exercise(
    "trusted-from", "From which PWM on the fitted line can be trusted", "trusted_from", 3.0,
    (
        Case("your measurements (MEASURED), within 2 °/s",
             own("trusted_from", lambda p: [(p["pwm"], p["velocity"], 2.0)], _trusted_ref, judge=close(0)),
             rule="every measurement from there up"),
        Case("the paper's servo as the simulator models it, within 2 °/s",
             fixed("trusted_from", [(_MEASURED.default["pwm"], _MEASURED.default["velocity"], 2.0)], _trusted_ref,
                   judge=close(0)), rule="every measurement from there up"),
        Case("a tolerance no measurement keeps: 256",
             fixed("trusted_from", [(_MEASURED.default["pwm"], _MEASURED.default["velocity"], 0.001)], _trusted_ref,
                   judge=close(0)), rule="none: 256"),
        Case("measurements in both directions: only the forward ones count",
             fixed("trusted_from", [([*_MEASURED.default["pwm"], -20, -40], [*_MEASURED.default["velocity"], -71.0,
                                                                            -141.0], 3.0)], _trusted_ref,
                   judge=close(0)), rule="forward only"),
        Case("tight tolerances", drawn(_data_draw(tolerance=(0.3, 1.0)), _trusted_ref, count=5, judge=close(0)),
             hidden=True, rule="every measurement from there up"),
        Case("measurements in both directions", drawn(_data_draw(tolerance=(1.0, 4.0), both_ways=True), _trusted_ref,
                                                      count=5, judge=close(0)), hidden=True, rule="forward only"),
        Case("random servos and tolerances", drawn(_data_draw(tolerance=(0.5, 5.0)), _trusted_ref, count=8,
                                                   judge=close(0)), hidden=True, weight=2.0),
    ),
    forbidden=("fit", "Servo", "PwmLine", "paper", "PAPER"),
    withheld=("motor", "control"),
    parameters=_MEASURED,
)

DESIGN = (PEAK, T1_PEAK, READ, SYNC, SLOTS, CHOOSE_SLOTS, FIT, TRUSTED)
