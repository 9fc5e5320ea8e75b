"""The exercise played on the grader's simulated robot (set E5): the paper's min-velocity stepping
line written against the Backend interface, judged on three criteria (final error, line
deviation, stops) against the package's own stepping line on the same motors, over the student's
line and two hidden ones: the line followed as stepping follows it (every target in turn, the TCP
near the line throughout), the stop and go of stepping, and the goal reached on the way."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..errors import MorolabError
from ..motor import PAPER
from ..planner import line_points
from ..readout import ReadoutModel
from ..robots import RRRScara
from ..sim import SimBackend
from ..stepping import linear_stepping
from .kit import BACKEND, Case, Exercise, Parameters, Rule, answer, on_grader
from .sandbox import Violation

ml = SimpleNamespace(MorolabError=MorolabError, PAPER=PAPER, line_points=line_points, RRRScara=RRRScara,
                     SimBackend=SimBackend, linear_stepping=linear_stepping)

__all__ = ["STEPPING", "SimHost", "stepping_task", "covered", "SETTLE_S", "STEPPING_CRITERIA"]

#: How long the grader lets the robot run on with its last commands before judging a stepping line.
SETTLE_S = 0.5
#: What a stepping line is judged on, each against the reference, with its default weight.
STEPPING_CRITERIA = (("final error", 2.0), ("line deviation", 1.0), ("stops", 1.0))


class SimHost:
    """The simulated robot the grader holds for a stepping exercise. The grader sets the start
    (``start``: the line's first joint targets); the student's code can only send PWM, wait and
    read the time and the angles, and every request counts against budgets nothing it does
    lifts: ``sim_limit_s`` of simulated time and ``max_requests`` requests per case. A request a
    real servo would refuse is refused (the student's call raises); a spent request budget stops
    the sandbox (:class:`~morolab.grading.sandbox.Violation`). The judgement
    (:meth:`judged`) covers everything the robot did, the largest PWM sent among it (in
    multiples of ``floor_pwm``, the PWM that runs each joint at v_min)."""

    def __init__(self, seed: int, start, *, robot: str = "rrr-scara", sim_limit_s: float = 60.0,
                 max_requests: int = 50_000, floor_pwm=None):
        self.backend = ml.SimBackend(robot, seed=seed, readout_model=GRADING_READOUT)
        self.backend.reset(np.asarray(start, dtype=float))
        self.joints = self.backend.joints
        self.sim_limit_s, self.max_requests, self.requests = sim_limit_s, max_requests, 0
        self.floor = None if floor_pwm is None else np.maximum(np.abs(np.asarray(floor_pwm, dtype=float)), 1.0)
        self.fastest = 0.0  # the largest PWM sent, in multiples of the joint's floor PWM

    def _arg(self, args: list, shape: tuple, what: str) -> np.ndarray:
        if len(args) != 1:
            raise ValueError(f"{what} takes one argument, got {len(args)}")
        try:
            return answer(args[0], shape, what)
        except AssertionError as err:
            raise ValueError(str(err)) from None

    def __call__(self, method: str, args: list):
        self.requests += 1
        if self.requests > self.max_requests:
            raise Violation(f"it made more than {self.max_requests} backend requests in one case")
        b = self.backend
        if method in ("now", "angles"):
            if args:
                raise ValueError(f"{method}() takes no arguments")
            return float(b.now()) if method == "now" else [float(x) for x in b.angles()]
        if method == "send":
            pwm = self._arg(args, (self.joints,), "send(pwm)")
            if (np.abs(pwm) > 255).any() or (pwm != np.round(pwm)).any():
                raise ValueError(f"send(pwm) takes whole numbers from -255 to 255, got {np.round(pwm, 3).tolist()}")
            b.send(pwm.astype(int))
            if self.floor is not None:
                self.fastest = max(self.fastest, float((np.abs(pwm) / self.floor).max()))
            return None
        if method == "wait":
            seconds = float(self._arg(args, (), "wait(seconds)"))
            if not b.dt <= seconds <= 1.0:
                raise ValueError(f"wait(seconds) takes {b.dt:g} to 1 s, got {seconds:g}")
            if b.now() + seconds > self.sim_limit_s + 1e-9:
                raise ValueError(f"the simulated robot has run for {self.sim_limit_s:g} s: stop it sooner")
            b.wait(seconds)
            return None
        if method == "reset":
            raise ValueError("the grader sets the start (targets[0]): the robot cannot be reset")
        raise ValueError(f"the backend has no method {str(method)[:40]!r} (send, wait, now, angles)")

    def judged(self, targets, line) -> dict:
        """The metrics of everything the robot did since the grader set it at the start, taken
        after it ran on for :data:`SETTLE_S` with the last commands it got, with ``covered``:
        how much of the line the TCP got along (see :func:`covered`)."""
        self.backend.wait(SETTLE_S)
        return {**_stepping_metrics(self.backend, targets, line), "fastest_pwm_floors": self.fastest}


def stepping_task(start, goal, resolution: float = 5.0):
    """The joint targets and floor PWM for a stepping line from pose ``start`` to ``goal`` on the
    RRR SCARA, from morolab's public planner (what the exercise gives the student)."""
    robot = ml.RRRScara()
    p0, p1 = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    path = ml.line_points(p0[:2], p1[:2], resolution=resolution)
    poses = p0 + path.s[:, None] * (p1 - p0)
    poses[:, :2] = path.points
    targets = robot.ik_path(poses)
    floor = [int(ml.PAPER.to_pwm(ml.PAPER.v_min))] * robot.joints
    return targets.round(6).tolist(), floor, (p0, p1)


def covered(tcp: np.ndarray, line) -> float:
    """How far along the line from ``line[0]`` to ``line[1]`` (poses; x, y in mm) the TCP got at
    its furthest, as a share of the line's length (0: it never left the start; 1: it got to the
    goal's end of the line)."""
    a, b = (np.asarray(p, dtype=float)[:2] for p in line)
    length = float(np.linalg.norm(b - a))
    if tcp is None or not len(tcp) or length == 0:
        return 0.0
    return float(np.clip(((np.asarray(tcp)[:, :2] - a) @ (b - a)).max() / length**2, 0.0, 1.0))


def _stepping_metrics(backend, targets, line) -> dict:
    """The recording's metrics (:func:`~morolab.recording.metrics`), ``covered`` (see
    :func:`covered`), and the stepping line's shape: ``rms_line_deviation_mm``, the TCP's distance
    from the line over the whole run, and ``worst_visit_deg``, how near (largest joint error) the
    joints came to each target between the first and the last, visited in order."""
    rec = backend.recording(goal=np.asarray(targets[-1]), line=np.array(line), mode="stepping")
    out = {**rec.metrics(), "covered": covered(rec.tcp, line)}
    mm = np.array([u == "mm" for u in rec.robot.pose_units])
    a, b = (np.asarray(x, dtype=float)[mm] for x in line)
    p, d = rec.tcp[:, mm], b - a
    s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
    out["rms_line_deviation_mm"] = float(np.sqrt(np.mean(np.sum((p - (a + s[:, None] * d)) ** 2, axis=1))))
    worst, since = 0.0, 0
    for target in np.asarray(targets, dtype=float)[1:-1]:
        error = np.abs(rec.q[since:] - target).max(axis=1)
        nearest = int(np.argmin(error))
        worst, since = max(worst, float(error[nearest])), since + nearest
    out["worst_visit_deg"] = worst
    return out


#: The lead the grader gives (the paper: 1 to 2°).
LEAD = 1.5
#: The grader's simulated robots read their angles ideally (the true angle now, rounded): a mark must
#: not hang on a noise draw, and the exercises' criteria were set on that readout.
GRADING_READOUT = ReadoutModel.ideal()


def _stepping_reference(start, goal, seed: int, targets, line) -> dict:
    """The package's stepping line on a fresh simulator with the same motors, judged the same way."""
    backend = ml.SimBackend("rrr-scara", seed=seed, readout_model=GRADING_READOUT)
    ml.linear_stepping(backend, start, goal, resolution=5.0, lead=LEAD)
    backend.wait(SETTLE_S)
    return _stepping_metrics(backend, targets, line)


#: The least share of the line a run must cover for its deviation and stops to be judged.
COVERED = 0.9


def _graded(value: float, full: float, none: float, said: str, unit: str = ""):
    """A criterion's score: 1 up to ``full``, nothing from ``none`` on, in proportion between;
    "" where it is met in full, else (score, why)."""
    if value <= full:
        return ""
    score = 0.0 if not value < none else (none - value) / (none - full)
    return round(score, 3), f"{said}; full marks up to {full:.3g}{unit}, none from {none:.3g}{unit}"


def _score(judged) -> float:
    return 1.0 if judged == "" else judged[0]


def _followed(got: dict, ref: dict):
    """How well the run followed the line as stepping does, the lowest of four measures, each full
    within what an honest stepping line varies by around the package's on the same motors
    (measured over many random lines: its own poll interval, lead and stopping rule): every target
    passed in turn within the lead and 1°; the TCP's worst distance from the line within a quarter
    more than the reference's and 2.5 mm, and over the run (rms) within half more and 1 mm; and
    every joint run at v_min (its floor PWM) or stopped, nothing from twice that on."""
    visit, dev, rms, fastest = (got.get(k, np.inf) for k in ("worst_visit_deg", "max_line_deviation_mm",
                                                              "rms_line_deviation_mm", "fastest_pwm_floors"))
    ref_dev, ref_rms = ref["max_line_deviation_mm"], ref["rms_line_deviation_mm"]
    measures = (
        _graded(visit, LEAD + 1.0, LEAD + 3.5, f"the joints pass {visit:.1f}° from one of the targets (step "
                f"through each in turn)", "°"),
        _graded(dev, 1.25 * ref_dev + 2.5, 2.5 * ref_dev + 8.0, f"the TCP strays {dev:.1f} mm from the line, the "
                f"reference {ref_dev:.1f} mm", " mm"),
        _graded(rms, 1.5 * ref_rms + 1.0, 3.0 * ref_rms + 4.0, f"over the run the TCP is {rms:.1f} mm from the "
                f"line (rms), the reference {ref_rms:.1f} mm", " mm"),
        _graded(fastest, 1.0 + 1e-9, 2.0, f"a joint ran at {fastest:.2g} times its floor PWM: stepping runs every "
                "joint at v_min (its floor PWM) or stops it", "× its floor PWM"),
    )
    return min(measures, key=_score)


def _stepped(stops: float, ref_stops: float):
    """The stop and go of stepping: at least half the reference's (less one), at most twice (and 3)."""
    if stops > 2 * ref_stops + 3:
        return _graded(stops, 2 * ref_stops + 3, 4 * ref_stops + 6, f"{stops} stop-and-go events, the reference "
                                                                    f"{ref_stops}")
    least = ref_stops / 2 - 1
    if stops >= least:
        return ""
    return round(stops / least, 3), (f"{stops} stop-and-go events, the reference {ref_stops}: stepping stops each "
                                     f"joint at each target; full marks from {least:.3g}")


def _judge_stepping(got: dict, ref: dict) -> dict:
    """Each criterion's score against the reference's own figures: full marks within what an
    honest stepping line varies by, nothing beyond a wider margin, in proportion between. The
    line is judged only on a run that covered it; the final error and the stops are worth at most
    what following the line earned (reaching the goal off the line, or stopping as stepping does
    on a line not followed, is not the exercise)."""
    final, ref_final = got.get("max_final_joint_error_deg", np.inf), ref["max_final_joint_error_deg"]
    judged = {"final error": _graded(final, ref_final + 1.0, ref_final + 5.0, f"the joints end {final:.2f}° from "
                                     f"the goal, the reference {ref_final:.2f}°", "°")}
    if got.get("covered", 0.0) < COVERED:
        short = (0.0, f"the TCP got only {got.get('covered', 0.0):.0%} of the way along the line, so how it strays "
                      "and stops is not judged")
        return {**judged, "line deviation": short, "stops": short}
    judged["line deviation"] = _followed(got, ref)
    judged["stops"] = _stepped(got.get("stops", np.inf), ref["stops"])
    followed = _score(judged["line deviation"])
    for name in ("final error", "stops"):
        if _score(judged[name]) > followed:
            judged[name] = (followed, f"worth at most what following the line earned ({followed:.0%})")
    return judged


def _worst(judgements: list[dict]) -> dict:
    """Per criterion the lowest score over several lines: each line has to be right."""
    return {name: min((j[name] for j in judgements), key=_score) for name in judgements[0]}


def _stepping_case(draw, count: int = 1):
    def run(call, rng, params):
        judgements = []
        for _ in range(count):
            start, goal, seed = on_grader(draw, rng, params)
            targets, floor, line = on_grader(stepping_task, start, goal)
            host = on_grader(lambda: SimHost(seed, targets[0], floor_pwm=floor))
            call(BACKEND, targets, floor, LEAD, backend=host)
            ref = on_grader(_stepping_reference, start, goal, seed, targets, line)
            judgements.append(_judge_stepping(host.judged(targets, line), ref))
        return _worst(judgements)

    return run


def _random_line(rng):
    """A line the RRR SCARA can follow: both ends from FK of joint angles inside the limits, and
    every point on it reachable (drawn again until it is)."""
    robot = ml.RRRScara()
    for _ in range(50):
        a = robot.fk([rng.uniform(-60, 60), rng.uniform(10, 90), 0.0])
        b = robot.fk([rng.uniform(-60, 60), rng.uniform(10, 90), 0.0])
        start = [round(float(a[0]), 2), round(float(a[1]), 2), 0.0]
        goal = [round(float(b[0]), 2), round(float(b[1]), 2), 0.0]
        if np.hypot(goal[0] - start[0], goal[1] - start[1]) < 40:
            continue
        try:
            stepping_task(start, goal)
        except ml.MorolabError:
            continue
        return start, goal, int(rng.integers(1, 10_000))
    return [161.37, -113.63, 0.0], [161.37, 10.0, 0.0], int(rng.integers(1, 10_000))


def _line_of(params) -> dict:
    """A student's own line: a reachable line of the RRR SCARA and a motor seed."""
    start, goal, seed = params
    return {"start": start, "goal": goal, "seed": seed}


STEPPING_RULES = (
    Rule("the stepping line", r"drives every joint at $v_{min}$ and stops each one when its readout reaches the next "
                              "point's target"),
)
STEPPING = Exercise(
    "stepping", "The min-velocity stepping line on a Backend (paper Fig. 13)", "stepping_line", 4.0,
    (
        Case("your line (LINE) on the simulated robot",
             _stepping_case(lambda rng, params: (params["start"], params["goal"], params["seed"])),
             rule="the stepping line"),
        Case("random lines on robots with other servo spreads",
             _stepping_case(lambda rng, params: _random_line(rng), count=2), hidden=True, weight=2.0,
             rule="the stepping line"),
    ),
    timeout=30.0,
    forbidden=("linear_stepping", "run", "linear", "ptp", "run_group_a"),
    withheld=("stepping", "control", "planner.moves", "planner.sampling", "planner.line"),
    criteria=STEPPING_CRITERIA,
    parameters=Parameters("LINE", {"start": [161.37, -113.63, 0.0], "goal": [161.37, 10.0, 0.0], "seed": 0},
                          lambda rng: _line_of(_random_line(rng)),
                          "your line: its start and goal poses (x, y in mm, rotZ in °) and the motors' seed"),
    rules=STEPPING_RULES,
)
