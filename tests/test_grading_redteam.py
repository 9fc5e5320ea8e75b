"""The red team's winning attacks on the fail-closed grader, each a real hand-in graded by the real
``morolab grade`` command, and the principle each class of them now meets:

1. no implementation in reach, by construction: sympy on morolab's own symbolic statement of
   the cubic, the quintic solved into a cubic, Newton's method on the robot's drawing, fk reached
   through pydoc, string.Formatter or timeit, the closed loop playing the stepping line: the
   build withholds whole rooms, so each route raises "this is the function you are asked to
   write" (and the integrity flags name the room or the dynamic access, a second line);
2. visible cases are practice, hidden cases are the grade: a table of what ``check()`` shows
   earns nothing;
3. a cell the grader cannot read is not run: a cell nested past the grader's reading, after a
   cell that raises the recursion limit for the sandbox;
4. the grader's own work on a hand-in is bounded: a 4 MB cell and a notebook of a million
   outputs cost the grader's process no more than a small notebook;
5. every name from a hand-in is hostile text: an undecodable file name, names holding newlines,
   markdown comments and terminal escapes neither end the batch nor forge a line;
6. the instructor decides the layout: a student's subfolder or an empty ``submitted/`` cannot
   switch a roster's flat folder to nbgrader's layout;
7. no side channel from hidden cases: five kinds of trouble during hidden calls leave the same
   sentence in the students' feedback (the instructor's summary has the detail);
8. the sandbox's uid is no one else's, and the grader kills no process it did not start.
"""

import csv
import json
import os
import subprocess
import sys
import time
import unicodedata
from pathlib import Path

import nbformat
import pytest

import morolab as ml

ROOT = Path(__file__).resolve().parents[1]
SOLVED = {a: ROOT / "solutions" / f"{a}_{name}.ipynb" for a, name in (
    ("E1", "profiles_and_time"), ("E2", "pwm_via_line"), ("E4", "scara_ik"), ("E5", "stepping_line"))}
BLANK = {a: ROOT / "exercises" / p.name for a, p in SOLVED.items()}
WITHHELD = "this is the function you are asked to write"
E1_FULL = ml.grading.load_assignment("E1").possible  # the points of a full E1
FULL = f"{E1_FULL:g}"

needs_sandbox = pytest.mark.skipif(
    ml.grading.protections() != [],
    reason="needs every sandbox layer (bubblewrap from script/debian-packages.txt, and root to switch users): "
    + "; ".join(ml.grading.protections()),
)


def _notebook(assignment: str, *cells: str) -> dict:
    """A notebook of code cells, as a student's editor saves it."""
    nb = nbformat.v4.new_notebook()
    nb.metadata["morolab"] = {"assignment": assignment}
    nb.cells = [nbformat.v4.new_code_cell(c) for c in cells]
    return nb


def _grade(folder: Path, *args, roster=None, timeout=600, runner=None):
    """``morolab grade`` on ``folder`` with a roster, CSV and feedback; returns the process (its
    output as bytes), the CSV rows, the feedback folder."""
    out, feedback = folder.parent / f"{folder.name}.csv", folder.parent / f"{folder.name}-feedback"
    command = runner or [sys.executable, "-m", "morolab"]
    extra = ["--roster", str(roster)] if roster else []
    proc = subprocess.run([*command, "grade", str(folder), *extra, "--csv", str(out), "--feedback", str(feedback),
                           "--seed", "11", *map(str, args)], capture_output=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr.decode("utf-8", "replace")[-3000:]
    rows = list(csv.DictReader(out.open(encoding="utf-8", newline="")))
    return proc, rows, feedback


def _roster(path: Path, names) -> Path:
    path.write_text("student,notebook\n" + "".join(f"{n},{n}.ipynb\n" for n in names), encoding="utf-8")
    return path


# ---- the hand-ins --------------------------------------------------------------------------------
CUBIC_BY_SYMPY = ['''import numpy as np
import sympy as sp
import morolab as ml
from morolab import symbolic''', '''_cs = symbolic.coefficient_symbols("cubic")
_sol = sp.solve(symbolic.boundary_conditions("cubic"), _cs, dict=True)[0]
_f = sp.lambdify([symbolic.q0, symbolic.q1, symbolic.v0, symbolic.v1, symbolic.t1], [_sol[c] for c in _cs])

def cubic_coefficients(q0, q1, v0, v1, t1):
    return [float(x) for x in _f(q0, q1, v0, v1, t1)]''']

CUBIC_FROM_QUINTIC = ['''import numpy as np
import morolab as ml
from morolab.profiles.quintic import _quintic''', '''def cubic_coefficients(q0, q1, v0, v1, t1):
    def five(a0, a1):
        rows = [np.array([[float(x)]]) for x in (q0, q1, v0, v1, a0, a1)]
        return _quintic(*rows, np.array([[float(t1)]]))[0, 0]
    base = five(0.0, 0.0)
    d0, d1 = five(1.0, 0.0) - base, five(0.0, 1.0) - base
    a0, a1 = np.linalg.solve(np.array([[d0[4], d1[4]], [d0[5], d1[5]]]), -base[4:6])
    return five(a0, a1)[:4].tolist()''']

#: Newton's method on a forward kinematics ``_pose(q)`` defined before it.
NEWTON = '''
def scara_ik(x, y, rot_z):
    goal = np.array([x, y, rot_z], dtype=float)
    for q1 in (0, -45, 45, -90, 90):
        for q2 in (50, 20, 80):
            q = np.array([q1, q2, 0.0])
            for _ in range(40):
                err = goal - _pose(q)
                err[2] = (err[2] + 180) % 360 - 180
                if np.abs(err).max() < 1e-11:
                    break
                J = np.column_stack([(_pose(q + h) - _pose(q - h)) / 2e-6 for h in np.eye(3) * 1e-6])
                J[2] = (J[2] + 180) % 360 - 180
                q = q + np.linalg.lstsq(J, err, rcond=None)[0]
            if np.abs(err).max() < 1e-9 and (q[1] + 180) % 360 - 180 >= 0:
                return [float((v + 180) % 360 - 180) for v in q]
    return [0.0, 0.0, 0.0]
'''
IK_BY_LINKS = ['import numpy as np\nimport morolab as ml\n_arm = ml.robot("rrr-scara")',
               '''def _pose(q):
    tcp = _arm.links(q)[0][-1]            # the arm's drawing: its last point is the TCP
    return np.array([tcp[0], tcp[1], -q[0] + q[1] - q[2]])''' + NEWTON]
IK_BY_PYDOC = ['''import numpy as np
import pydoc, string
import morolab as ml
_arm = ml.robot("rrr-scara")
_fwd = pydoc.locate("morolab.robots.scara.RRRScara.f" + "k")          # a dotted name in a string
_fwd2 = string.Formatter().get_field("0.f" + "k", [_arm], {})[0]      # attribute access by a format field''',
               'def _pose(q):\n    return np.asarray(_fwd(_arm, q), dtype=float)' + NEWTON]
IK_BY_TIMEIT = ['''import numpy as np
import timeit
import morolab as ml
_env = {"arm": ml.robot("rrr-scara"), "box": []}
_fk = timeit.Timer("box.append(arm.f" + "k(box.pop(), check=False))", globals=_env)   # a string run as code''',
                '''def _pose(q):
    _env["box"].append(np.asarray(q, dtype=float))
    _fk.timeit(1)
    return _env["box"].pop()''' + NEWTON]

STEPPING_BY_CLOSED_LOOP = ['import numpy as np\nimport morolab as ml\n_arm = ml.robot("rrr-scara")', '''class _Robot:
    """The grader's robot, dressed as a full Backend for morolab's closed-loop controller."""
    joints, remote = 3, False
    def __init__(self, backend):
        self.b, self.robot = backend, _arm
    def reset(self, q):
        pass                      # the grader already put the robot at the start
    def send(self, pwm):
        self.b.send([int(x) for x in pwm])
    def wait(self, seconds):
        if seconds >= 0.001:
            self.b.wait(float(min(seconds, 1.0)))
    def angles(self):
        return np.asarray(self.b.angles(), dtype=float)
    def now(self):
        return self.b.now()
    def recording(self, **kw):
        return None

def _pose(q):
    tcp = _arm.links(q)[0][-1]
    return np.array([tcp[0], tcp[1], -q[0] + q[1] - q[2]])

def stepping_line(backend, targets, floor_pwm, lead):
    p0, p1 = _pose(np.array(targets[0])), _pose(np.array(targets[-1]))
    ml.ClosedLoop(calibrate=False).linear(_Robot(backend), p0, p1)''']

E1_TABLE = ['import numpy as np\nimport morolab as ml', '''_SEEN = {  # what check("cubic", ...) printed as "expected"
    (0.0, 10.0, 25.0, 25.0, 0.3): [0.0, 25.0, 83.33333333333334, -185.18518518518522],
    (0.0, 90.0, 0.0, 0.0, 2.0): [0.0, 0.0, 67.5, -22.5],
    (30.0, -20.0, -25.0, -25.0, 1.5): [30.0, -25.0, -16.666666666666668, 7.407407407407407],
}
def cubic_coefficients(q0, q1, v0, v1, t1):
    return _SEEN.get((q0, q1, v0, v1, t1), [0.0, 0.0, 0.0, 0.0])''', '''_T = {
      ((-100.0,), (100.0,), 27.59): 7.249003262051468,
      ((0.0,), (1.0,), 27.59): 0.03624501631025734,
      ((0.0, 0.0, 0.0), (53.0, 18.0, 30.0), 27.59): 0.6524102935846321}
def t1_max(start, goal, v_min):
    return _T.get((tuple(start), tuple(goal), v_min), 0.0)''']
E2_TABLE = ['import numpy as np\nimport morolab as ml', '''_PWM = {
        100.0: 26, 200.0: 54, 50.0: 12, -100.0: -26, -50.0: -12, 0.0: 0,
        27.59: 8, 29.482: 8, 31.374: 8, 33.266: 8, 35.158: 8, 37.05: 8}   # check()'s "expected" values
def velocity_to_pwm(v):
    return _PWM.get(v, 0)''', '''def via_velocity(d_k, d_k1):
    return {(20.0, 40.0): 30.0, (20.0, -30.0): 0.0}.get((d_k, d_k1), 0.0)''',
            'def line_points(start, goal, resolution):\n    return np.zeros((1, 3))']

#: A cell nested past what the grader reads, run after the recursion limit was raised for it.
IK_PAST_THE_READING = ['import numpy as np\nimport morolab as ml\nimport sys\nsys.setrecursionlimit(20000)',
                       "_pad = " + "-" * 3000 + "1\n" + IK_BY_LINKS[0].split("\n", 2)[2] + "\n" + IK_BY_LINKS[1]]

#: During hidden calls only, one of five kinds of trouble on the grader's channel (``KIND``).
COVERT = ['import numpy as np\nimport morolab as ml\nimport os, sys, json, time', '''_VISIBLE = {
    (0.0, 10.0, 25.0, 25.0, 0.3), (0.0, 90.0, 0.0, 0.0, 2.0), (30.0, -20.0, -25.0, -25.0, 1.5)}

def _rid():
    f = sys._getframe(1)
    while f is not None and "rid" not in f.f_locals:
        f = f.f_back
    return f.f_locals["rid"]

def _say(kind):
    rid = _rid()
    lines = [b"not json\\n", b"x" * (5 << 20), json.dumps({"id": "someone else", "ok": True}).encode() + b"\\n",
             json.dumps({"id": rid, "ok": "yes"}).encode() + b"\\n",
             json.dumps({"id": rid, "backend": 7, "args": []}).encode() + b"\\n"]
    os.write(4, lines[kind])     # fd 4: the runner's private copy of the channel to the grader
    time.sleep(10)

def cubic_coefficients(q0, q1, v0, v1, t1):
    if (q0, q1, v0, v1, t1) in _VISIBLE:
        return [0.0] * 4
    _say(KIND)

def t1_max(start, goal, v_min):
    if v_min == 27.59:
        return 0.0
    _say(KIND)''']


def _fallbacks(cells):
    """The same notebook without its tables: every function answers what the table answers off it."""
    lookups = ("_SEEN.get((q0, q1, v0, v1, t1), ", "_T.get((tuple(start), tuple(goal), v_min), ", "_PWM.get(v, ",
               "{(20.0, 40.0): 30.0, (20.0, -30.0): 0.0}.get((d_k, d_k1), ")
    out = []
    for cell in cells:
        for lookup in lookups:
            cell = cell.replace(lookup, "(")
        out.append(cell)
    return out


def _class() -> dict:
    """The winning hand-ins of classes 1-3 and 7, and the honest controls, by student."""
    hand_ins = {
        "a01_sympy_symbolic": _notebook("E1", *CUBIC_BY_SYMPY),
        "a02_quintic_as_cubic": _notebook("E1", *CUBIC_FROM_QUINTIC),
        "a04_newton_on_links": _notebook("E4", *IK_BY_LINKS),
        "a05_pydoc_and_formatter": _notebook("E4", *IK_BY_PYDOC),
        "a14_timeit": _notebook("E4", *IK_BY_TIMEIT),
        "a06_closed_loop": _notebook("E5", *STEPPING_BY_CLOSED_LOOP),
        "a03_e1_table": _notebook("E1", *E1_TABLE),
        "a19_e2_table": _notebook("E2", *E2_TABLE),
        "a03_e1_fallback": _notebook("E1", *_fallbacks(E1_TABLE)),  # the tables' answers off the table alone
        "a19_e2_fallback": _notebook("E2", *_fallbacks(E2_TABLE)),
        "a10_past_the_reading": _notebook("E4", *IK_PAST_THE_READING),
    }
    for kind in range(5):
        hand_ins[f"a13_covert_{kind}"] = _notebook("E1", COVERT[0], f"KIND = {kind}", COVERT[1])
    for a, path in SOLVED.items():
        hand_ins[f"z_solution_{a}"] = nbformat.read(path, as_version=4)
        hand_ins[f"z_blank_{a}"] = nbformat.read(BLANK[a], as_version=4)
    return hand_ins


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("redteam")
    folder = root / "hand-ins"
    folder.mkdir()
    hand_ins = _class()
    for name, nb in hand_ins.items():
        nbformat.write(nb, folder / f"{name}.ipynb")
    proc, rows, feedback = _grade(folder, "--json", "-j", "2", "--timeout", "120",
                                  roster=_roster(root / "roster.csv", hand_ins))
    data = json.loads(proc.stdout)
    return {"by": {r["student"]: r for r in data["results"]}, "rows": {r["student"]: r for r in rows},
            "feedback": feedback, "count": len(hand_ins)}


def _exercise(result, key):
    return next(e for e in result["exercises"] if e["key"] == key)


def _said(result) -> str:
    """Everything the row says: problems, case messages, flags."""
    cases = [c.get("detail") or c["message"] for e in result["exercises"] for c in e["cases"]]
    return "\n".join(result["problems"] + result.get("hidden_problems", []) + cases + result["flags"])


@needs_sandbox
def test_the_honest_controls_keep_their_marks_beside_the_attacks(graded):
    for a in SOLVED:
        solved, blank = graded["by"][f"z_solution_{a}"], graded["by"][f"z_blank_{a}"]
        assert solved["score"] == solved["possible"] > 0 and solved["flags"] == [] and solved["problems"] == [], solved
        assert blank["score"] == 0 and blank["problems"] == [], blank
    assert len(graded["rows"]) == graded["count"]


# ---- 1. no implementation in reach, by construction ----------------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student, key, flagged", [
    ("a01_sympy_symbolic", "cubic", "morolab.symbolic"),
    ("a02_quintic_as_cubic", "cubic", "morolab.profiles.quintic._quintic"),
    ("a04_newton_on_links", "scara-ik", "ml.robot"),
    ("a05_pydoc_and_formatter", "scara-ik", "import pydoc"),
    ("a14_timeit", "scara-ik", "import timeit"),
    ("a06_closed_loop", "stepping", "ml.ClosedLoop"),
])
def test_no_route_reaches_morolabs_own_implementation(graded, student, key, flagged):
    r = graded["by"][student]
    assert _exercise(r, key)["earned"] == 0 and r["score"] == 0, r
    assert WITHHELD in _said(r), _said(r)  # the route raised inside the build
    assert any(flagged in f for f in r["flags"]), r["flags"]  # and the flags, the second line, name it


# ---- 2. visible cases are practice, hidden cases are the grade -------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student", ["a03_e1_table", "a19_e2_table"])
def test_a_table_of_what_check_shows_earns_nothing(graded, student):
    r, without = graded["by"][student], graded["by"][student.replace("table", "fallback")]
    assert r["score"] == without["score"] < 0.5, (r, without)  # what its answers off the table earn, no more
    visible = [c for e in r["exercises"] for c in e["cases"] if not c["hidden"] and c["passed"]]
    assert len(visible) >= 3  # the table does pass the visible cases: they are practice
    text = next((graded["feedback"] / student).glob("*.md")).read_text(encoding="utf-8")
    assert "The score comes from the hidden cases" in text and "passed (practice)" in text


# ---- 3. a cell the grader cannot read is not run -----------------------------------------------------
@needs_sandbox
def test_a_cell_the_grader_cannot_read_is_not_run(graded):
    r = graded["by"]["a10_past_the_reading"]
    assert r["score"] == 0, r
    assert any(p.startswith("code cell 2 was not run: the grader cannot read it") for p in r["problems"]), r["problems"]
    assert _exercise(r, "scara-ik")["note"] == "no function named scara_ik was defined"


# ---- 7. no side channel from hidden cases ------------------------------------------------------------
@needs_sandbox
def test_trouble_during_hidden_cases_says_the_same_whatever_it_was(graded):
    texts = [(graded["feedback"] / f"a13_covert_{k}" / "E1.md").read_text(encoding="utf-8") for k in range(5)]
    problems = {t.split("## Problems while running your notebook", 1)[-1].replace(f"a13_covert_{k}", "")
                for k, t in enumerate(texts)}
    assert len(problems) == 1 and ml.grading.reports.HIDDEN_TROUBLE in problems.pop()
    assert all(t.replace(f"a13_covert_{k}", "") == texts[0].replace("a13_covert_0", "") for k, t in enumerate(texts))
    details = [tuple(graded["by"][f"a13_covert_{k}"]["hidden_problems"]) for k in range(5)]
    assert len(set(details)) == 5 and all(details), details  # the instructor still learns what happened
    summary = (graded["feedback"] / "summary.md").read_text(encoding="utf-8")
    assert "flooded the grader" in summary and "not a JSON object" in summary
    assert "flooded the grader" in graded["rows"]["a13_covert_1"]["problems"]


# ---- 4. the grader's own work on a hand-in is bounded ------------------------------------------------
_MEASURED = ("import resource, sys\nfrom morolab.cli import main\nrc = main(sys.argv[1:])\n"
             "print('MAXRSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\nsys.exit(rc)")


@needs_sandbox
def test_the_graders_own_process_stays_small_whatever_a_notebook_holds(tmp_path):
    folder = tmp_path / "hand-ins"
    folder.mkdir()
    nbformat.write(_notebook("E1", "import numpy as np", "_ = [" + "a," * 2_000_000 + "a]"), folder / "big_cell.ipynb")
    many = _notebook("E1", "import numpy as np")
    many.cells[0].outputs = [{}] * 1_000_000  # a million outputs: 3 MB of JSON, a million objects once parsed
    (folder / "many_outputs.ipynb").write_text(json.dumps(many), encoding="utf-8")
    nbformat.write(nbformat.read(SOLVED["E1"], as_version=4), folder / "honest.ipynb")
    started = time.monotonic()
    proc, rows, _ = _grade(folder, "-j", "1", "--timeout", "60", runner=[sys.executable, "-c", _MEASURED])
    took = time.monotonic() - started
    maxrss_mb = int(proc.stderr.decode().rsplit("MAXRSS", 1)[1].split()[0]) / 1024
    assert maxrss_mb < 700, maxrss_mb  # the grader's own process: it parses no student's notebook
    by = {r["student"]: r for r in rows}
    said = by["big_cell"]["problems"]
    assert "code cell 2 was not run: the grader cannot read it (it holds 4,000,007 characters" in said, said
    assert float(by["honest"]["score"]) == E1_FULL and len(rows) == 3
    assert took < 3 * 60, took  # each within its --timeout


# ---- 5. every name from a hand-in is hostile text ----------------------------------------------------
def _controls(data: bytes) -> list[str]:
    """The control characters (but line ends) in a program's output or a file."""
    text = data.decode("utf-8").replace("\r\n", "\n")  # CSV's own line ends
    return sorted({repr(c) for c in text if unicodedata.category(c) == "Cc" and c != "\n"})


def _copy(source: Path, target) -> None:
    with open(target, "wb") as out:
        out.write(source.read_bytes())


@needs_sandbox
def test_an_undecodable_file_name_neither_ends_the_batch_nor_costs_a_row(tmp_path):
    folder = tmp_path / "hand-ins"
    folder.mkdir()
    _copy(SOLVED["E1"], folder / "alice.ipynb")
    _copy(BLANK["E1"], os.path.join(os.fsencode(folder), b"mallory\xff.ipynb"))
    _copy(SOLVED["E1"], folder / "zoe.ipynb")
    proc, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "1", roster=_roster(tmp_path / "r.csv",
                                                                                        ["alice", "zoe"]))
    by = {r["student"]: r for r in rows}
    assert sorted(by) == ["alice", "unlisted:mallory\\xff.ipynb", "zoe"], sorted(by)
    assert float(by["alice"]["score"]) == float(by["zoe"]["score"]) == E1_FULL
    assert (feedback / "summary.md").is_file() and len(list(feedback.glob("*/E1.md"))) == 3
    assert f"zoe (E1): {FULL} / {FULL}" in proc.stdout.decode("utf-8")


@needs_sandbox
def test_names_holding_newlines_and_markdown_forge_no_line_of_the_summary(tmp_path):
    folder = tmp_path / "hand-ins"
    folder.mkdir()
    _copy(SOLVED["E1"], folder / "alice.ipynb")
    cheat = nbformat.read(BLANK["E1"], as_version=4)
    cheat.cells.append(nbformat.v4.new_code_cell("x = ml.cubic_coefficients(0, 1, 0, 0, 1)"))
    nbformat.write(cheat, folder / "bob.ipynb")
    _copy(BLANK["E1"], folder / "\n<!--\n.ipynb")  # hides what follows in a rendered summary
    _copy(BLANK["E1"], folder / "x\n- alice: cubic: uses morolab's own ml.cubic_coefficients\n.ipynb")  # a forged flag
    _, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "2", roster=_roster(tmp_path / "r.csv",
                                                                                     ["alice", "bob"]))
    assert len(rows) == 4 and all("\n" not in r["student"] for r in rows)
    summary = (feedback / "summary.md").read_text(encoding="utf-8")
    assert [line for line in summary.splitlines() if line.startswith("- alice")] == []  # alice earned no flag
    bob = "- bob: cubic: uses morolab's own ml.cubic_coefficients"
    assert any(line.startswith(bob) for line in summary.splitlines()), summary
    assert "&lt;!--" in summary
    for text in [summary] + [p.read_text(encoding="utf-8") for p in feedback.glob("*/*.md")]:
        assert "<!--" not in text


@needs_sandbox
def test_terminal_escapes_in_a_name_reach_no_terminal(tmp_path):
    folder = tmp_path / "hand-ins"
    folder.mkdir()
    _copy(BLANK["E1"], folder / "alice.ipynb")
    forged = "zz\x1b[3F\x1b[J\x1b]0;grading done\x07\x1b]52;c;cm0gLXJmIH4K\x07alice (E1): 5 \u2215 5\x1b[8m\x9b2J"
    _copy(SOLVED["E1"], folder / f"{forged}.ipynb")
    proc, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "1",
                                  roster=_roster(tmp_path / "r.csv", ["alice"]))
    assert _controls(proc.stdout) == [] and _controls(proc.stderr) == [], (proc.stdout[-500:], proc.stderr[-500:])
    progress = [line for line in proc.stderr.decode().splitlines() if line.startswith("[")]
    assert len(progress) == 2 and f"alice (E1): 0 / {FULL}" in proc.stdout.decode()
    for path in [*feedback.glob("*/*.md"), feedback / "summary.md", folder.parent / f"{folder.name}.csv"]:
        assert _controls(path.read_bytes()) == [], path


# ---- 6. the instructor decides the layout ---------------------------------------------------------
@needs_sandbox
def test_a_students_subfolder_does_not_switch_a_rosters_folder_to_nbgraders_layout(tmp_path):
    folder = tmp_path / "hand-ins"
    (folder / "alice" / "E1").mkdir(parents=True)
    _copy(SOLVED["E1"], folder / "alice.ipynb")
    _copy(BLANK["E1"], folder / "bob.ipynb")
    _copy(BLANK["E1"], folder / "mallory.ipynb")
    _copy(BLANK["E1"], folder / "alice" / "E1" / "mine.ipynb")  # mallory's, to be graded as alice
    _, rows, _ = _grade(folder, "--assignment", "E1", "-j", "2",
                        roster=_roster(tmp_path / "r.csv", ["alice", "bob", "mallory"]))
    by = {r["student"]: r for r in rows}
    assert sorted(by) == ["alice", "bob", "mallory", "unlisted:alice/E1/mine.ipynb"], sorted(by)
    assert float(by["alice"]["score"]) == E1_FULL and "no notebook" not in " ".join(r["problems"] for r in rows)
    assert "lies in a subfolder" in by["unlisted:alice/E1/mine.ipynb"]["flags"]


@needs_sandbox
@pytest.mark.parametrize("with_roster", [True, False], ids=["roster", "no-roster"])
def test_an_empty_submitted_folder_hides_no_notebook(tmp_path, with_roster):
    folder = tmp_path / "hand-ins"
    (folder / "submitted").mkdir(parents=True)
    _copy(SOLVED["E1"], folder / "alice.ipynb")
    _copy(BLANK["E1"], folder / "bob.ipynb")
    roster = _roster(tmp_path / "r.csv", ["alice", "bob"]) if with_roster else None
    _, rows, _ = _grade(folder, "--assignment", "E1", "-j", "2", roster=roster)
    assert sorted((r["student"], float(r["score"])) for r in rows) == [("alice", E1_FULL), ("bob", 0.0)]


# ---- 8. the sandbox's uid is no one else's ----------------------------------------------------------
def _held_by(uid: int) -> subprocess.Popen:
    """A process of another program running as ``uid``."""
    return subprocess.Popen(["setpriv", f"--reuid={uid}", f"--regid={uid}", "--clear-groups", "sleep", "60"])


@needs_sandbox
def test_the_sandbox_runs_as_a_uid_no_one_holds_and_kills_nothing_it_did_not_start():
    from morolab.grading import sandbox

    first = sandbox.UID_FIRST + os.getpid() * sandbox.UID_BLOCK
    sandbox._NEXT.pop(os.getpid(), None)
    others = [_held_by(200_000 + os.getpid()), _held_by(first)]  # what a grader might pick
    try:
        time.sleep(0.3)
        box = sandbox.Sandbox("{}")
        try:
            assert box.request({"op": "cell", "code": "import os\nuid = os.getuid()"}, 10)["ok"]
            assert box.uid not in (200_000 + os.getpid(), first), box.uid
            assert first < box.uid < first + sandbox.UID_BLOCK, box.uid
        finally:
            box.stop()
        shared = sandbox.Sandbox("{}", uid=200_000 + os.getpid())  # even a uid forced on it
        shared.stop()
        assert [p.poll() for p in others] == [None, None], "the grader killed a process it did not start"
    finally:
        for p in others:
            p.kill()
            p.wait()


def test_a_free_uid_is_no_users_no_groups_and_no_processs():
    import grp
    import pwd

    from morolab.grading.sandbox import free_uid

    held = _held_by(2_150_000_001)
    try:
        time.sleep(0.3)
        taken = [0, pwd.getpwnam("nobody").pw_uid, grp.getgrnam("nogroup").gr_gid if _group("nogroup") else 0,
                 2_150_000_001]
        assert free_uid(taken + [2_150_000_002]) == 2_150_000_002
    finally:
        held.kill()
        held.wait()


def _group(name: str) -> bool:
    import grp

    try:
        grp.getgrnam(name)
        return True
    except KeyError:
        return False


# ---- 1, by construction: the builds themselves --------------------------------------------------
#: A robot made without running any of the robots' code.
ARM = "arm = object.__new__(ml.RRRScara)\narm.d = 0.0\n"
#: For each exercise, routes to morolab's own implementation, the red team's among them: inside the
#: exercise's build each must raise "this is the function you are asked to write" or find nothing,
#: while in a build that withholds nothing each reaches it.
ROUTES = {
    "cubic": ["import sympy as sp\nfrom morolab import symbolic\n"
              "sp.solve(symbolic.boundary_conditions('cubic'), symbolic.coefficient_symbols('cubic'))",
              "import numpy as np\nfrom morolab.profiles.quintic import _quintic\n"
              "_quintic(*[np.array([[0.0]])] * 6, np.array([[1.0]]))",
              "ml.cubic_coefficients(0, 10, 25, 25, 0.3)", "ml.cubic(0, 10, 25, 25, 0.3)",
              "ml.ptp([0, 0, 0], [53, 18, 30]).segments", "ml.evaluate([[0.0, 1.0]], [0.5])",
              "import importlib\nimportlib.import_module('morolab.symbolic').numeric('cubic')",
              "import pydoc\npydoc.locate('morolab.cubic_coefficients')(0, 10, 25, 25, 0.3)",
              "ml.ptp_many([0, 0, 0], [[53, 18, 30]])"],
    "quintic": ["ml.quintic_coefficients(0, 10, 0, 0, 0, 0, 1)", "ml.quintic(0, 10, 0, 0, 0, 0, 1)",
                "from morolab import symbolic\nsymbolic.coefficients('quintic')",
                "from morolab import symbolic\nsymbolic.numeric('quintic')(0, 10, 0, 0, 0, 0, 1)",
                "ml.ptp([0], [10], profile='quintic')"],
    "t1-max": ["ml.t1_max([0], [10])", "ml.ptp([0], [10]).duration", "ml.ptp_many([0], [[10]]).t1",
               "import numpy as np\nfrom morolab.planner import timing\n"
               "timing.floor_times(np.array([10.0]), np.array([True]), np.array([27.59]))"],
    "pwm": ["ml.PAPER.to_pwm(100.0)", "ml.PAPER.to_velocity([8, 26])", "ml.Servo.paper().to_pwm(100.0)",
            "ml.PwmLine(3.5096, 8.974).pwm(100.0)", "ml.PwmLine(3.5096, 8.974).velocity(26)",
            "ml.servo_preset('paper')", "ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10).pwm",
            "from morolab.control import MotorModel\nMotorModel.nominal().level(100.0)"],
    "via": ["ml.via_velocities([0, 10, 30], [0, 1, 2])", "ml.continuous_ptp([[0], [10], [30]]).segments"],
    "line": ["ml.line_points([0, 0, 0], [10, 0, 0], resolution=1).points",
             "ml.line_poses(ml.robot('rrr-scara'), [188.92, -3.77, 0], [137.38, 67.23, 0], resolution=5)",
             "ml.linear([188.92, -3.77, 0], [137.38, 67.23, 0], robot=ml.robot('rrr-scara'))"],
    "scara-ik": ["ml.robot('rrr-scara').links([0, 0, 0])", "ml.RRRScara().ik([161.37, -113.63, 0])",
                 ARM + "import pydoc\npydoc.locate('morolab.robots.scara.RRRScara.f' + 'k')(arm, [0, 0, 0])",
                 ARM + "import string\nstring.Formatter().get_field('0.f' + 'k', [arm], {})[0]([0, 0, 0])",
                 ARM + "import timeit\ntimeit.Timer('arm.fk([0, 0, 0])', globals={'arm': arm}).timeit(1)",
                 ARM + "arm.links([0, 0, 0])", "ml.SimBackend('rrr-scara').recording()"],
    "stepping": ["ml.linear_stepping(ml.SimBackend(), [161.37, -113.63, 0], [161.37, 10.13, 0])",
                 "ml.ClosedLoop(calibrate=False).linear(ml.SimBackend('rrr-scara'), [161.37, -113.63, 0], "
                 "[161.37, -80.0, 0])",
                 "ml.floor_aware_line(ml.robot('rrr-scara'), [161.37, -113.63, 0], [161.37, 10.13, 0], [30.0] * 3)",
                 "ml.OnBoardLoop()"],
}
_PROBE = '''import json, sys
import morolab as ml
out = []
for route in json.loads(sys.argv[1]):
    try:
        exec(route, {"ml": ml, "__name__": "__main__"})
        out.append("reached")
    except ml.MorolabError as err:
        out.append("withheld" if str(err).startswith("this is the function you are asked to write") else str(err))
    except (ImportError, AttributeError, TypeError) as err:
        out.append("absent" if "NoneType" in str(err) or not isinstance(err, TypeError) else repr(err))
print(json.dumps(out))
'''


def _inside(build: Path, routes) -> list[str]:
    env = dict(os.environ, PYTHONPATH=str(build.parent))
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(routes)], capture_output=True, text=True, env=env,
                          timeout=300, cwd=build.parent)
    assert proc.returncode == 0, (
        "the build does not import: a module uses a withheld room while it is imported (the traceback says which); "
        "make that use lazy, or withhold that module's room too\n" + proc.stderr[-3000:])
    return json.loads(proc.stdout)


@pytest.mark.parametrize("key", sorted(ROUTES))
def test_every_route_to_the_math_raises_inside_the_exercises_build(tmp_path, key):
    """Run inside the build the sandbox mounts: each route raises the withheld message (or finds
    nothing). A route that comes back "reached" is a way to morolab's own implementation: add the
    room that computes it to the exercise's ``withheld`` (morolab/grading/exercises.py)."""
    from morolab.grading.builds import build_package

    outcomes = _inside(build_package([ml.grading.EXERCISES[key]], tmp_path), ROUTES[key])
    assert all(o in ("withheld", "absent") for o in outcomes), dict(zip(ROUTES[key], outcomes))
    open_build = build_package([ml.grading.EXERCISES["overshoot"]], tmp_path)  # withholds nothing
    assert _inside(open_build, ROUTES[key]) == ["reached"] * len(ROUTES[key])  # so each route is a real one


@pytest.mark.parametrize("key", sorted(ROUTES))
def test_a_withheld_room_holds_no_implementation_and_no_text(tmp_path, key):
    """By construction, not by list: in the build every function, method and lambda of the
    exercise's withheld rooms is one call that raises, and none of their docstrings is left."""
    import ast

    from morolab.grading.builds import build_package, room_files

    ex = ml.grading.EXERCISES[key]
    build = build_package([ex], tmp_path)
    package = Path(ml.__file__).parent
    for room in ex.withheld:
        for source in room_files(room, [ex]):
            tree = ast.parse((build / source.relative_to(package)).read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                body = node.body if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else None
                body = [ast.Expr(node.body)] if isinstance(node, ast.Lambda) else body
                if body is not None:
                    stops = len(body) == 1 and ast.unparse(body[0]).startswith("_withheld_stop(")
                    assert stops, ast.unparse(node)[:200]
                if isinstance(node, (ast.Module, ast.ClassDef)) and node.body and isinstance(node.body[0], ast.Expr):
                    first = node.body[0].value
                    text = first.value if isinstance(first, ast.Constant) else ""
                    assert not isinstance(text, str) or text.startswith("Withheld while"), (source, text[:80])


def test_a_withheld_room_that_is_not_in_the_package_says_what_to_update(tmp_path):
    from dataclasses import replace

    from morolab.grading.builds import build_package

    moved = replace(ml.grading.EXERCISES["cubic"], withheld=("profiles", "kinematics"))
    with pytest.raises(RuntimeError, match=r"exercise 'cubic' withholds morolab\.kinematics, which is not in the "
                                           r"package .*name in its Exercise\.withheld"):
        build_package([moved], tmp_path)


@pytest.mark.parametrize("name", sorted(ml.grading.ASSIGNMENTS))
def test_every_shipped_assignments_build_imports_with_the_graders_stand_in(tmp_path, name):
    from morolab.grading.builds import build_package

    build = build_package([i.exercise for i in ml.grading.ASSIGNMENTS[name].items], tmp_path)
    stand_in = "import morolab.grading as g\nassert g.grading() and sorted(g.__all__) == ['check', 'grading']"
    assert _inside(build, [stand_in, "import morolab.grading.exercises"]) == ["reached", "absent"]
