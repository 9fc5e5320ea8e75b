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
from functools import lru_cache
from types import SimpleNamespace

import numpy as np

from ..errors import MorolabError, MorolabWarning
from ..motor import PAPER, Servo
from ..planner import BOUNDARY_MARGIN, linear, ptp, schedule, t1_max
from ..robots import RRRScara
from ..sim import ServoDynamics
from .kit import Case, Exercise, Parameters, Rule, answer, close, drawn, drawn_set, fixed, on_grader, own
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
    """``fn`` with the planner's notes (held joints, commands the floor raises) kept quiet: the
    grader's own calls."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MorolabWarning)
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


def _peak_draw(profile=None, share=(0.4, 1.0), **kwargs):
    def pick(rng, start, goal, chosen):  # a t1 the servo can run: its fastest joint within TOP
        t1 = _down(_quiet(ml.t1_max, start, goal) * rng.uniform(*share))
        return t1 if _peak_at(start, goal, t1, chosen) <= TOP else None

    return _drawn_move(pick, profile, **kwargs)


def _limit_draw(profile=None, too_low=False, **kwargs):
    """A move and a limit within TOP, above the move's peak at t1,max (a limit the floor keeps),
    below it (``too_low``: one it cannot keep) or either (``too_low=None``)."""

    def pick(rng, start, goal, chosen):
        floor_peak = _peak_ref(start, goal, _quiet(ml.t1_max, start, goal), chosen)
        low = rng.uniform() < 0.5 if too_low is None else too_low
        v_peak = floor_peak * (rng.uniform(0.5, 0.95) if low else rng.uniform(1.1, 3.0))
        return round(float(v_peak), 2) if v_peak <= TOP else None

    return _drawn_move(pick, profile, **kwargs)


def _longest_not_first(args, expected) -> bool:
    way = np.abs(np.subtract(args[1], args[0]))
    return int(np.argmax(way)) != 0


def _kept(args, expected) -> bool:
    """The limit is one the floor keeps: the answer is shorter than t1,max."""
    return float(expected) < _quiet(ml.t1_max, args[0], args[1]) * (1 - 1e-9)


def _not_kept(args, expected) -> bool:
    return not _kept(args, expected)


_PEAK_CASES = [
    ("Fig. 12's move as a cubic in t1 = 0.5 s: joint 1, the longest move, is the fastest",
     ([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 0.5, "cubic"), "the longest move"),
    ("Fig. 5's move, 10° in 0.3 s: the boundary speed v_min - 2.59 °/s counts",
     ([0.0], [10.0], 0.3, "cubic"), "the boundary speed"),
    ("the same move as a quintic peaks higher", ([0.0, 0.0, 0.0], [53.0, 18.0, 30.0], 0.5, "quintic"), "the quintic"),
    ("a move backwards counts by its distance", ([40.0, 10.0], [-20.0, 40.0], 0.8, "cubic"), "backwards"),
]
PEAK_RULES = (
    Rule("the longest move", r"Every joint takes the same $t_1$, so the joint with the longest move is the fastest."),
    Rule("backwards", "A joint moving backwards counts by its distance: its peak is the size of its speed."),
    Rule("the boundary speed", "The boundary speed counts: the peak is not that of a move from rest."),
    Rule("the quintic", "The cubic and the quintic peak at other multiples: derive both."),
)
PEAK = Exercise(
    "peak-speed", "The fastest joint's peak speed in a planned move (closed form)", "peak_speed", 2.0,
    tuple(Case(name, fixed("peak_speed", [args], _peak_ref), rule=rule) for name, args, rule in _PEAK_CASES)
    + (
        Case("quintic moves", drawn(_peak_draw("quintic"), _peak_ref, count=8), hidden=True, rule="the quintic"),
        Case("moves backwards", drawn(_peak_draw(backwards=True), _peak_ref, count=8), hidden=True, rule="backwards"),
        Case("slow moves near t1,max", drawn(_peak_draw(share=(0.85, 1.0)), _peak_ref, count=6), hidden=True,
             rule="the boundary speed"),
        Case("random moves", drawn(_peak_draw(), _peak_ref, count=15, needs=(_longest_not_first,)), hidden=True,
             weight=2.0, rule="the longest move"),
    ),
    forbidden=("ptp", "peak_velocity", "peak_speeds", "speed_bound", "schedule", "cubic", "quintic"),
    withheld=("profiles", "symbolic"),
    rules=PEAK_RULES,
)


def _own_move(params):
    return [(params["start"], params["goal"], params["v_peak"], profile) for profile in ("cubic", "quintic")]


def _move_of(rng) -> dict:
    start, goal = _move_draw()(rng)
    floor_peak = _peak_ref(start, goal, _quiet(ml.t1_max, start, goal), "quintic")
    return {"start": start, "goal": goal, "v_peak": round(float(floor_peak * rng.uniform(1.2, 2.5)), 1)}


_FIG12 = ([0.0, 0.0, 0.0], [53.0, 18.0, 30.0])
_T1_CASES = [
    ("Fig. 12's move kept within 150 °/s: the longest move sets t1", (*_FIG12, 150.0, "cubic"), "within the limit"),
    ("the quintic needs longer for the same limit", (*_FIG12, 150.0, "quintic"), "the quintic"),
    ("a move backwards counts by its distance", ([40.0, 10.0], [-20.0, 40.0], 90.0, "cubic"), "backwards"),
    ("a limit the floor cannot keep: t1,max, never longer", (*_FIG12, 60.0, "cubic"), "at most t1,max"),
    ("a joint that moves 0.4° is left out of t1,max", ([0.0, 0.0, 0.0], [60.0, 0.4, 20.0], 50.0, "cubic"),
     "less than 1°"),
]
T1_PEAK_RULES = (
    Rule("within the limit", r"the shortest $t_1$ at which no joint of the planner's move runs faster than `v_peak`"),
    Rule("at most t1,max", r"a move never takes longer than $t_{1,max}$ (eq 16): where even $t_{1,max}$ is too fast "
                           r"for the limit, return $t_{1,max}$, the slowest move the floor allows"),
    Rule("less than 1°", r"joints moving less than 1° are left out of $t_{1,max}$"),
    Rule("the quintic", '`profile` is `"cubic"` or `"quintic"`, as in part 1'),
    Rule("backwards", "a joint moving backwards counts by its distance"),
)


def _t1_category(name, rule, count=6, needs=(), weight=1.0, **kwargs):
    return Case(name, drawn(_limit_draw(**kwargs), _t1_for_peak_ref, count=count, needs=needs), hidden=True,
                rule=rule, weight=weight)


T1_PEAK = Exercise(
    "t1-for-peak", "The shortest t1 for a peak-speed limit", "t1_for_peak", 3.0,
    (
        Case("your move (MOVE) at your speed limit, as a cubic and as a quintic", own("t1_for_peak", _own_move,
                                                                                      _t1_for_peak_ref),
             rule="within the limit"),
    )
    + tuple(Case(name, fixed("t1_for_peak", [args], _t1_for_peak_ref), rule=rule) for name, args, rule in _T1_CASES)
    + (
        _t1_category("quintic moves", "the quintic", profile="quintic"),
        _t1_category("moves backwards", "backwards", backwards=True),
        _t1_category("limits the floor can and cannot keep", "at most t1,max", needs=(_kept, _not_kept),
                     too_low=None),
        _t1_category("a joint that moves less than 1°", "less than 1°", needs=(_kept, _not_kept), held=True,
                     too_low=None),
        _t1_category("random moves and limits", "within the limit", count=12, weight=2.0),
    ),
    forbidden=("ptp", "peak_velocity", "peak_speeds", "speed_bound", "schedule", "t1_max", "cubic", "quintic"),
    withheld=("profiles", "symbolic", "planner.timing"),
    parameters=Parameters("MOVE", {"start": [0.0, 0.0, 0.0], "goal": [53.0, 18.0, 30.0], "v_peak": 120.0},
                          _move_of, "your move: start and goal (°) and the speed limit v_peak (°/s)"),
    rules=T1_PEAK_RULES,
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
    """No other number of slots from 1 to 60 draws the same staircase. (Only a k with a slot
    boundary at each of the staircase's steps can draw it: the others are passed over unplayed.)"""
    move = _planned(q0, q1, profile, boundary, t1)
    times = _instants(move)
    mine = _staircase(move, k, times)
    steps = np.flatnonzero(np.abs(np.diff(mine)) > 1e-9) + 1  # sample n differs from n - 1
    return not any(np.allclose(mine, _staircase(move, j, times), rtol=0, atol=1e-9)
                   for j in range(1, 61) if j != k and _bounds_every_step(steps, j))


def _bounds_every_step(steps: np.ndarray, j: int) -> bool:
    """Whether ``j`` slots have a boundary (a multiple of t1 / j) at every one of ``steps`` (sample
    indices where a staircase's command changes: between instants (n - 1/2) and (n + 1/2) of
    t1 / SAMPLES), within a sample more each way; without one, j cannot draw that staircase."""
    at = steps / SAMPLES
    return bool(np.all(np.abs(np.rint(at * j) / j - at) <= 1.5 / SAMPLES))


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


def _reading_case(choices, needs=()):
    """The schedules of ``choices`` read by the student's function: a list (a visible case), or
    a draw of one from the run's generator (a hidden category of :data:`READINGS` schedules, drawn
    as :func:`~morolab.grading.kit.drawn_set` draws them, each of ``needs`` met by one of them); a
    criterion is met where it is right for all of them."""

    def one(rng):
        choice = choices(rng)
        return choice, (3 if choice[2] == "cubic" else 5, choice[3], choice[4])

    def run(call, rng, params):
        drawn_ = ([c for c, _ in on_grader(drawn_set, one, READINGS, needs, rng, _one_k)] if callable(choices)
                  else choices)
        verdicts: dict = {}
        for choice in drawn_:
            args, expected = on_grader(_reading, choice)
            what = "a hidden schedule" if callable(choices) else f"the schedule of {choice[0]:g}° -> {choice[1]:g}°"
            for name, why in _judge_reading(call(*args), expected, what).items():
                verdicts[name] = verdicts.get(name) or why
        return verdicts

    return run


#: How many schedules a hidden category of E8 reads.
READINGS = 8


def _choice_draw(profile=None, boundary=None, backwards=False, k_range=(2, 25), resting=0.0):
    """A schedule to read: its move (backwards, or either way), profile (or either), boundary speed
    (or any below v_min; 0 with probability ``resting``), k from ``k_range`` and t1. Whether one k
    alone explains it is :func:`_one_k`'s to say (a costly test, tried last)."""

    def draw(rng):
        dq = rng.uniform(10, 90) * (-1 if backwards else rng.choice([-1, 1]))
        q0 = float(round(rng.uniform(-60, 60), 2))
        b = float(round(rng.uniform(0, ml.PAPER.v_min - 0.5), 2)) if boundary is None else boundary
        b = 0.0 if rng.uniform() < resting else b
        p = profile or str(rng.choice(["cubic", "quintic"]))
        k = int(rng.integers(*k_range))
        t1 = _down(abs(dq) / ml.PAPER.v_min * rng.uniform(0.5, 1.0))
        return (q0, float(round(q0 + dq, 2)), p, b, k, t1)

    return draw


def _one_k(choice, expected) -> bool:
    """No other number of slots draws the same staircase (see :func:`_explained_by_one_k`)."""
    return _explained_by_one_k(*choice)


def _of(criterion: int, test):
    """A need on one schedule's expected ``(degree, boundary speed, k)``."""
    need = lambda choice, expected: bool(test(expected[criterion]))
    need.__name__ = getattr(test, "__name__", "a need")
    return need


#: What every hidden category of E8 varies, so that no constant reading meets a criterion: both
#: profiles, boundary speeds below and above half of v_min, and an odd and an even k.
VARIED = (_of(0, lambda d: d == 3), _of(0, lambda d: d == 5), _of(1, lambda b: b < ml.PAPER.v_min / 2),
          _of(1, lambda b: b >= ml.PAPER.v_min / 2), _of(2, lambda k: k % 2 == 1), _of(2, lambda k: k % 2 == 0))
FROM_REST = (_of(1, lambda b: b == 0), _of(1, lambda b: b > 0))


def _repeats(choice, expected) -> bool:
    """Two neighbouring slots command the same: the staircase shows fewer steps than k."""
    commanded = np.asarray(schedule_plot(*choice)["commanded"])
    return 1 + int(np.count_nonzero(np.diff(commanded))) < choice[4]

READ_RULES = (
    Rule("the degree", r"A cubic's planned velocity is a parabola in $t$ (degree 2); a quintic's has degree 4."),
    Rule("the boundary speed", r"The boundary speed is the planned velocity's size at $t = 0$ (and $t_1$); 0 for a "
                               "move from rest"),
    Rule("the slots", r"The slots are $t_1/k$ long."),
    Rule("backwards", r"A move backwards has negative velocities, and its floor is $-v_{min}$."),
)
READ = Exercise(
    "read-schedule", "Which profile, boundary speed and k made this schedule", "read_schedule", 4.0,
    (
        Case("Fig. 5's schedule: 10° in 0.3 s", _reading_case([(0.0, 10.0, "cubic", 25.0, 10, 0.3)]),
             rule="the degree"),
        Case("a quintic: 40° in 1.2 s in 7 slots", _reading_case([(0.0, 40.0, "quintic", 22.0, 7, 1.2)]),
             rule="the degree"),
        Case("rest to rest: boundary speed 0", _reading_case([(10.0, 70.0, "cubic", 0.0, 12, 2.0)]),
             rule="the boundary speed"),
        Case("a move backwards", _reading_case([(30.0, -20.0, "quintic", 15.0, 5, 1.5)]), rule="backwards"),
        Case("a slow move whose floor raises several slots to v_min",
             _reading_case([(0.0, 30.0, "cubic", 25.0, 16, 1.05)]), rule="the slots"),
        Case("quintic and cubic schedules", _reading_case(_choice_draw(), VARIED), hidden=True, rule="the degree"),
        Case("schedules from rest and on the move", _reading_case(_choice_draw(resting=0.5), VARIED + FROM_REST),
             hidden=True, rule="the boundary speed"),
        Case("moves backwards", _reading_case(_choice_draw(backwards=True), VARIED), hidden=True, rule="backwards"),
        Case("many slots", _reading_case(_choice_draw(k_range=(20, 41)), VARIED + (_repeats,)), hidden=True,
             rule="the slots"),
        Case("random schedules", _reading_case(_choice_draw(k_range=(2, 41)), VARIED), hidden=True, weight=2.0,
             rule="the degree"),
    ),
    timeout=10.0,
    forbidden=("sample_slots",),  # ml.schedule draws the notebook's own example; in the sandbox it raises
    withheld=("profiles", "symbolic", "planner.sampling"),
    criteria=(("profile", 1.0), ("boundary speed", 1.0), ("k", 1.0)),
    rules=READ_RULES,
)


# ---- E9: the v_min at which synchronised lines work --------------------------------------------
@lru_cache(maxsize=64)
def _line_plan(start: tuple, goal: tuple, resolution: float):
    """The planner's synchronised line (kept for the few calls that ask about the same line)."""
    return _quiet(ml.linear, list(start), list(goal), robot=ml.RRRScara(), resolution=resolution)


def _synchronised(args):
    return _line_plan(tuple(args[0]), tuple(args[1]), float(args[3]))


def _sync_ref(start, goal, v_limit, resolution):
    """The largest v_min at which no joint of the synchronised line averages more than
    ``v_limit`` over a segment: per segment, t1 = the shortest moving joint's distance / v_min, so
    the fastest joint averages v_min times the ratio of the longest to the shortest move."""
    plan = _synchronised((start, goal, v_limit, resolution))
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


def _fine_draw(rng):
    """A line at a resolution near the servos' 1° (0.8 to 1.5 mm), where points pass by at which
    no joint would turn a whole degree."""
    start, goal, _ = _random_line(rng)
    return [start, goal, round(float(rng.uniform(40, 150)), 1), round(float(rng.uniform(0.8, 1.5)), 2)]


def _holds(args, expected) -> bool:
    """At some point of the line a joint holds (it would turn less than 1°) while another moves."""
    return bool((~_synchronised(args).moving).any())


def _backwards_decides(args, expected) -> bool:
    """In the segment whose ratio sets the answer, its shortest or its longest moving step turns a
    joint backwards: counted by its sign, the answer would be another."""
    plan = _synchronised(args)
    steps = [(seg.q1 - seg.q0)[moving] for seg, moving in zip(plan.segments, plan.moving)]
    deciding = min(steps, key=lambda way: np.abs(way).min() / np.abs(way).max())
    return bool(deciding[np.argmin(np.abs(deciding))] < 0 or deciding[np.argmax(np.abs(deciding))] < 0)


def _not_at_5mm(args, expected) -> bool:
    return abs(args[3] - 5.0) >= 1.0


def _passes_over(args, expected) -> bool:
    """At some point of the line no joint would turn a whole degree: the point is passed over."""
    plan = _synchronised(args)
    return len(plan.segments) < len(plan.poses) - 1


FIG10 = ([161.37, -113.63, 0.0], [161.37, 10.13, 0.0])
SYNC_RULES = (
    Rule("the shortest move sets t1", r"the shortest *moving* joint's step sets $t_1$"),
    Rule("backwards", "steps count by their size (a joint may turn backwards)"),
    Rule("less than 1°", "a joint that would turn less than the servo's smallest step of 1° holds its angle, and its "
                         "move is carried on: its next step is measured from where it holds"),
    Rule("passed over", "a point at which no joint would turn a whole degree is passed over"),
    Rule("the resolution", "its points `resolution` mm apart"),
)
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
        Case("a line at 1 mm, along which some points turn no joint a whole degree: passed over",
             fixed("sync_v_min", [([204.17, -7.86, 0.0], [128.4, 140.8, 0.0], 60.0, 1.0)], _sync_ref),
             rule="passed over"),
        Case("a coarser resolution: 10 mm", fixed("sync_v_min", [(*FIG10, 60.0, 10.0)], _sync_ref),
             rule="the resolution"),
        Case("lines the other way", drawn(_sync_draw(reverse=True, resolution=5.0), _sync_ref, count=4,
                                          needs=(_backwards_decides,)), hidden=True, rule="backwards"),
        Case("lines along which a joint holds", drawn(_sync_draw(resolution=5.0), _sync_ref, count=4,
                                                      needs=(_holds,)), hidden=True, rule="less than 1°"),
        Case("fine resolutions near 1 mm", drawn(_fine_draw, _sync_ref, count=3, needs=(_passes_over,)),
             hidden=True, rule="passed over"),
        Case("other resolutions", drawn(_sync_draw(), _sync_ref, count=4, needs=(_not_at_5mm,)), hidden=True,
             rule="the resolution"),
        Case("random lines at 5 mm", drawn(_sync_draw(resolution=5.0), _sync_ref, count=6), hidden=True, weight=2.0,
             rule="the shortest move sets t1"),
    ),
    timeout=10.0,
    forbidden=("linear", "ptp", "continuous_ptp", "split_moves", "plan_waypoints"),
    withheld=("profiles", "planner.moves"),
    parameters=Parameters("SYNC_LINE", {"start": FIG10[0], "goal": FIG10[1], "v_limit": 60.0},
                          lambda rng: dict(zip(("start", "goal", "v_limit"), _sync_draw(resolution=5.0)(rng)[:3])),
                          "your line: its start and goal poses (x, y in mm, rotZ in °) and the speed limit (°/s)"),
    rules=SYNC_RULES,
)


# ---- E10: choosing k and the sampling instant ---------------------------------------------------
SAMPLINGS = {0.0: "start", 0.5: "midpoint", 1.0: "end"}


def _slots_ref(q0, q1, t1, k, offset, move=None):
    move = _quiet(ml.ptp, [q0], [q1], t1=t1) if move is None else move
    return ml.schedule(move, int(k), sampling=SAMPLINGS[offset]).velocity[:, 0]


def _covering(q0, q1, t1, offset, tolerance, ks):
    """The numbers of slots among ``ks`` whose commands cover the move's distance within
    ``tolerance`` degrees, in order (found one by one)."""
    move = _quiet(ml.ptp, [q0], [q1], t1=t1)
    return (k for k in ks if abs(float(_slots_ref(q0, q1, t1, k, offset, move).sum()) * t1 / k - (q1 - q0)) <= tolerance)


def _choose_ref(q0, q1, t1, offset, tolerance):
    """The fewest slots (1 to 100) whose commands cover the move's distance within ``tolerance``
    degrees; 100 where none does."""
    return next(_covering(q0, q1, t1, offset, tolerance, range(1, 101)), 100)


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


def _offset_is(offset: float, at: int):
    """A need: the case samples at ``offset`` (its argument number ``at``)."""
    need = lambda args, expected: args[at] == offset
    need.__name__ = f"sampling at {SAMPLINGS[offset]}"
    return need


def _raised(args, expected) -> bool:
    """The floor raises at least one slot's command to v_min."""
    return bool(np.isclose(np.abs(expected), ml.PAPER.v_min, rtol=0, atol=1e-9).any())


def _sampling_matters(args, expected) -> bool:
    """Sampled at the slots' start or end, the move needs other slots than at their midpoints."""
    return args[3] != 0.5 and _choose_ref(*args[:3], 0.5, args[4]) != float(expected)


def _several_cover(args, expected) -> bool:
    """More than one k up to 100 covers the move: the fewest is not the only one."""
    return float(expected) < 100 and next(_covering(*args, range(int(expected) + 1, 101)), None) is not None


def _covered(args, expected) -> bool:
    """Some k up to 100 covers the move within the tolerance."""
    return float(expected) < 100


def _never_covered(args, expected) -> bool:
    return float(expected) == 100


_SAMPLED = tuple(_offset_is(o, 4) for o in SAMPLINGS)
SLOTS_RULES = (
    Rule("the cubic", r"the planner's cubic, leaving and arriving at $v_b = v_{min} - 2.59$ °/s in its direction"),
    Rule("the sampling instant", r"slot $i$ ($i = 0 \dots k-1$) commands the planned velocity at "
                                 r"$(i + \text{offset})\,t_1/k$: `offset` 0.5 is the slot's midpoint (morolab), 1 its "
                                 "end (the library), 0 its start"),
    Rule("the floor", r"a command slower than $v_{min}$ in the direction of travel is raised to $v_{min}$"),
    Rule("backwards", r"a move backwards has negative commands, and its floor is $-v_{min}$"),
)
SLOTS = Exercise(
    "slot-velocities", "The commanded velocity of each slot (k slots, a sampling instant, the floor)",
    "slot_velocities", 2.0,
    (
        Case("Fig. 5's move in 10 slots at their midpoints", fixed("slot_velocities", [(0.0, 10.0, 0.3, 10, 0.5)],
                                                                   _slots_ref), rule="the cubic"),
        Case("the published library's choice: each slot's end",
             fixed("slot_velocities", [(0.0, 10.0, 0.3, 10, 1.0)], _slots_ref), rule="the sampling instant"),
        Case("each slot's start", fixed("slot_velocities", [(0.0, 40.0, 1.0, 6, 0.0)], _slots_ref),
             rule="the sampling instant"),
        Case("Fig. 12's joint 2, 18° in 0.6524 s: the floor raises its first and last slots",
             fixed("slot_velocities", [(0.0, 18.0, 0.6524, 10, 0.5)], _slots_ref), rule="the floor"),
        Case("a move backwards: the floor is -v_min",
             fixed("slot_velocities", [(20.0, -30.0, 1.7, 8, 0.5)], _slots_ref), rule="backwards"),
        Case("start, midpoint and end sampling", drawn(_slot_draw(), _slots_ref, count=6, needs=_SAMPLED),
             hidden=True, rule="the sampling instant"),
        Case("slow moves where the floor raises slots", drawn(_slot_draw(floor=True), _slots_ref, count=6,
                                                               needs=(_raised,)), hidden=True, rule="the floor"),
        Case("moves backwards", drawn(_slot_draw(backwards=True), _slots_ref, count=6, needs=(_raised,)),
             hidden=True, rule="backwards"),
        Case("random moves", drawn(_slot_draw(), _slots_ref, count=10), hidden=True, weight=2.0, rule="the cubic"),
    ),
    forbidden=("schedule", "sample_slots"),
    withheld=("profiles", "symbolic", "planner.sampling"),
    rules=SLOTS_RULES,
)

_CHOSEN = close(0)
CHOOSE_RULES = (
    Rule("the fewest", r"the fewest slots, from 1 to 100, whose commands, each run for $t_1/k$, cover the move's "
                       r"distance $q_1 - q_0$ within `tolerance` degrees"),
    Rule("none: 100", "where no $k$ up to 100 does, return 100"),
    Rule("the sampling instant", "each slot commands what part 1 gives it, at the sampling instant `offset`"),
    Rule("backwards", "a move backwards covers a negative distance"),
)


def _choose_category(name, rule, count, needs, weight=1.0, **kwargs):
    return Case(name, drawn(_slot_draw(tolerance=True, **kwargs), _choose_ref, count=count, judge=_CHOSEN,
                            needs=needs), hidden=True, rule=rule, weight=weight)


CHOOSE_SLOTS = Exercise(
    "choose-slots", "The fewest slots whose commands cover the move", "choose_slots", 3.0,
    (
        Case("Fig. 12's joint 1 at the midpoints, within 0.5°",
             fixed("choose_slots", [(0.0, 53.0, 0.6524, 0.5, 0.5)], _choose_ref, judge=_CHOSEN), rule="the fewest"),
        Case("the same at the slots' ends needs more slots",
             fixed("choose_slots", [(0.0, 53.0, 0.6524, 1.0, 0.5)], _choose_ref, judge=_CHOSEN),
             rule="the sampling instant"),
        Case("the floor's extra distance never goes: no k up to 100 covers 18° within 0.05°, so 100",
             fixed("choose_slots", [(0.0, 18.0, 0.6524, 0.5, 0.05)], _choose_ref, judge=_CHOSEN), rule="none: 100"),
        Case("a move backwards", fixed("choose_slots", [(30.0, -30.0, 1.5, 0.5, 0.2)], _choose_ref, judge=_CHOSEN),
             rule="backwards"),
        _choose_category("moves near t1,max, where the floor raises slots", "none: 100", 5,
                         (_never_covered, _covered), floor=True),
        _choose_category("start, midpoint and end sampling", "the sampling instant", 5,
                         tuple(_offset_is(o, 3) for o in SAMPLINGS) + (_sampling_matters,)),
        _choose_category("moves backwards", "backwards", 5, (_covered,), backwards=True),
        _choose_category("random moves and tolerances", "the fewest", 8, (_several_cover,), weight=2.0),
    ),
    timeout=10.0,
    forbidden=("schedule", "sample_slots"),
    withheld=("profiles", "symbolic", "planner.sampling"),
    rules=CHOOSE_RULES,
)


# ---- E11: fitting eq 17, and where it fails near the dead band ----------------------------------
#: The PWM values a student measures at (two inside the dead band, where the motor stands), up to
#: where the fastest of the servos drawn stays below the simulated servo's top speed.
MEASURED_PWM = (0, 4, 8, 9, 10, 11, 12, 14, 16, 20, 25, 30, 40, 50, 60, 70)


def measurements(rng, *, both_ways: bool = False, dead_band=()) -> dict:
    """A servo's measured steady speeds: the simulator's true speed curve (a line that bends down
    to v_min near the dead band) of a motor drawn near the paper's, with a little noise; at
    :data:`MEASURED_PWM`, the reverse's too where ``both_ways``, and at the PWMs ``dead_band``
    adds."""
    servo = ml.ServoDynamics(v_min=float(rng.uniform(25, 28)), slope=float(rng.uniform(3.3, 3.7)),
                             intercept=float(rng.uniform(7, 11)), knee_pwm=float(rng.uniform(1.5, 3.0)),
                             gain=float(rng.uniform(0.95, 1.05)))
    pwm = np.array(MEASURED_PWM + tuple(-p for p in MEASURED_PWM[2::2]) * both_ways + tuple(dead_band), dtype=float)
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


def _data_draw(tolerance=None, both_ways=False, dead_band=False, tight=False):
    """Measurements (see :func:`measurements`), with ``dead_band`` a few more inside the dead
    band half the time, and a tolerance drawn from ``tolerance`` (low, high; evenly in its
    logarithm), or with ``tight`` that many times the fitted line's largest miss over the upper
    half of the PWMs (just kept, or just not, from near the top)."""

    def draw(rng):
        extra = ()
        if dead_band and rng.uniform() < 0.5:
            extra = tuple(int(p) for p in rng.choice([1, 2, 3, 5, 6, 7], 3, replace=False))
        data = measurements(rng, both_ways=both_ways, dead_band=extra)
        args = [data["pwm"], data["velocity"]]
        if tolerance is None:
            return args
        scale = _upper_miss(*args) if tight else 1.0
        return args + [round(float(scale * np.exp(rng.uniform(*np.log(tolerance)))), 3)]

    return draw


def _upper_miss(pwm, velocity) -> float:
    """How far the fitted line misses the forward measurements of the upper half of the PWMs, at most."""
    slope, intercept = _fit_ref(pwm, velocity)
    p, v = np.asarray(pwm, dtype=float), np.asarray(velocity, dtype=float)
    upper = p >= np.median(p[p >= 8])
    return float(np.abs(slope * p[upper] + intercept - v[upper]).max())


def _trusted(args, expected) -> bool:
    """From some PWM on the line holds within the tolerance (the answer is no 256)."""
    return float(expected) < 256


def _never_trusted(args, expected) -> bool:
    return float(expected) == 256


def _fits_early(args, expected) -> bool:
    """A measurement fits the line below the answer, yet one above it does not: the first that
    fits is not where the line holds from."""
    slope, intercept = _fit_ref(args[0], args[1])
    p, v = (np.asarray(x, dtype=float) for x in args[:2])
    keep = p >= 8
    fitting = p[keep][np.abs(slope * p[keep] + intercept - v[keep]) <= args[2]]
    return fitting.size > 0 and float(fitting.min()) < float(expected)


PAPER_PWM = [8, 8, 20, 40, 60]
PAPER_SPEEDS = [27.5, 27.7, 79.0, 149.0, 219.0]
#: Everyone's measurements where the assignment draws no variants: the paper's servo, as the
#: simulator models it (eq 17's line, bent down to Table 1's 27.59 °/s at PWM 8), without noise.
_NOMINAL = {"pwm": list(MEASURED_PWM),
            "velocity": ml.ServoDynamics().steady_speed(np.array(MEASURED_PWM, dtype=float)).round(2).tolist()}
_MEASURED = Parameters("MEASURED", _NOMINAL, lambda rng: measurements(rng),
                       "your servo's measurements: PWM and steady speed (°/s)")

FIT_RULES = (
    Rule("least squares", r"the least-squares line $v = slope \cdot PWM + intercept$"),
    Rule("the dead band", "Measurements inside the dead band (PWM below 8: the motor stands, the speed reads 0) are "
                          "left out."),
    Rule("forward only", "Measurements at negative PWM belong to the reverse line: left out too."),
)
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
        Case("more measurements inside the dead band", drawn(_data_draw(dead_band=True), _fit_ref, count=5),
             hidden=True, rule="the dead band"),
        Case("random servos", drawn(_data_draw(), _fit_ref, count=8), hidden=True, weight=2.0, rule="least squares"),
    ),
    forbidden=("fit", "Servo", "PwmLine", "paper", "PAPER"),
    withheld=("motor", "control"),
    parameters=_MEASURED,
    rules=FIT_RULES,
)

_TRUSTED_JUDGE = close(0)
TRUSTED_RULES = (
    Rule("every measurement from there up", "the smallest measured PWM from which *every* forward measurement (PWM "
                                            "of 8 and more) is within `tolerance` °/s of your fitted line"),
    Rule("none: 256", "256 (beyond the servo's range) where there is none"),
    Rule("forward only", "measurements at negative PWM are left out, as in part 1"),
)


def _trusted_category(name, rule, tolerance, needs, count=5, weight=1.0, **kwargs):
    return Case(name, drawn(_data_draw(tolerance=tolerance, **kwargs), _trusted_ref, count=count,
                            judge=_TRUSTED_JUDGE, needs=needs), hidden=True, rule=rule, weight=weight)


TRUSTED = Exercise(
    "trusted-from", "From which PWM on the fitted line can be trusted", "trusted_from", 3.0,
    (
        Case("your measurements (MEASURED), within 2 °/s",
             own("trusted_from", lambda p: [(p["pwm"], p["velocity"], 2.0)], _trusted_ref, judge=_TRUSTED_JUDGE),
             rule="every measurement from there up"),
        Case("the paper's servo as the simulator models it, within 2 °/s",
             fixed("trusted_from", [(_MEASURED.default["pwm"], _MEASURED.default["velocity"], 2.0)], _trusted_ref,
                   judge=_TRUSTED_JUDGE), rule="every measurement from there up"),
        Case("a tolerance no measurement keeps: 256",
             fixed("trusted_from", [(_MEASURED.default["pwm"], _MEASURED.default["velocity"], 0.001)], _trusted_ref,
                   judge=_TRUSTED_JUDGE), rule="none: 256"),
        Case("measurements in both directions: only the forward ones count",
             fixed("trusted_from", [([*_MEASURED.default["pwm"], -20, -40], [*_MEASURED.default["velocity"], -79.2,
                                                                            -149.4], 3.0)], _trusted_ref,
                   judge=_TRUSTED_JUDGE), rule="forward only"),
        _trusted_category("tight tolerances", "every measurement from there up", (1.0, 1.5), (_trusted, _fits_early),
                          tight=True),
        _trusted_category("tolerances kept from some PWM on and ones none keeps", "none: 256", (0.5, 2.0),
                          (_trusted, _never_trusted), tight=True),
        _trusted_category("measurements in both directions", "forward only", (2.0, 4.0), (_trusted,), both_ways=True),
        _trusted_category("random servos and tolerances", "every measurement from there up", (1.0, 5.0),
                          (_trusted, _fits_early), count=8, weight=2.0),
    ),
    forbidden=("fit", "Servo", "PwmLine", "paper", "PAPER"),
    withheld=("motor", "control"),
    parameters=_MEASURED,
    rules=TRUSTED_RULES,
)

DESIGN = (PEAK, T1_PEAK, READ, SYNC, SLOTS, CHOOSE_SLOTS, FIT, TRUSTED)
