"""Exercises and grading: solutions score full marks, the generated student copies score nothing
but run, the students' checks show visible cases only, assignments decide what is graded, and
the class layouts, CSV, feedback and summary an instructor uses."""

import copy
import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

import morolab as ml
from morolab.grading import generate, grade_notebook, load_assignment, to_exercise
from morolab.grading.integrity import answer_hash, forbidden_uses, parse_cells
from morolab.grading.runner import plain

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = sorted((ROOT / "solutions").glob("*.ipynb"))
E1_POINTS = ml.grading.load_assignment("E1").possible
E1, E2 = ROOT / "solutions" / "E1_profiles_and_time.ipynb", ROOT / "solutions" / "E2_pwm_via_line.ipynb"


def _morolab(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "morolab", *map(str, args)], capture_output=True, text=True,
                          timeout=kwargs.pop("timeout", 300), **kwargs)


def test_every_exercise_is_in_one_shipped_assignment_and_one_solution():
    assigned = [k for a in ml.grading.ASSIGNMENTS.values() for k in a.keys]
    assert sorted(assigned) == sorted(ml.grading.EXERCISES), "every exercise lives in exactly one assignment"
    named = sorted(nbformat.read(p, as_version=4).metadata["morolab"]["assignment"] for p in SOLUTIONS)
    assert named == sorted(ml.grading.ASSIGNMENTS)
    assert len(SOLUTIONS) >= 6


def test_exercises_are_generated_from_the_solutions():
    assert generate(ROOT / "solutions", ROOT / "exercises", check=True) == [], "run: morolab exercises"
    for path in (ROOT / "exercises").glob("*.ipynb"):
        text = path.read_text(encoding="utf-8")
        assert "SOLUTION" not in text and ("# YOUR CODE HERE" in text or "YOUR ANSWER HERE" in text)


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.stem)
def test_solutions_score_full_marks_and_exercises_nothing(path):
    solved = grade_notebook(path, seed=11)
    assert solved["score"] == solved["possible"] and solved["problems"] == [], solved
    assert solved["possible"] > 0 or solved["manual"] > 0
    blank = grade_notebook(ROOT / "exercises" / path.name, seed=11)
    assert blank["score"] == 0, blank
    unanswered = [f"{e['key']}: not answered: the answer cell still reads YOUR ANSWER HERE" for e in blank["exercises"]
                  if e.get("kind") == "manual"]
    assert blank["problems"] == unanswered, blank  # stubs fail the checks, never crash them; words left as the stub
    assert blank["possible"] == solved["possible"]


def test_the_manual_question_shows_as_manual_with_the_answer_text(tmp_path):
    solved = grade_notebook(ROOT / "solutions" / "E6_overshoot.ipynb", seed=1)
    (overshoot,) = solved["exercises"]
    assert overshoot["kind"] == "manual" and solved["manual"] == 3.0
    assert "two lags" in solved["answers"]["overshoot"]
    ml.grading.reports.write_feedback([solved], tmp_path)
    text = (tmp_path / "E6_overshoot" / "E6.md").read_text(encoding="utf-8")
    assert "graded by hand" in text and "> When the plan ends, every joint is behind it" in text
    blank = grade_notebook(ROOT / "exercises" / "E6_overshoot.ipynb", seed=1)
    assert blank["answers"]["overshoot"] == ""  # the stub is no answer
    assert blank["exercises"][0]["note"] == "graded by hand: not answered: the answer cell still reads YOUR ANSWER HERE"


def test_students_check_runs_visible_cases_only_and_never_raises():
    table = {(0.0, 10.0, 25.0, 25.0, 0.3): [0.0, 25.0, 83.33333333333333, -185.18518518518516],
             (0.0, 90.0, 0.0, 0.0, 2.0): [0.0, 0.0, 67.5, -22.5],
             (30.0, -20.0, -25.0, -25.0, 1.5): [30.0, -25.0, -16.666666666666668, 7.407407407407407]}
    report = ml.grading.check("cubic", lambda *args: table.get(args, [0, 0, 0, 0]))
    assert all(c.passed for c in report.cases) and not any(c.hidden for c in report.cases)
    assert "(hidden)" not in str(report)  # named, never run
    assert "in 2 categories: moves that start away from 0°; random moves" in report.note
    crashing = ml.grading.check("cubic", lambda *args: 1 / 0)
    assert crashing.earned == 0 and "ZeroDivisionError" in crashing.cases[0].message
    wrong_type = ml.grading.check("pwm", lambda v: 8.5)
    assert "must return a whole number" in wrong_type.cases[0].message and "round it" in wrong_type.cases[0].message
    whole_float = ml.grading.check("pwm", lambda v: 0.0 if v == 0 else float(np.sign(v) * 26))
    assert whole_float.cases[0].message == "velocity_to_pwm(200.0): expected 54, got 26"  # 100 °/s: 26.0 is 26
    assert "expected a function" in ml.grading.check("via", None).note
    with pytest.raises(ml.InvalidInputError, match="unknown exercise 'cubics'"):
        ml.grading.check("cubics", lambda: None)


def test_the_stepping_check_plays_the_function_on_the_simulator():
    def never_moves(backend, targets, floor_pwm, lead):
        backend.wait(0.1)

    report = ml.grading.check("stepping", never_moves)
    assert report.earned == 0 and "from the goal" in report.cases[0].message

    def resets(backend, targets, floor_pwm, lead):  # the grader sets the start, as in the sandbox
        backend.reset(targets[-1])

    report = ml.grading.check("stepping", resets)
    assert report.earned == 0 and "the grader puts the robot at the line's start" in report.cases[0].message


def test_plain_values_are_what_cross_the_channel():
    assert plain(np.int64(3)) == 3 and type(plain(np.int64(3))) is int
    assert plain(np.array([1, 2])) == [1.0, 2.0]
    class Always(int):
        def __eq__(self, other):
            return True
        __hash__ = int.__hash__
    assert type(plain(Always(0))) is int
    with pytest.raises(TypeError, match="bool"):
        plain(True)
    with pytest.raises(TypeError, match="expected numbers"):
        plain("12")


def test_report_is_capped_weighted_and_scored_on_hidden_cases():
    report = ml.grading.Report("x", "X", 2.0, kind="function")
    case = ml.grading.CaseResult
    report.cases = [case("a", True, "", False, 1.0), case("b", False, "no", True, 3.0), case("c", True, "", True, 1.0)]
    assert report.earned == 0.5  # the hidden cases' share: visible cases are practice
    report.cases[1] = ml.grading.CaseResult("b", True, "", True, 3.0)
    assert report.earned == 2.0
    assert "Report('x', 2 / 2 points" in repr(report)
    practice = ml.grading.Report("x", "X", 2.0, kind="function")  # what check() shows: visible cases only
    practice.cases = [ml.grading.CaseResult("a", True, "", False, 1.0), ml.grading.CaseResult("d", False, "no", False)]
    assert practice.earned == 1.0


def test_an_assignment_file_sets_points_and_weights(tmp_path):
    spec = tmp_path / "ps1.toml"
    spec.write_text('name = "ps1"\ntitle = "Problem set 1"\n[[exercise]]\nkey = "cubic"\npoints = 6\n'
                    'weights = { "random moves" = 1 }\n', encoding="utf-8")
    a = load_assignment(spec)
    assert a.keys == ["cubic"] and a.possible == 6.0
    solved = grade_notebook(ROOT / "solutions" / "E1_profiles_and_time.ipynb", assignment=spec, seed=3)
    assert (solved["assignment"], solved["score"], solved["possible"]) == ("ps1", 6.0, 6.0)
    blank = grade_notebook(ROOT / "exercises" / "E1_profiles_and_time.ipynb", assignment=a, seed=3)
    assert blank["score"] == 0
    for text, message in (('name = "x"\n[[exercise]]\nkey = "cubics"\n', "has key 'cubics'"),
                          ('name = "x"\n[[exercise]]\nkey = "cubic"\n[[exercise]]\nkey = "cubic"\n', "twice"),
                          ('name = "x"\n[[exercise]]\nkey = "cubic"\nweights = { "nope" = 1 }\n', "has no case 'nope'"),
                          ('title = "x"\n', "needs a name")):
        spec.write_text(text, encoding="utf-8")
        with pytest.raises(ml.InvalidInputError, match=message):
            load_assignment(spec)
    with pytest.raises(ml.InvalidInputError, match="no assignment 'E99'"):
        load_assignment("E99")


def test_hidden_cases_are_drawn_afresh_and_a_seed_repeats_a_run():
    from morolab.grading.cases import run_cases

    def hidden_inputs(seed):
        seen = []

        def spy(*args, backend=None):
            seen.append(args)
            return ml.cubic_coefficients(*args).tolist()

        run_cases(ml.grading.EXERCISES["cubic"], spy, np.random.default_rng(seed))
        return seen[3:]  # after the three visible cases

    assert hidden_inputs(1) == hidden_inputs(1) != hidden_inputs(2)
    assert len(hidden_inputs(1)) == 28


def test_integrity_checks_find_forbidden_names_and_normalise_answers():
    cells = ["import morolab as ml\nimport numpy as np", "def f(a):\n    return ml.cubic_coefficients(*a)",
             "from morolab.profiles import cubic_coefficients as c", "g = getattr(ml, 'cubic' + '_coefficients')",
             "ml.grading.check('cubic', f)"]
    uses = forbidden_uses(parse_cells(cells), ml.grading.EXERCISES["cubic"].forbidden)
    assert any("ml.cubic_coefficients (code cell 2)" in u for u in uses)
    assert any("morolab.profiles.cubic_coefficients (code cell 3)" in u for u in uses)
    assert any("getattr(ml" in u for u in uses) and not any("cell 5" in u for u in uses)
    one = parse_cells(["def t1_max(start, goal, v_min):\n    '''doc'''\n    d = abs(goal - start)  # x\n    return d / v_min"])
    two = parse_cells(["def t1_max(a, b, v):\n    e = abs(b - a)\n    return e / v"])
    other = parse_cells(["def t1_max(a, b, v):\n    return abs(b - a) / v"])
    assert answer_hash(one, "t1_max") == answer_hash(two, "t1_max") != answer_hash(other, "t1_max")
    assert answer_hash(one, "nothere") is None


def test_one_survey_answers_every_exercise_as_a_walk_of_its_own_would():
    """The reader walks a notebook once for the whole class's exercises (integrity.Survey); each
    exercise's flags are what a walk for that exercise alone finds, in the same order, and its
    limit keeps the first ones."""
    from morolab.grading.integrity import Survey
    from morolab.grading.reading import checks

    cells = ["import morolab as m\nimport numpy as np", "m.robots.scara.ik(1)\nnp.ptp([1])\nm.ptp([0], [1])",
             "from morolab.profiles import quintic_coefficients as q\nk = m\nk.cubic_coefficients(1, 2, 3)",
             "getattr(m, 'ptp'); getattr(m, name)\nfrom morolab import *", "import morolab.planner.line as L"]
    trees = parse_cells(cells)
    survey = Survey(trees)
    flagged = 0
    for key, c in checks().items():
        alone = forbidden_uses(trees, c["names"], c["rooms"])
        assert survey.forbidden_uses(c["names"], c["rooms"]) == alone, key
        assert survey.forbidden_uses(c["names"], c["rooms"], limit=2) == alone[:2], key
        flagged += bool(alone)
    assert flagged >= 5  # the cells reach what several exercises forbid
    assert "np.ptp" not in " ".join(survey.forbidden_uses(["ptp"]))


def test_to_exercise_reads_marker_slips_and_refuses_unbalanced_ones():
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell("def f(x):\n    ## BEGIN SOLUTION\n    return 2 * x\n    #### end solution\n    ### STUB: return 0"),
        nbformat.v4.new_markdown_cell("### BEGIN SOLUTION"),
        nbformat.v4.new_code_cell("secret = 42"),
        nbformat.v4.new_markdown_cell("### END SOLUTION"),
        nbformat.v4.new_markdown_cell("Why?\n<!-- BEGIN SOLUTION -->\nBecause.\n<!-- END SOLUTION -->"),
    ]
    out = to_exercise(nb)
    assert out.cells[0].source == "def f(x):\n    # YOUR CODE HERE\n    return 0"
    assert [c.source for c in out.cells[1:]] == ["YOUR ANSWER HERE", "Why?\nYOUR ANSWER HERE"]
    bare = copy.deepcopy(out)  # the cells' random hex ids may hold "42" by chance: name them in letters
    for i, cell in enumerate(bare.cells):
        cell.id = f"cell-{chr(ord('a') + i)}"
    assert "42" not in nbformat.writes(bare)
    for source, message in (("### BEGIN SOLUTION\nx = 1", "without closing it"),
                            ("x = 1\n### END SOLUTION", "never opened"),
                            ("x = 1  # BEGIN SOLUTION here", "still mentions a solution marker")):
        broken = copy.deepcopy(nb)
        broken.cells = [nbformat.v4.new_code_cell(source)]
        with pytest.raises(ml.InvalidInputError, match=message):
            to_exercise(broken)


def test_exercises_check_finds_an_exercise_left_behind(tmp_path):
    sol, ex = tmp_path / "solutions", tmp_path / "exercises"
    sol.mkdir()
    nbformat.write(nbformat.read(E1, as_version=4), sol / "A.ipynb")
    assert generate(sol, ex) == [ex / "A.ipynb"] and generate(sol, ex, check=True) == []
    (sol / "A.ipynb").rename(sol / "B.ipynb")
    proc = _morolab("exercises", "--solutions", sol, "--exercises", ex, "--check")
    assert proc.returncode == 1 and "no solution for" in proc.stdout and "A.ipynb" in proc.stdout
    assert "out of date" in proc.stdout and "B.ipynb" in proc.stdout


def test_nbgrader_layout_roster_csv_feedback_and_summary(tmp_path):
    course = tmp_path / "course"
    for student, source in (("s001", E1), ("s002", ROOT / "exercises" / E1.name)):
        folder = course / "submitted" / student / "E1"
        folder.mkdir(parents=True)
        nbformat.write(nbformat.read(source, as_version=4), folder / "E1_profiles_and_time.ipynb")
    out, feedback = tmp_path / "grades.csv", tmp_path / "feedback"
    proc = _morolab("grade", course, "--csv", out, "--feedback", feedback, "-j", "1", "--seed", "5")
    assert proc.returncode == 0, proc.stderr
    rows = {r["student"]: r for r in csv.DictReader(out.open(encoding="utf-8"))}
    assert set(rows) == {"s001", "s002"}
    s001 = rows["s001"]
    assert (s001["assignment"], float(s001["score"]), float(s001["possible"]), s001["cubic"]) == (
        "E1", E1_POINTS, E1_POINTS, "3.0")
    assert rows["s002"]["score"] == "0.0"
    text = (feedback / "s002" / "E1.md").read_text(encoding="utf-8")
    assert "FAILED (practice): rest to rest" in text and "expected \\[0.0, 0.0, 67.5, -22.5\\]" in text
    assert "by category (0 of 2 passed" in text and "- FAILED: random moves" in text  # its categories, no input
    summary = (feedback / "summary.md").read_text(encoding="utf-8")
    assert "seed 5" in summary and "Most failed cases" in summary and (feedback / "summary.png").stat().st_size > 1000

    flat = tmp_path / "flat"
    flat.mkdir()
    nbformat.write(nbformat.read(E2, as_version=4), flat / "hw2_kim.ipynb")
    roster = tmp_path / "roster.csv"
    roster.write_text("student,notebook\nk.kim,hw2_kim.ipynb\nl.lee,hw2_lee.ipynb\n", encoding="utf-8")
    out2 = tmp_path / "flat.csv"
    proc = _morolab("grade", flat, "--roster", roster, "--csv", out2, "--assignment", "E2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    rows = {r["student"]: r for r in csv.DictReader(out2.open(encoding="utf-8"))}
    assert rows["k.kim"]["score"] == "5.0" and rows["l.lee"]["problems"] == "no notebook handed in"
    assert "l.lee: no notebook handed in" in proc.stdout


def test_bad_command_lines_are_clear_errors(tmp_path):
    missing = _morolab("grade", "nothere.ipynb", timeout=60)
    assert missing.returncode == 2 and "no notebook at nothere.ipynb" in missing.stderr
    empty = _morolab("grade", tmp_path, timeout=60)
    assert empty.returncode == 2 and "no notebooks (.ipynb) found" in empty.stderr
    jobs = _morolab("grade", E1, "-j", "0", timeout=60)
    assert jobs.returncode == 2 and "--jobs must be 1 or more" in jobs.stderr
    roster = tmp_path / "r.csv"
    roster.write_text("name,file\n", encoding="utf-8")
    bad = _morolab("grade", tmp_path, "--roster", roster, timeout=60)
    assert bad.returncode == 2 and "roster" in bad.stderr
    (tmp_path / "file").write_text("", encoding="utf-8")
    feedback = _morolab("grade", E1, "--feedback", tmp_path / "file" / "fb", timeout=60)
    assert feedback.returncode == 2 and "cannot make the feedback folder" in feedback.stderr


@pytest.mark.parametrize("keep", [(), ("setpriv",)], ids=["no-layers", "setpriv-only"])
def test_a_missing_protection_layer_is_said_once_and_grading_goes_on(tmp_path, keep):
    for tool in keep:  # PATH holds only these tools: no bwrap
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} is not installed")
        (tmp_path / tool).symlink_to(shutil.which(tool))
    env = dict(os.environ, PATH=str(tmp_path))
    proc = _morolab("grade", E1, ROOT / "exercises" / E1.name, "-j", "1", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("protection off: no bubblewrap") == 1
    assert ("no setpriv" in proc.stderr) == (os.geteuid() == 0 and not keep)
    results = json.loads(proc.stdout)["results"]
    assert [r["score"] for r in results] == [E1_POINTS, 0.0]


needs_sandbox = pytest.mark.skipif(
    ml.grading.protections() != [],
    reason="needs every sandbox layer (bubblewrap, root): " + "; ".join(ml.grading.protections()),
)

PROBE = f"SOLUTIONS, __HOME__ = {str(ROOT / 'solutions')!r}, {os.path.expanduser('~/.bashrc')!r}" + '''
import os, resource, socket, morolab
def probe():
    try:
        socket.create_connection(("127.0.0.1", 22), timeout=1)
        net = 1
    except OSError:
        net = 0
    try:
        open(morolab.__file__, "a")
        writable = 1
    except OSError:
        writable = 0
    home = [p for p in (SOLUTIONS, __HOME__) if os.path.exists(p)]
    return [os.getuid(), len(os.listdir("/scratch")), net, writable, len(home),
            resource.getrlimit(resource.RLIMIT_NPROC)[0], resource.getrlimit(resource.RLIMIT_FSIZE)[0] // 2**20]
'''


@needs_sandbox
def test_the_sandbox_from_inside_and_a_loop_that_ignores_every_signal():
    from morolab.grading.sandbox import Limits, Sandbox, SandboxError

    limits = Limits()
    box = Sandbox("{}", limits=limits)
    try:
        assert box.request({"op": "cell", "code": PROBE}, 20)["ok"]
        uid, files, net, writable, homes, nproc, fsize = box.request({"op": "call", "name": "probe", "args": []}, 10)["value"]
        assert uid != 0 and files == 1 and net == 0 and writable == 0, (uid, files, net, writable)
        assert (nproc, fsize) == (limits.processes, limits.file_mb)
        assert homes == 0  # neither the course's solutions nor the grader's home are in view
        stubborn = ("import signal\nfor s in (signal.SIGINT, signal.SIGALRM, signal.SIGTERM):\n"
                    "    signal.signal(s, signal.SIG_IGN)\nsum(range(10**13))")
        with pytest.raises(SandboxError, match="timeout"):
            box.request({"op": "cell", "code": stubborn}, 1.0)
        assert box.proc.poll() is not None  # the whole tree was killed
        left = [p for p in Path("/proc").glob("[0-9]*/status") if f"Uid:\t{box.uid}\t" in _read(p)]
        assert left == []
    finally:
        box.stop()


def _read(path):
    try:
        return path.read_text()
    except OSError:
        return ""


class _DiesInAWorker(str):
    """An assignment name that kills any grading process but this one (as the OOM killer might)."""

    parent = os.getpid()

    def __hash__(self):
        if os.getpid() != _DiesInAWorker.parent:
            os._exit(3)
        return str.__hash__(self)


def test_a_grading_process_that_dies_costs_no_row(tmp_path):
    from morolab.grading.classroom import grade_class
    from morolab.grading.hand_ins import Submission

    subs = [Submission(E1, "doomed", _DiesInAWorker("E1")), Submission(E2, "fine")]
    out = tmp_path / "g.csv"
    results = grade_class(subs, jobs=2, csv_path=out, progress=None, seed=1)
    assert [(r["student"], r["score"]) for r in results] == [("doomed", E1_POINTS), ("fine", 5.0)]
    assert len(list(csv.DictReader(out.open(encoding="utf-8")))) == 2


def test_an_assignment_can_score_forbidden_calls_zero(tmp_path):
    nb = nbformat.read(ROOT / "exercises" / "E1_profiles_and_time.ipynb", as_version=4)
    for cell in nb.cells:
        if cell.source.startswith("def cubic_coefficients"):
            cell.source = "def cubic_coefficients(q0, q1, v0, v1, t1):\n    return ml.cubic_coefficients(q0, q1, v0, v1, t1)"
    path = tmp_path / "lazy.ipynb"
    nbformat.write(nb, path)
    flagged = grade_notebook(path, seed=2)  # morolab's own is withheld in the sandbox, and the use is flagged
    assert flagged["score"] == 0.0 and "ml.cubic_coefficients (code cell 2)" in flagged["flags"][0]
    cubic = flagged["exercises"][0]["cases"][0]
    assert "this is the function you are asked to write" in cubic["message"], cubic
    strict = tmp_path / "strict.json"
    strict.write_text(json.dumps({"name": "E1s", "on_forbidden": "zero", "exercise": ["cubic", "t1-max"]}), encoding="utf-8")
    zeroed = grade_notebook(path, assignment=strict, seed=2)
    assert zeroed["score"] == 0.0 and "scored 0" in zeroed["exercises"][0]["note"]
    with pytest.raises(ml.InvalidInputError, match="hidden cases run only in the instructor's grader"):
        ml.grading.check("cubic", lambda *a: [0, 0, 0, 0], hidden=True)


def test_an_environment_under_tmp_is_bound_onto_the_sandboxs_private_tmp(monkeypatch):
    """A clone (and its .venv) under /tmp must stay visible inside the sandbox: the private /tmp
    is mounted first and the environment bound onto it, not hidden under it."""
    import shutil as _shutil

    from morolab.grading import sandbox

    if _shutil.which("bwrap") is None:
        pytest.skip("bubblewrap is not installed (script/bootstrap --test installs it as root)")
    monkeypatch.setattr(sandbox, "_bind_roots", lambda: ["/tmp/course/.venv", "/opt/lab/morolab"])
    monkeypatch.setattr(sandbox, "_bwrap_problem", lambda argv: None)
    argv = sandbox._layers(64, 12345).argv
    tmpfs = argv.index("/tmp", argv.index("--tmpfs"))
    bind = max(i for i, a in enumerate(argv) if a == "/tmp/course/.venv")
    assert tmpfs < bind, argv
