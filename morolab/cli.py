"""The ``morolab`` command.

``morolab plan --joints --from 0,0,0 --to 53,18,30 --profile cubic --slots 10 --json``
plans a synchronised joint move and prints its segments and PWM schedule; ``--profile
trapezoid:cruise=1.8`` (any registered profile, its parameters after a colon) shapes it. Bad
input prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from .version import __version__
from .errors import MorolabError
from .motor import SERVO_PRESETS, servo_preset
from .planner import BOUNDARY_MARGIN, SAMPLINGS, continuous_ptp, linear, schedule
from .urls import open_backend
from .control import ClosedLoop, OnBoardLoop
from .robots import ROBOTS, robot as get_robot
from .stepping import linear_stepping
from .profiles import PROFILES, parameters, profile as get_profile

EXIT_USAGE = 2


class _OneLineError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr, then exit 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise _OneLineError(f"{self.prog}: {message} (see {self.prog} --help)")


def _numbers(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers, such as 0,0,0"
        ) from None
    return values


def _profile(text: str):
    """``NAME`` or ``NAME:KEY=VALUE,KEY=VALUE``: a registered profile with its parameters."""
    name, _, given = text.partition(":")
    values = {}
    for item in filter(None, given.split(",")):
        key, equals, value = item.partition("=")
        try:
            values[key.strip()] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r}: give the profile's parameters as KEY=NUMBER after a colon, such as trapezoid:cruise=1.8"
                + ("" if equals else f" ({item!r} has no '=')")
            ) from None
    try:
        return get_profile(name.strip(), **values)
    except MorolabError as err:
        raise argparse.ArgumentTypeError(str(err).rstrip(".")) from None


def _profiles_help() -> str:
    """The registered profiles and their parameters, for --help."""
    listed = []
    for name in PROFILES:
        given = ", ".join(f"{k}={v:g}" if isinstance(v, float) else k for k, v in parameters(name).items())
        listed.append(f"{name}" + (f" ({given})" if given else ""))
    return "; ".join(listed)


def _seconds(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a time in seconds") from None


#: The commands that plan a move: their one-line help and their description.
_MOVE_COMMANDS = {
    "plan": (
        "plan a synchronised move and print its segments and PWM schedule",
        "Plan a synchronised move (paper section 4.3) and print its polynomial segments and "
        "the PWM schedule. Angles in degrees, times in seconds.",
    ),
    "run": (
        "plan a move and play it on a backend (the simulated robot by default)",
        "Plan a move as 'morolab plan' does, play it on a backend and report how it went: "
        "final error, deviation from the line, stop-and-go events, jerk.",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="morolab", description="Trajectory planning for the morobot robots.")
    parser.add_argument("--version", action="version", version=f"morolab {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (summary, description) in _MOVE_COMMANDS.items():
        _add_plan_arguments(commands.add_parser(name, help=summary, description=description))
    _add_run_arguments(commands.choices["run"])
    grade = commands.add_parser(
        "grade",
        help="grade a class's exercise notebooks in a sandbox: CSV, feedback per student, class summary",
        description=(
            "Grade students' exercise notebooks. Each runs in a sandbox (its own unprivileged user, no network, "
            "only its own notebook, the package read-only, limits on CPU, memory, files and processes); the grader "
            "then calls its functions through a narrow channel and scores the answers in its own process, on visible "
            "cases and on hidden ones drawn afresh for this run. The assignment, not the notebook, decides what is "
            "graded. A broken notebook scores 0 with a reason; the batch always finishes."
        ),
    )
    grade.add_argument("notebooks", nargs="+", metavar="PATH",
                       help="submissions: .ipynb files, a flat folder, or nbgrader's submitted/<student>/<assignment>/ tree")
    grade.add_argument("--assignment", metavar="NAME|FILE",
                       help="grade every notebook as this assignment (E1..E11, or a .toml/.json file)")
    grade.add_argument("--roster", metavar="CSV", help="student ids for a flat folder: columns student,notebook")
    grade.add_argument("--csv", metavar="FILE", help="write one row per student as each finishes")
    grade.add_argument("--feedback", metavar="DIR", help="write DIR/<student>/<assignment>.md per submission and DIR/summary.{md,png}")
    grade.add_argument("-j", "--jobs", type=int, default=None, metavar="N", help="grade N notebooks at a time (default: the cores)")
    grade.add_argument("--seed", type=int, default=None, help="the hidden cases' seed, to repeat a run (default: a new one each run)")
    grade.add_argument("--cell-timeout", type=float, default=30.0, metavar="S", help="interrupt a cell after S seconds (default 30)")
    grade.add_argument("--timeout", type=float, default=300.0, metavar="S", help="stop a notebook after S seconds (default 300)")
    grade.add_argument("--manual", metavar="CSV|DB",
                       help="add the points given by hand: a CSV (student, one column per question graded by hand) "
                            "or nbgrader's gradebook.db")
    grade.add_argument("--quiet", action="store_true", help="no progress lines")
    grade.add_argument("--json", action="store_true", help="print the results as JSON instead of a table")
    exercises = commands.add_parser(
        "exercises", help="write exercises/ from solutions/ (solutions stripped, stubs in)",
        description="Write each solutions/X.ipynb's student copy to exercises/X.ipynb.",
    )
    exercises.add_argument("--solutions", default="solutions", metavar="DIR")
    exercises.add_argument("--exercises", default="exercises", metavar="DIR")
    exercises.add_argument("--check", action="store_true", help="write nothing; exit 1 if an exercise is missing or out of date")
    exercises.add_argument("--nbgrader", metavar="SOURCE_DIR",
                           help="instead, write nbgrader source notebooks to SOURCE_DIR/<assignment>/ (checks as autograded cells)")
    exercises.add_argument("--roster", metavar="CSV",
                           help="instead, write each student's own copy to EXERCISES/<student>/, with their own "
                                "numbers (grade with an assignment that says variants = true)")
    return parser


def _add_run_arguments(run: argparse.ArgumentParser) -> None:
    """What ``morolab run`` takes beyond ``morolab plan``'s arguments: where and how to play."""
    run.add_argument(
        "--backend", default="sim", metavar="URL",
        help="where to play it, as a backend URL: sim, the simulated robot (default; sim:?seed=3 and "
        "--seed pick its motors), serial for the Arduino relay (serial:/dev/ttyACM0 names the port; "
        "plain serial finds the Mega), or simavr for the relay firmware in simavr",
    )
    run.add_argument(
        "--linear-mode", choices=("synchronised", "stepping"), default="synchronised",
        help="linear moves: synchronised segments (paper Fig. 10) or min-velocity stepping (Fig. 13)",
    )
    run.add_argument(
        "--control", choices=("open", "closed", "onboard"), default=None,
        help="closed: track the plan on the angle readout (ml.ClosedLoop; lines become floor-aware "
        "lines), the default on the simulator; onboard: the relay firmware tracks it itself "
        "(ml.OnBoardLoop; on the simulator its Python mirror runs); open: play the PWM schedule as "
        "the paper does, the default on the relay and with --group-a, --no-final-stop or "
        "--linear-mode stepping. The first closed-loop move self-calibrates: each joint runs about "
        "30° out and back",
    )
    run.add_argument("--group-a", action="store_true", help="move with the servos' own move-to-angle commands instead (paper Fig. 2)")
    run.add_argument("--no-final-stop", action="store_true", help="leave out the closing PWM 0, as the published library did")
    run.add_argument("--seed", type=int, default=0, help="the simulated motors' random spread (default: 0)")
    run.add_argument("--plot", metavar="FILE.png", help="draw the joints, PWM and TCP path against the target to this file")


def _add_plan_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--joints", action="store_true", help="--from, --to and --via are joint angles (degrees)")
    parser.add_argument(
        "--robot", choices=tuple(ROBOTS), metavar="NAME",
        help=f"plan for this robot ({', '.join(ROBOTS)}); without --joints the points are poses",
    )
    parser.add_argument("--from", dest="start", type=_numbers, required=True, metavar="A,B,C", help="start angles or pose")
    parser.add_argument("--to", dest="goal", type=_numbers, required=True, metavar="A,B,C", help="goal angles or pose")
    parser.add_argument(
        "--via", action="append", type=_numbers, default=[], metavar="A,B,C",
        help="a via point passed without stopping (repeat for more, in order)",
    )
    parser.add_argument(
        "--move", choices=("ptp", "linear"), default="ptp",
        help="ptp: synchronised point to point (default); linear: a straight TCP line (needs --robot)",
    )
    parser.add_argument("--resolution", type=float, default=5.0, metavar="MM", help="linear moves: mm between points (default: 5)")
    parser.add_argument("--branch", metavar="NAME", help="the IK branch to use (default: the morobot library's choice)")
    parser.add_argument(
        "--profile", type=_profile, default="cubic", metavar="NAME[:KEY=VALUE,...]",
        help=f"how each joint moves, with the profile's parameters after a colon (default: cubic): {_profiles_help()}",
    )
    parser.add_argument("--slots", type=int, default=10, metavar="K", help="commands per segment, k (default: 10)")
    parser.add_argument(
        "--t1", type=_seconds, action="append", metavar="SECONDS",
        help="a shorter travel time than t1,max: one for the whole move, or one per segment (repeat)",
    )
    parser.add_argument("--servo", choices=tuple(SERVO_PRESETS), default="paper", help="motor calibration (default: paper)")
    parser.add_argument(
        "--margin", type=float, default=BOUNDARY_MARGIN, metavar="DEG_PER_S",
        help=f"start/stop this far below v_min (default: {BOUNDARY_MARGIN})",
    )
    parser.add_argument("--sampling", choices=SAMPLINGS, default="midpoint", help="which instant of a slot is commanded")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")


_VALUE_OPTIONS = {"--from", "--to", "--via", "--t1", "--margin"}


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """Let ``--from -10,5`` mean ``--from=-10,5`` (argparse would take -10,5 for an option)."""
    out: list[str] = []
    items = list(argv)
    i = 0
    while i < len(items):
        arg = items[i]
        nxt = items[i + 1] if i + 1 < len(items) else None
        if arg in _VALUE_OPTIONS and nxt is not None and len(nxt) > 1 and nxt[0] == "-" and (nxt[1].isdigit() or nxt[1] == "."):
            out.append(f"{arg}={nxt}")
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def _plan(args) -> tuple[dict, object, object]:
    if not args.joints and args.robot is None:
        raise _OneLineError(
            f"morolab {args.command}: say --joints (joint angles in degrees) or --robot NAME (poses) (see morolab {args.command} --help)"
        )
    if args.move == "linear" and (args.robot is None or args.joints):
        raise _OneLineError(f"morolab {args.command}: --move linear draws a line in task space: give --robot NAME and poses, without --joints")
    if args.move == "linear" and args.via:
        raise _OneLineError(f"morolab {args.command}: --move linear goes straight from --from to --to: drop --via")
    if args.slots < 1:
        raise MorolabError(f"--slots must be at least 1, got {args.slots}.")
    width = len(args.start)
    for name, row in [("--to", args.goal)] + [("--via", v) for v in args.via]:
        if len(row) != width:
            raise MorolabError(
                f"{name} has {len(row)} value{'s' if len(row) != 1 else ''} but --from has {width}: "
                "give every point the same number of coordinates (one per joint, or the robot's pose)."
            )
    points = np.array([args.start, *args.via, args.goal], dtype=float)
    t1 = None
    if args.t1:
        t1 = args.t1[0] if len(args.t1) == 1 else args.t1
    servo = servo_preset(args.servo)
    robot = None if args.robot is None else get_robot(args.robot)
    options = dict(profile=get_profile(args.profile), servo=servo, t1=t1, boundary_margin=args.margin)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if args.move == "linear":
            trajectory = linear(args.start, args.goal, robot=robot, resolution=args.resolution, branch=args.branch, **options)
        elif args.joints:
            if args.branch is not None:
                raise MorolabError("--branch chooses an IK solution, which joint angles do not need: drop it.")
            trajectory = continuous_ptp(points, **options)
            if robot is not None:  # limits checked at the waypoints and between them; TCP known
                trajectory = trajectory.on(robot)
        else:
            trajectory = continuous_ptp(points, robot=robot, branch=args.branch, **options)
        sched = schedule(trajectory, args.slots, sampling=args.sampling)
    out = trajectory.to_dict()
    out.update(
        {
            "servo": servo.name,
            "v_min": servo.v_min,
            "t1_max": trajectory.t1_max.tolist(),
            "waypoints": points.tolist(),
            "schedule": sched.to_dict(),
            "warnings": [str(w.message) for w in caught],
        }
    )
    return out, trajectory, sched


def _run(args) -> dict:
    out, trajectory, sched = _plan(args)
    robot = trajectory.robot
    if robot is None:
        if not args.robot:
            raise _OneLineError("morolab run: give --robot NAME: the simulator needs the robot to follow the TCP")
    control = _control(args)
    out["control"] = control
    with open_backend(args.backend, robot=robot or args.robot, seed=args.seed) as backend:
        recording = _play(args, backend, trajectory, sched, control)
        out["backend"] = repr(backend)
    out["mode"] = recording.mode
    out["metrics"] = recording.metrics()
    if args.plot:
        fig = recording.plot(target=None if args.move == "linear" else trajectory)
        try:
            fig.savefig(args.plot, dpi=100)
        except (OSError, ValueError) as err:
            raise MorolabError(f"cannot write the plot to {args.plot!r}: {err}") from None
        out["plot"] = args.plot
    return out


def _control(args) -> str:
    """Closed loop, unless the move is one of the paper's open-loop ones or goes to a relay (where
    the closed loop has not been measured on hardware yet, and its calibration moves the joints)."""
    paper_modes = [flag for flag, on in (("--group-a", args.group_a), ("--no-final-stop", args.no_final_stop),
                                         ("--linear-mode stepping", args.move == "linear" and args.linear_mode == "stepping")) if on]
    relay = args.backend.partition(":")[0] in ("serial", "simavr")
    control = args.control or ("open" if paper_modes or relay else "closed")
    if control != "open" and paper_modes:
        raise _OneLineError(f"morolab run: {paper_modes[0]} is one of the paper's open-loop moves, which --control {control} replaces: give one or the other")
    return control


def _play(args, backend, trajectory, sched, control: str):
    """Play the move the arguments ask for: closed loop, group A, stepping, or the schedule."""
    if control in ("closed", "onboard"):
        servo = servo_preset(args.servo)
        controller = ClosedLoop(servo=servo) if control == "closed" else OnBoardLoop(servo=servo)
        if args.move == "linear":
            return controller.linear(backend, args.start, args.goal)
        return controller.run(backend, trajectory)
    if args.group_a:
        if args.via or args.move == "linear":
            raise _OneLineError("morolab run: --group-a moves straight to the goal: drop --via and --move linear")
        return backend.run_group_a(sched.start, sched.goal)
    if args.move == "linear" and args.linear_mode == "stepping":
        return linear_stepping(backend, args.start, args.goal, resolution=args.resolution, servo=servo_preset(args.servo))
    recording = backend.run(sched, final_stop=not args.no_final_stop)
    if trajectory.path is not None:
        recording = replace(recording, line=np.array([args.start, args.goal], dtype=float))
    return recording


def _grade(args) -> int:
    import numpy as np

    from .grading import classroom, hand_ins, load_assignment, protections, reports

    if args.jobs is not None and args.jobs < 1:
        raise MorolabError(f"--jobs must be 1 or more, got {args.jobs}.")
    for raw in args.notebooks:
        if not Path(raw).exists():
            raise MorolabError(f"no notebook at {raw}.")
    assignment = load_assignment(args.assignment) if args.assignment else None
    subs, missing = hand_ins.find_submissions(args.notebooks, roster=args.roster)
    if not subs:
        raise MorolabError(f"no notebooks (.ipynb) found in {', '.join(args.notebooks)}.")
    manual = _manual_scores(args.manual, subs, assignment, args) if args.manual else None
    if args.feedback:  # find out now, not after grading the class
        try:
            Path(args.feedback).mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise MorolabError(f"cannot make the feedback folder {args.feedback}: {err}") from None
    seed = args.seed if args.seed is not None else int(np.random.SeedSequence().entropy % 2**32)
    off = protections()
    for note in off:
        print(f"morolab grade: protection off: {note}", file=sys.stderr)
    print(f"morolab grade: {len(subs)} notebook{'s' * (len(subs) != 1)}, hidden cases seed {seed}", file=sys.stderr)
    results = classroom.grade_class(
        subs, jobs=args.jobs, csv_path=args.csv, progress=None if args.quiet else sys.stderr, missing=missing,
        assignment=assignment, seed=seed, cell_timeout=args.cell_timeout, timeout=args.timeout, manual=manual,
    )
    same = reports.identical_answers(results)
    if args.feedback:
        try:
            reports.write_feedback(results, args.feedback)
            reports.write_summary(results, args.feedback, seed=seed, protections_off=off)
        except OSError as err:
            raise MorolabError(f"cannot write the feedback to {args.feedback}: {err} (the grades are in the CSV)") from None
        print(f"morolab grade: feedback in {args.feedback}/<student>/, class summary in {args.feedback}/summary.md", file=sys.stderr)
    if args.json:
        print(json.dumps({"seed": seed, "protections_off": off, "identical": same, "missing": missing, "results": results}, indent=2))
        return 0
    _print_grades(results, missing, same)
    return 0


def _print_grades(results, missing, same) -> None:
    """The class's grades as a table: per notebook its score, each exercise, problems and flags."""
    from .grading import hand_ins

    for r in results:
        try:
            lines = _grade_lines(r)
        except Exception as err:  # one row's trouble never ends the table
            lines = [f"{r.get('student', '?')}: this row could not be shown ({type(err).__name__}: {err})"]
        for line in lines:
            print(hand_ins.printable(line))
    for sid in missing:
        print(hand_ins.printable(f"{sid}: no notebook handed in"))
    for line in same:
        print(hand_ins.printable(f"? {line}"))


def _manual_scores(path: str, subs, assignment, args):
    """The hand-given points in ``path``, checked against the hand-ins before anything is graded:
    by (student, assignment) the points each hand-in gets (a row may name the assignment a
    hand-in is graded as, or its nbgrader folder). The hand-ins are read as the grading reads
    them: ``--jobs`` at a time, each within ``--timeout``."""
    from .grading import classroom, manual

    scores = manual.read_manual(path)
    graded = {}
    jobs = max(1, int(args.jobs or os.cpu_count() or 1))
    for sub, a in zip(subs, classroom.assignments_of(subs, assignment, timeout=args.timeout, jobs=jobs)):
        graded[(sub.student, a.name if a else None)] = a
        if sub.hint:
            graded.setdefault((sub.student, sub.hint), a)
    left_out: list = []
    placed = manual.check_manual(path, scores, graded, strict=not str(path).endswith(".db"), left_out=left_out)
    for line in left_out:
        print(f"morolab grade: the gradebook holds {line}: left out", file=sys.stderr)
    return placed


def _grade_lines(r: dict) -> list[str]:
    """One result in the table ``morolab grade`` prints (each line made printable by the caller)."""
    from .grading import reports

    score, possible = reports.totals(r)
    by_hand = "" if not r.get("manual") else (f" (+{r['manual']:g} by hand)" if r.get("manual_earned") is None
                                              else f" ({r['manual_earned']:g} of it by hand)")
    lines = [f"{r['student']} ({r.get('assignment') or '?'}): {score:g} / {possible:g}{by_hand}"]
    for e in r["exercises"]:
        if e.get("kind") == "manual":
            lines.append(f"  {e['title']}: " + (f"{e['earned']:g} / {e['points']:g} given by hand" if e.get("graded")
                                                 else f"manual ({e['points']:g} points, not graded yet)"))
            continue
        partly = sum(1 for c in e["cases"] if not c["passed"] and (c.get("score") or 0) > 0)
        failed = sum(1 for c in e["cases"] if not c["passed"]) - partly
        n = len(e["cases"])
        counted = (f" ({failed} of {n} cases failed" + (f", {partly} partly passed)" if partly else ")") if failed
                   else f" ({partly} of {n} cases partly passed)" if partly else "")
        detail = f" ({e['note']})" if e.get("note") else counted
        lines.append(f"  {e['title']}: {e['earned']:g} / {e['points']:g}{detail}")
    lines += [f"  ! {problem}" for problem in reports.instructor_problems(r)]
    lines += [f"  ? {flag}" for flag in r["flags"]]
    return lines


def _exercises(args) -> int:
    from .grading import generate

    if args.roster:
        from .grading.hand_ins import read_students
        from .grading.variants import student_copies

        students = read_students(args.roster)
        written = student_copies(args.solutions, args.exercises, students)
        print(f"wrote {len(written)} notebooks: {args.exercises}/<student>/ for {len(students)} students")
        return 0
    if args.nbgrader:
        from .grading.nbgrader import write_sources

        for path in write_sources(args.solutions, args.nbgrader):
            print(f"wrote {path}")
        return 0

    stale = generate(args.solutions, args.exercises, check=args.check)
    orphans = [p for p in stale if not (Path(args.solutions) / p.name).exists()]
    for path in orphans:
        print(f"no solution for {path}: remove it, or restore solutions/{path.name}")
    if args.check:
        for path in stale:
            if path not in orphans:
                print(f"out of date: {path} (run: morolab exercises)")
        return 1 if stale else 0
    for path in stale:
        if path not in orphans:
            print(f"wrote {path}")
    if not stale:
        print(f"{args.exercises}/ is up to date")
    return 1 if orphans else 0


def _metrics_table(out: dict) -> str:
    lines = [f"played on {out['backend']}, {out['mode']}:"]
    for key, value in out["metrics"].items():
        if isinstance(value, list):
            value = ", ".join(f"{v:.3g}" for v in value)
        elif isinstance(value, float):
            value = f"{value:.4g}"
        lines.append(f"  {key:28} {value}")
    if out.get("plot"):
        lines.append(f"  plot written to {out['plot']}")
    return "\n".join(lines)


def _fmt_row(values, width=9, digits=4) -> str:
    return "".join(f"{v:>{width}.{digits}g}" if isinstance(v, float) else f"{v:>{width}}" for v in values)


def _table(plan: dict) -> str:
    lines = []
    joints = plan["joints"]
    kind = "continuous PTP" if len(plan["segments"]) > 1 else "PTP"
    if plan.get("points") is not None:
        kind = f"linear move ({len(plan['points'])} points)"
    if plan.get("robot"):
        kind += f" on the {plan['robot']}"
    lines.append(
        f"{plan['profile']} {kind}, {joints} joint{'s' if joints != 1 else ''}, servo '{plan['servo']}' "
        f"(v_min {plan['v_min']:.4g} °/s), travel time {plan['duration']:.4g} s"
        + (f" (t1,max {plan['t1_max'][0]:.4g} s)" if len(plan["t1_max"]) == 1 else " (each segment's t1,max below)")
    )
    for i, seg in enumerate(plan["segments"]):
        lines.append("")
        lines.append(f"segment {i + 1}: starts at {seg['start']:.4g} s, t1 = {seg['duration']:.4g} s (t1,max {seg['t1_max']:.4g} s)")
        lines += _segment_rows(seg, joints)
    sched = plan["schedule"]
    lines.append("")
    lines.append(f"schedule: {len(sched['t'])} slots, velocity sampled at slot {sched['sampling']}s; * = raised to v_min")
    head = ["t [s]"] + [f"v{j + 1} [°/s]" for j in range(joints)] + [f"pwm{j + 1}" for j in range(joints)]
    lines.append(_fmt_row(head, 10))
    for t, vel, pwm, raised in zip(sched["t"], sched["velocity"], sched["pwm"], sched["raised"]):
        cells = [f"{t:.4f}"] + [f"{v:.2f}{'*' if r else ''}" for v, r in zip(vel, raised)] + [str(p) for p in pwm]
        lines.append(_fmt_row(cells, 10))
    lines.append(_fmt_row([f"{sched['duration']:.4f}"] + ["0.00"] * joints + ["0"] * joints, 10) + "   (stop)")
    return "\n".join(lines)


def _segment_rows(seg: dict, joints: int) -> list[str]:
    """A segment's joints with their boundary values and polynomial coefficients: one row per
    joint, or, for a piecewise profile, a row per piece under each joint (from s, to s)."""
    pieces = seg["pieces"]
    order = len(pieces[0][0])
    many = len(pieces[0]) > 1
    head = ["joint", "q0 [°]", "q1 [°]", "v0 [°/s]", "v1 [°/s]"] + (["from [s]", "to [s]"] if many else [])
    lines = [_fmt_row(head + [f"c{k}" for k in range(order)], 10)]
    for j in range(joints):
        row = [f"{j + 1}" + ("" if seg["moving"][j] else " (rest)")]
        row += [float(seg[key][j]) for key in ("q0", "q1", "v0", "v1")]
        if not many:
            lines.append(_fmt_row(row + [float(c) for c in pieces[j][0]], 10))
            continue
        lines.append(_fmt_row(row, 10))
        breaks = seg["breaks"][j]
        for k, c in enumerate(pieces[j]):
            lines.append(_fmt_row([""] * 5 + [float(breaks[k]), float(breaks[k + 1])] + [float(x) for x in c], 10))
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(_join_negative_values(argv))
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        if args.command == "grade":
            return _grade(args)
        if args.command == "exercises":
            return _exercises(args)
        result = _plan(args)[0] if args.command == "plan" else _run(args)
    except _OneLineError as err:
        print(err, file=sys.stderr)
        return EXIT_USAGE
    except MorolabError as err:
        print(f"morolab: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for message in result["warnings"]:
            print(f"morolab: warning: {message}", file=sys.stderr)
        print(_table(result))
        if args.command == "run":
            print()
            print(_metrics_table(result))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
