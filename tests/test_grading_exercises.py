"""Exercises that teach and grade fairly, through the real ``morolab grade`` command: a student's
feedback names the hidden categories an answer failed and never a hidden input; E5's first
attempt earns part of its criteria; ``--manual`` brings hand-given points into the CSV (and bad
manual files are refused before anything is graded); each student is graded with their own
numbers, which ``morolab exercises --roster`` writes into their copy, and a copy of a classmate's
numbers fails."""

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

import morolab as ml
from exercise_answers import FIRST_STEPPING_ATTEMPT
from morolab.grading import ASSIGNMENTS, EXERCISES
from morolab.grading.cases import _local_call, case_generators, run_case
from morolab.grading.grader import _student_rng
from morolab.grading.variants import parameter_source, student_params

ROOT = Path(__file__).resolve().parents[1]

needs_sandbox = pytest.mark.skipif(
    ml.grading.protections() != [],
    reason="needs every sandbox layer (bubblewrap, root): " + "; ".join(ml.grading.protections()),
)


def _morolab(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "morolab", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _with(base, **functions):
    """The notebook ``base`` with the cells defining ``functions`` (name -> source) replaced."""
    nb = nbformat.read(base, as_version=4)
    for cell in nb.cells:
        for name, source in functions.items():
            if cell.cell_type == "code" and cell.source.lstrip().startswith(f"def {name}("):
                cell.source = source
    return nb


def _rows(path: Path) -> dict:
    return {r["student"]: r for r in csv.DictReader(path.open(encoding="utf-8"))}


# ---- feedback by category, never an input ------------------------------------------------------
T1_ABS_ONLY = ("def t1_max(start, goal, v_min):\n"
               "    return float(np.abs(np.subtract(goal, start)).min() / v_min)")


def _hidden_inputs(function_source: str, name: str, key: str, assignment: str, seed: int, student: str):
    """The hidden inputs a grading with ``seed`` gives ``student``'s exercise ``key`` of
    ``assignment``, found by replaying the grader's draws with the same answer in this process,
    and each hidden category's outcome: whether it passed, and its message (to check the replay
    against the grade)."""
    namespace = {"np": np}
    exec(function_source, namespace)
    ex = EXERCISES[key]
    seen, passed = [], {}

    def spy(*args, backend=None):
        seen.append(args)
        return _local_call(namespace[name], ex)(*args)

    rng = _student_rng(seed, student)
    for item in ASSIGNMENTS[assignment].items:  # each exercise graded by its cases draws its own generator, in order
        if item.exercise.kind == "manual":
            continue
        exercise_rng = np.random.default_rng(rng.integers(2**32))
        if item.key == key:
            for case, case_rng in zip(ex.cases, case_generators(ex, exercise_rng)):
                if case.hidden:
                    outcome = run_case(case, spy, case_rng, case.weight)
                    passed[case.name] = (outcome.passed, outcome.message)
    return seen, passed


def _numbers(args) -> list[float]:
    flat = []
    for a in args:
        flat += _numbers(a) if isinstance(a, (list, tuple)) else [a] if isinstance(a, float) else []
    return flat


@needs_sandbox
def test_the_feedback_names_each_failed_category_and_no_hidden_input(tmp_path):
    subs, feedback = tmp_path / "hand-ins", tmp_path / "feedback"
    subs.mkdir()
    nbformat.write(_with(ROOT / "solutions" / "E1_profiles_and_time.ipynb", t1_max=T1_ABS_ONLY), subs / "ada.ipynb")
    proc = _morolab("grade", subs, "--assignment", "E1", "--feedback", feedback, "--csv", tmp_path / "g.csv",
                    "--seed", "23", "--quiet", "-j", "1", "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    graded = next(e for e in json.loads(proc.stdout)["results"][0]["exercises"] if e["key"] == "t1-max")
    text = (feedback / "ada" / "E1.md").read_text(encoding="utf-8")
    assert "- FAILED: a joint that moves less than 1° is left out (the visible case 'a joint that moves 0.4° does " \
           "not move, so it does not set the time' checks the same rule)" in text, text
    assert "- passed: joints moving backwards count by their distance" in text
    assert "- FAILED (practice): a joint that moves 0.4° does not move, so it does not set the time — t1_max(" in text
    hidden, replayed = _hidden_inputs(T1_ABS_ONLY, "t1_max", "t1-max", "E1", 23, "ada")
    # the replay is the grading's: each hidden category's outcome and the instructor's detail alike
    assert len(hidden) >= 3 and replayed == {c["name"]: (c["passed"], c["detail"]) for c in graded["cases"]
                                             if c["hidden"]}
    shown = set(re.findall(r"-?\d+\.\d+", text))
    for number in {x for args in hidden for x in _numbers(args)}:
        assert not {repr(number), f"{number:g}", f"{number:.4g}", f"{round(number, 4)}"} & shown, number
    summary = (feedback / "summary.md").read_text(encoding="utf-8")
    assert "t1-max: a joint that moves less than 1° is left out (hidden)" in summary  # the instructor's view too


# ---- E5: partial credit by criterion ------------------------------------------------------------
@needs_sandbox
def test_a_first_stepping_attempt_earns_partial_credit_by_criterion(tmp_path):
    subs, feedback = tmp_path / "hand-ins", tmp_path / "feedback"
    subs.mkdir()
    nbformat.write(_with(ROOT / "exercises" / "E5_stepping_line.ipynb", stepping_line=FIRST_STEPPING_ATTEMPT),
                   subs / "first.ipynb")
    nbformat.write(nbformat.read(ROOT / "solutions" / "E5_stepping_line.ipynb", as_version=4), subs / "right.ipynb")
    proc = _morolab("grade", subs, "--assignment", "E5", "--json", "--feedback", feedback, "--seed", "1", "--quiet")
    assert proc.returncode == 0, proc.stderr[-2000:]
    by = {r["student"]: r for r in json.loads(proc.stdout)["results"]}
    first, right = by["first"], by["right"]
    assert right["score"] == right["possible"] == 4.0
    assert 0 < first["score"] < 4.0, first
    visible = first["exercises"][0]["cases"][0]
    assert [p["criterion"] for p in visible["parts"]] == ["final error", "line deviation", "stops"]
    assert 0 < visible["score"] < 1 and any(p["score"] > 0 for p in visible["parts"]), visible
    text = (feedback / "first" / "E5.md").read_text(encoding="utf-8")
    assert "PARTLY passed" in text and "final error" in text and "full marks up to" in text


# ---- hand-given points --------------------------------------------------------------------------
@needs_sandbox
def test_manual_points_change_the_csv_and_bad_manual_files_are_refused_before_grading(tmp_path):
    subs = tmp_path / "hand-ins"
    subs.mkdir()
    for student in ("s1", "s2"):
        nbformat.write(nbformat.read(ROOT / "solutions" / "E6_overshoot.ipynb", as_version=4),
                       subs / f"{student}.ipynb")
    before, after, feedback = tmp_path / "before.csv", tmp_path / "after.csv", tmp_path / "feedback"
    assert _morolab("grade", subs, "--csv", before, "--quiet").returncode == 0
    rows = _rows(before)
    assert (rows["s1"]["overshoot"], rows["s1"]["manual_points"], rows["s1"]["score"], rows["s1"]["possible"]) == (
        "", "", "0.0", "3.0")
    scores = tmp_path / "scores.csv"
    scores.write_text("student,overshoot,overshoot comment\ns1,2.5,the remedy is missing\ns2,,\n", encoding="utf-8")
    proc = _morolab("grade", subs, "--csv", after, "--manual", scores, "--feedback", feedback, "--quiet")
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = _rows(after)
    assert (rows["s1"]["overshoot"], rows["s1"]["manual_points"], rows["s1"]["score"], rows["s1"]["possible"]) == (
        "2.5", "2.5", "2.5", "3.0")
    assert (rows["s2"]["overshoot"], rows["s2"]["manual_points"]) == ("", "")  # not graded yet
    text = (feedback / "s1" / "E6.md").read_text(encoding="utf-8")
    assert "2.5 / 3, graded by hand" in text and "Rubric:" in text and "the remedy is missing" in text
    bad = tmp_path / "bad.csv"
    bad.write_text("student,overshoot\ns1,4\n", encoding="utf-8")
    refused = _morolab("grade", subs, "--csv", tmp_path / "never.csv", "--manual", bad, "--quiet", timeout=120)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    assert "gives s1 4 points for overshoot, which is worth 3" in refused.stderr
    assert not (tmp_path / "never.csv").exists()  # refused before anything was graded


# ---- variants: each student's own numbers --------------------------------------------------------
def _pwm_typed_in(servo: dict) -> str:
    """A velocity_to_pwm that types its servo's numbers in instead of reading SERVO."""
    return (f"def velocity_to_pwm(v):\n    if v == 0:\n        return 0\n"
            f"    pwm = int(np.floor(max((abs(v) - {servo['intercept']!r}) / {servo['slope']!r}, 0.0) + 0.5))\n"
            f"    if abs(v) >= {servo['v_min']!r}:\n        pwm = max(pwm, 8)\n    return pwm if v > 0 else -pwm")


def _solved_copy(copy: Path, solution: Path) -> nbformat.NotebookNode:
    """A student's own copy with the answers filled in (their parameters cell kept)."""
    mine, solved = nbformat.read(copy, as_version=4), nbformat.read(solution, as_version=4)
    answers = {c.source.split("(")[0]: c.source for c in solved.cells if c.source.startswith("def ")}
    for cell in mine.cells:
        head = cell.source.split("(")[0]
        if cell.source.startswith("def ") and head in answers:
            cell.source = answers[head]
    return mine


@needs_sandbox
def test_each_student_is_graded_with_their_own_numbers_and_a_copy_fails(tmp_path):
    roster = tmp_path / "roster.csv"
    roster.write_text("student,notebook\ns1,s1.ipynb\ns2,s2.ipynb\ns3,s3.ipynb\n", encoding="utf-8")
    copies = tmp_path / "copies"
    proc = _morolab("exercises", "--roster", roster, "--exercises", copies, "--solutions", ROOT / "solutions")
    assert proc.returncode == 0, proc.stderr
    servo = {s: student_params(EXERCISES["pwm"], s, True) for s in ("s1", "s2", "s3")}
    assert len({json.dumps(v) for v in servo.values()}) == 3
    for s in servo:  # each copy shows its student's own numbers
        text = (copies / s / "E2_pwm_via_line.ipynb").read_text(encoding="utf-8")
        assert json.dumps(servo[s]).replace('"', '\\"') in text and "YOUR CODE HERE" in text
    subs = tmp_path / "hand-ins"
    subs.mkdir()
    solution = ROOT / "solutions" / "E2_pwm_via_line.ipynb"
    nbformat.write(_solved_copy(copies / "s1" / "E2_pwm_via_line.ipynb", solution), subs / "s1.ipynb")  # reads SERVO
    typed = _solved_copy(copies / "s2" / "E2_pwm_via_line.ipynb", solution)  # types s2's numbers in
    for cell in typed.cells:
        if cell.source.startswith("def velocity_to_pwm"):
            cell.source = _pwm_typed_in(servo["s2"])
    nbformat.write(typed, subs / "s2.ipynb")
    nbformat.write(typed, subs / "s3.ipynb")  # s3 hands in s2's notebook
    spec = tmp_path / "variants.json"
    spec.write_text(json.dumps({"name": "E2v", "variants": True, "exercise": ["pwm", "via", "line"]}),
                    encoding="utf-8")
    out = tmp_path / "grades.csv"
    proc = _morolab("grade", subs, "--roster", roster, "--assignment", spec, "--csv", out, "--json", "--seed", "9",
                    "--quiet")
    assert proc.returncode == 0, proc.stderr[-2000:]
    by = {r["student"]: r for r in json.loads(proc.stdout)["results"]}
    assert [by[s]["parameters"]["SERVO"] for s in ("s1", "s2", "s3")] == [servo["s1"], servo["s2"], servo["s3"]]
    assert by["s1"]["score"] == by["s2"]["score"] == 5.0 and by["s1"]["flags"] == by["s2"]["flags"] == []
    pwm = next(e for e in by["s3"]["exercises"] if e["key"] == "pwm")
    assert pwm["earned"] == 0.0 and by["s3"]["score"] == 3.0, pwm  # every hidden case drawn for s3's servo fails
    assert all(not c["passed"] for c in pwm["cases"] if c["hidden"]), pwm
    assert any("holds other numbers than s3's own" in f for f in by["s3"]["flags"]), by["s3"]["flags"]
    assert by["s2"]["hashes"]["pwm"] == by["s3"]["hashes"]["pwm"] != by["s1"]["hashes"]["pwm"]


def test_the_roster_copies_are_the_student_copies_with_their_numbers(tmp_path):
    roster = tmp_path / "roster.csv"
    roster.write_text("student\nana\nbo\n", encoding="utf-8")
    proc = _morolab("exercises", "--roster", roster, "--exercises", tmp_path / "out", "--solutions", ROOT / "solutions",
                    timeout=120)
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in (ROOT / "solutions").glob("*.ipynb"))
    for student in ("ana", "bo"):
        assert sorted(p.name for p in (tmp_path / "out" / student).glob("*.ipynb")) == names
        for name in names:
            mine = nbformat.read(tmp_path / "out" / student / name, as_version=4)
            blank = nbformat.read(ROOT / "exercises" / name, as_version=4)
            assert len(mine.cells) == len(blank.cells)
            a = ASSIGNMENTS[mine.metadata["morolab"]["assignment"]]
            exercises = [i.exercise for i in a.items if i.exercise.parameters is not None]
            own = parameter_source(exercises, {e.key: student_params(e, student, True) for e in exercises}, own=True)
            for m, b in zip(mine.cells, blank.cells):
                marked = m.metadata.get("morolab", {}).get("parameters")
                assert m.source == (own if marked else b.source), (student, name)


# ---- the design sets: an answer that asks the package scores nothing ------------------------------
#: For each design set, answers that let morolab compute what the exercise asks (the planner, its
#: schedule, the servo fit, the trapezoid profile): each is a real route outside the sandbox (it
#: passes check()), and the sandbox's build withholds the rooms it reaches for.
FROM_THE_PACKAGE = {
    "E7": {"peak_speed": '''def peak_speed(start, goal, t1, profile):
    return float(ml.ptp(start, goal, t1=t1, profile=profile).peak_velocity().max())''',
           "t1_for_peak": '''def t1_for_peak(start, goal, v_peak, profile):
    lo, hi = 1e-3, ml.t1_max(start, goal)
    for _ in range(60):
        mid = (lo + hi) / 2
        try:
            fast = ml.ptp(start, goal, t1=mid, profile=profile).peak_velocity().max() > v_peak
        except ml.MorolabError:
            fast = True
        lo, hi = (mid, hi) if fast else (lo, mid)
    return float(hi)'''},
    "E8": {"read_schedule": '''def read_schedule(t1, times, planned, commanded):
    times, planned, commanded = (np.asarray(x, dtype=float) for x in (times, planned, commanded))
    s = times / t1
    fits = {d: np.polynomial.Polynomial.fit(s, planned, d - 1) for d in (3, 5)}
    degree = 3 if np.abs(fits[3](s) - planned).max() <= 1e-6 * np.abs(planned).max() else 5
    curve = fits[degree].convert()
    distance = float(curve.integ()(1.0) - curve.integ()(0.0)) * t1
    boundary = abs(float(curve(0.0)))
    for k in range(1, 61):
        move = ml.ptp([0.0], [distance], t1=t1, profile="cubic" if degree == 3 else "quintic",
                      boundary_margin=ml.PAPER.v_min - boundary)
        sched = ml.schedule(move, k)
        got = sched.velocity[np.searchsorted(sched.t, times, side="right") - 1, 0]
        if np.allclose(got, commanded, atol=1e-6):
            return [degree, boundary, k]
    return [degree, boundary, 0]'''},
    "E9": {"sync_v_min": '''def sync_v_min(start, goal, v_limit, resolution):
    plan = ml.linear(start, goal, robot=ROBOT, resolution=resolution)
    fastest = max(float(np.max(np.abs(s.q1 - s.q0)) / s.t1) for s in plan.segments)
    return float(v_limit * ml.PAPER.v_min / fastest)'''},
    "E10": {"slot_velocities": '''def slot_velocities(q0, q1, t1, k, offset):
    sampling = {0.0: "start", 0.5: "midpoint", 1.0: "end"}[offset]
    return ml.schedule(ml.ptp([q0], [q1], t1=t1), k, sampling=sampling).velocity[:, 0]'''},
    "E11": {"fit_line": '''def fit_line(pwm, velocity):
    line = ml.Servo.fit(pwm, velocity, mirror=True).forward
    return [line.slope, line.intercept]'''},
    "E12": {"trapezoid_velocity": '''def trapezoid_velocity(q0, q1, vb, t1, r, times):
    way = 1.0 if q1 >= q0 else -1.0
    seg = ml.profiles.shaped_segment(ml.profile("trapezoid", cruise=r), [q0], [q1], [way * vb], [way * vb], t1)
    return seg.at(np.asarray(times, dtype=float)).v[:, 0]''',
            "floor_distance": '''def floor_distance(q0, q1, t1, k, profile):
    move = ml.ptp([q0], [q1], t1=t1, profile=profile)
    mid = (np.arange(k) + 0.5) * t1 / k
    return float(np.sign(q1 - q0) * (ml.schedule(move, k).velocity[:, 0] - move.at(mid).v[:, 0]).sum() * t1 / k)'''},
}
_SOLUTIONS = {a: next((ROOT / "solutions").glob(f"{a}_*.ipynb")) for a in FROM_THE_PACKAGE}


def _key_of(function: str) -> str:
    return next(key for key, ex in EXERCISES.items() if ex.function == function)


def test_each_route_through_the_package_is_a_real_answer_outside_the_sandbox():
    """The control: with the whole package in reach each such answer passes its visible cases."""
    for assignment, functions in FROM_THE_PACKAGE.items():
        for name, source in functions.items():
            namespace = {"np": np, "ml": ml, "ROBOT": ml.robot("rrr-scara")}
            exec(source, namespace)
            key = _key_of(name)
            ex = EXERCISES[key]
            params = None if ex.parameters is None else ex.parameters.default
            report = ml.grading.check(key, namespace[name], params)
            assert all(c.passed for c in report.cases), (assignment, name, str(report))


@needs_sandbox
def test_an_answer_that_asks_the_package_scores_nothing_in_every_design_set(tmp_path):
    subs = tmp_path / "hand-ins"
    subs.mkdir()
    for assignment, functions in FROM_THE_PACKAGE.items():
        nbformat.write(_with(_SOLUTIONS[assignment], **functions), subs / f"{assignment}.ipynb")
        nbformat.write(nbformat.read(_SOLUTIONS[assignment], as_version=4), subs / f"{assignment}_solved.ipynb")
    proc = _morolab("grade", subs, "--json", "--seed", "12", "--quiet", "-j", "2")
    assert proc.returncode == 0, proc.stderr[-2000:]
    by = {r["student"]: r for r in json.loads(proc.stdout)["results"]}
    for assignment, functions in FROM_THE_PACKAGE.items():
        solved, copied = by[f"{assignment}_solved"], by[assignment]
        assert solved["score"] == solved["possible"] > 0 and solved["flags"] == [], solved
        earned = {e["key"]: e["earned"] for e in copied["exercises"]}
        for name in functions:
            key = _key_of(name)
            assert earned[key] == 0.0, (assignment, key, copied["exercises"])
            assert any(f.startswith(f"{key}: uses morolab's own") for f in copied["flags"]), copied["flags"]
