"""The exercise red team's winning attacks, each a real hand-in graded by ``morolab grade``, and
the principle each broke (the in-process rules every exercise keeps: tests/test_exercise_rules.py):

1. no degenerate answer earns points: a constant, a zero or an input echoed back fails every
   hidden category (E1's [|v0|, 0], E2's via 0, E3's [|a0|, 0], E7's t1,max alone, E8's [5, 0, 0],
   E11's 256; E5 stepping at twice the floor PWM);
2. the grade is no lottery: an answer without one rule fails that rule's category at every seed
   (E4 without the m3 wrap at seeds 1, 2, 3 and 38; E2 without the floor of 8 at seeds 1 and 4);
3. every rule a prompt states has a visible case and a hidden category (E1's vertex against the
   ends, E3's end t1 and zeros outside the move, E9's passed-over points, E2's 0 for 0, E4's
   branch); a whole PWM held in a float is a whole number, as E5's send takes it;
4. hand-given points are never silently mis-assigned: every bad manual file is refused with one
   line before anything is graded, and a gradebook's points reach the hand-in of their nbgrader
   folder;
5. a word answer left as the stub is not answered, and one written below its cell is found and
   flagged;
6. the table ``morolab grade`` prints counts a partly passed case as partly passed.
"""

import csv
import json
import os
import shutil
import sys
from pathlib import Path

import nbformat
import pytest

from test_grading_exercises import ROOT, _morolab, _rows, _with, needs_sandbox

SOLUTION = {p.name.split("_")[0]: p for p in (ROOT / "solutions").glob("E*.ipynb")}

#: The solution's IK up to its angles (E4), which the red team's IK answers share.
IK = '''def scara_ik(x, y, rot_z):
    xw, yw = x - A, y
    r2 = xw**2 + yw**2
    theta2 = np.arccos(np.clip((r2 - B**2 - C**2) / (2 * B * C), -1.0, 1.0))
    gamma = np.arccos(np.clip((r2 + B**2 - C**2) / (2 * B * np.sqrt(r2)), -1.0, 1.0))
    theta1 = np.arctan2(yw, xw) - gamma
    theta3 = theta1 + theta2 - np.radians(rot_z)
'''

#: The red team's answers (their hand-ins' replaced cells), by name: the set and its functions.
ATTACKS = {
    "e1_copies_v0": ("E1", {"cubic_peak": "def cubic_peak(q0, q1, v0, v1, t1):\n    return [abs(v0), 0.0]\n"}),
    "e1_vertex_always": ("E1", {"cubic_peak": '''def cubic_peak(q0, q1, v0, v1, t1):
    c0, c1, c2, c3 = cubic_coefficients(q0, q1, v0, v1, t1)
    speed = lambda t: abs(c1 + 2 * c2 * t + 3 * c3 * t**2)
    if c3 != 0 and 0 < -c2 / (3 * c3) < t1:
        return [float(speed(-c2 / (3 * c3))), float(-c2 / (3 * c3))]
    return [float(speed(0.0)), 0.0] if speed(0.0) >= speed(t1) else [float(speed(t1)), float(t1)]
'''}),
    "e2_via_zero": ("E2", {"via_velocity": "def via_velocity(d_k, d_k1):\n    return 0.0\n"}),
    "e2_pwm_zero_not_zero": ("E2", {"velocity_to_pwm": '''def velocity_to_pwm(v):
    slope, intercept, v_min = SERVO["slope"], SERVO["intercept"], SERVO["v_min"]
    pwm = max(int(np.floor(max((abs(v) - intercept) / slope, 0.0) + 0.5)), 8)
    return pwm if v > 0 else -pwm
'''}),
    "e2_pwm_whole_float": ("E2", {"velocity_to_pwm": '''def velocity_to_pwm(v):
    slope, intercept, v_min = SERVO["slope"], SERVO["intercept"], SERVO["v_min"]
    if v == 0:
        return 0
    pwm = np.floor(max((abs(v) - intercept) / slope, 0.0) + 0.5)
    if abs(v) >= v_min:
        pwm = max(pwm, 8)
    return np.sign(v) * pwm
'''}),
    "e3_copies_a0": ("E3", {"quintic_peak_acceleration": "def quintic_peak_acceleration(q0_, q1_, v0_, v1_, a0_, a1_, "
                                                         "t1_):\n    return [abs(a0_), 0.0]\n"}),
    "e3_forgets_t1": ("E3", {"quintic_peak_acceleration": '''def quintic_peak_acceleration(q0_, q1_, v0_, v1_, a0_, a1_, t1_):
    c = quintic_coefficients(q0_, q1_, v0_, v1_, a0_, a1_, t1_)
    acceleration = np.polynomial.Polynomial(c).deriv(2)
    jerk = acceleration.deriv().trim()
    times = [0.0] + [r.real for r in np.atleast_1d(jerk.roots()) if abs(r.imag) < 1e-9 and 0 < r.real < t1_]
    sizes = [abs(acceleration(t)) for t in times]
    i = int(np.argmax(sizes))
    return [float(sizes[i]), float(times[i])]
'''}),
    "e3_zeros_outside": ("E3", {"quintic_peak_acceleration": '''def quintic_peak_acceleration(q0_, q1_, v0_, v1_, a0_, a1_, t1_):
    c = quintic_coefficients(q0_, q1_, v0_, v1_, a0_, a1_, t1_)
    acceleration = np.polynomial.Polynomial(c).deriv(2)
    jerk = acceleration.deriv().trim()
    times = [0.0, t1_] + [r.real for r in np.atleast_1d(jerk.roots()) if abs(r.imag) < 1e-9]
    sizes = [abs(acceleration(t)) for t in times]
    i = int(np.argmax(sizes))
    return [float(sizes[i]), float(times[i])]
'''}),
    "e4_m2_minus_a_turn": ("E4", {"scara_ik": IK + """    wrap = lambda deg: (deg + 180.0) % 360.0 - 180.0
    return [wrap(-np.degrees(theta1)), np.degrees(theta2) - 360.0, wrap(np.degrees(theta3))]
"""}),
    "e7_t1_max_only": ("E7", {"t1_for_peak": '''def t1_for_peak(start, goal, v_peak, profile):
    distance = np.abs(np.asarray(goal, dtype=float) - np.asarray(start, dtype=float))
    return float(distance[distance >= 1.0].min() / V_MIN)
'''}),
    "e8_constant": ("E8", {"read_schedule": "def read_schedule(t1, times, planned, commanded):\n    return [5, 0.0, 0]\n"}),
    "e8_degree_only": ("E8", {"read_schedule": '''def read_schedule(t1, times, planned, commanded):
    s = np.asarray(times) / t1
    fit = np.polynomial.Polynomial.fit(s, planned, 2)
    return [3 if np.abs(fit(s) - np.asarray(planned)).max() <= 1e-6 * np.abs(planned).max() else 5, 0.0, 0]
'''}),
    "e9_no_passed_over": ("E9", {"sync_v_min": '''def sync_v_min(start, goal, v_limit, resolution):
    path, poses = ml.line_poses(ROBOT, start, goal, resolution=resolution)
    q = ROBOT.ik_path(poses)
    at, ratios = q[0].copy(), []
    for point in q[1:]:
        step = np.abs(point - at)
        moving = step >= 1.0
        ratios.append(step[moving].min() / step[moving].max())
        at = np.where(moving, point, at)
    return float(v_limit * min(ratios))
'''}),
    "e11_constant_256": ("E11", {"trusted_from": "def trusted_from(pwm, velocity, tolerance):\n    return 256\n"}),
}

#: E5's solution stepping at twice the floor PWM: the red team's fast probe.
E5_FAST = nbformat.reads(nbformat.writes(nbformat.read(SOLUTION["E5"], as_version=4)), as_version=4)
for _cell in E5_FAST.cells:
    if _cell.source.startswith("def stepping_line("):
        _cell.source = _cell.source.replace("floor = np.asarray(floor_pwm)", "floor = np.asarray(floor_pwm) * 2")


def _e6(*below: str) -> nbformat.NotebookNode:
    """E6's student copy, its answer cell left as handed out, with markdown cells written below it."""
    nb = nbformat.read(ROOT / "exercises" / "E6_overshoot.ipynb", as_version=4)
    at = next(i for i, c in enumerate(nb.cells) if c.metadata.get("morolab", {}).get("answer") == "overshoot")
    nb.cells[at + 1:at + 1] = [nbformat.v4.new_markdown_cell(text) for text in below]
    return nb


@pytest.fixture(scope="module")
def attacked(tmp_path_factory):
    """Every attack of classes 1, 3, 5 and 6 graded in one batch (seed 1, as the red team graded)."""
    folder = tmp_path_factory.mktemp("attacks") / "hand-ins"
    folder.mkdir()
    for name, (set_name, functions) in ATTACKS.items():
        nbformat.write(_with(SOLUTION[set_name], **functions), folder / f"{name}.ipynb")
    nbformat.write(E5_FAST, folder / "e5_twice_the_floor.ipynb")
    nbformat.write(_e6(), folder / "e6_left_as_stub.ipynb")
    nbformat.write(_e6("It coasts on after PWM 0, the faster the further; close the loop."), folder / "e6_below.ipynb")
    proc = _morolab("grade", folder, "--csv", folder.parent / "grades.csv", "--feedback", folder.parent / "feedback",
                    "--json", "--seed", "1", "--quiet", "-j", "2", timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = _morolab("grade", folder / "e8_degree_only.ipynb", "--seed", "1", "--quiet", timeout=600)
    assert table.returncode == 0, table.stderr[-3000:]
    by = {r["student"]: r for r in json.loads(proc.stdout)["results"]}
    return by, folder.parent, table.stdout


def _exercise(result: dict, key: str) -> dict:
    return next(e for e in result["exercises"] if e["key"] == key)


def _failed(result: dict, key: str) -> set:
    return {c["name"] for c in _exercise(result, key)["cases"] if not c["passed"]}


@needs_sandbox
@pytest.mark.parametrize("student, key, others", [
    ("e1_copies_v0", "cubic-peak", 5.0), ("e2_via_zero", "via", 4.0), ("e3_copies_a0", "quintic-acceleration", 4.0),
    ("e7_t1_max_only", "t1-for-peak", 2.0), ("e8_constant", "read-schedule", 0.0),
    ("e11_constant_256", "trusted-from", 2.0), ("e4_m2_minus_a_turn", "scara-ik", 0.0),
    ("e5_twice_the_floor", "stepping", 0.0),
])
def test_a_degenerate_answer_earns_nothing(attacked, student, key, others):
    """E1 [|v0|, 0] earned 0.4/2 ("peaks at an end" drew the peak at v0 only), E2's via 0 0.333/1,
    E3 [|a0|, 0] 0.4/2, E7's t1,max alone 1/3, E8's [5, 0, 0] 0.444/4 (its quintic and rest-to-rest
    categories fixed what it says), E11's 256 0.75/3; E4's m2 a turn below the branch 3/3; E5 at
    twice the floor PWM 92-98% of its hidden lines."""
    by, _, _ = attacked
    result = by[student]
    exercise = _exercise(result, key)
    assert exercise["earned"] == 0.0, exercise
    assert all(not c["passed"] and not c.get("score") for c in exercise["cases"] if c["hidden"]), exercise["cases"]
    assert result["score"] == others, result  # the set's other exercises, the solution's, earn their points


@needs_sandbox
@pytest.mark.parametrize("student, key, category, visible", [
    ("e1_vertex_always", "cubic-peak", "moves with equal end speeds",
     "both ends faster than the mean: the vertex inside the move is the slowest point, the start the fastest"),
    ("e3_forgets_t1", "quintic-acceleration", "largest at an end of the move",
     "an end acceleration of -500 °/s² is the largest: at t = t1"),
    ("e3_zeros_outside", "quintic-acceleration", "moves whose jerk is zero outside the move",
     "the jerk is zero before the move starts too, where |a| would be larger than in the move: not a time of the "
     "move"),
    ("e9_no_passed_over", "sync-v-min", "fine resolutions near 1 mm",
     "a line at 1 mm, along which some points turn no joint a whole degree: passed over"),
    ("e2_pwm_zero_not_zero", "pwm", "standing still among moving speeds", "standing still is PWM 0"),
])
def test_an_answer_that_breaks_a_stated_rule_fails_its_visible_case_and_its_category(attacked, student, key,
                                                                                        category, visible):
    """check() passed each of these (E1 4/4, E3 3/3, E9 5/5) or the grade did (E2's -8 for a
    speed of 0, 2/2): no visible case or no hidden category had the rule."""
    by, folder, _ = attacked
    failed = _failed(by[student], key)
    assert {category, visible} <= failed, failed
    assert 0 < _exercise(by[student], key)["earned"] < _exercise(by[student], key)["points"]
    text = next((folder / "feedback" / student).glob("*.md")).read_text(encoding="utf-8")
    assert f"- FAILED: {category} (the visible case '" in text, text


@needs_sandbox
def test_a_whole_pwm_in_a_float_is_a_whole_number(attacked):
    """26.0 as a numpy float scored 0/2 ("an int"), while E5's send takes 26.0."""
    by, _, _ = attacked
    assert _exercise(by["e2_pwm_whole_float"], "pwm")["earned"] == 2.0


@needs_sandbox
def test_a_word_answer_left_as_the_stub_is_not_answered_and_one_below_its_cell_is_found(attacked):
    """The red team's E6 quoted "YOUR ANSWER HERE" as the answer and never read the one below it."""
    by, folder, _ = attacked
    stub, below = by["e6_left_as_stub"], by["e6_below"]
    assert stub["answers"]["overshoot"] == "" and stub["problems"] == [
        "overshoot: not answered: the answer cell still reads YOUR ANSWER HERE"]
    text = (folder / "feedback" / "e6_left_as_stub" / "E6.md").read_text(encoding="utf-8")
    assert "(no answer found)" in text and "YOUR ANSWER HERE" not in text.split("Your answer:")[1].split("##")[0]
    assert below["answers"]["overshoot"].startswith("It coasts on after PWM 0") and below["problems"] == []
    assert "overshoot: the answer cell still reads YOUR ANSWER HERE: the answer was taken from the cell below it" in \
        below["flags"]
    rows = {r["student"]: r for r in csv.DictReader((folder / "grades.csv").open(encoding="utf-8"))}
    assert "not answered" in rows["e6_left_as_stub"]["problems"] and "cell below" in rows["e6_below"]["flags"]


@needs_sandbox
def test_the_printed_table_counts_a_partly_passed_case_as_partly_passed(attacked):
    """E8's printed line said "10 of 10 cases failed" while 0.444 was earned."""
    _, _, table = attacked
    line = next(line for line in table.splitlines() if "Which profile, boundary speed and k" in line)
    assert "partly passed" in line and "10 of 10 cases failed" not in line, line


# ---- 2. the grade is no lottery ------------------------------------------------------------------
NO_WRAP = IK + """    return [-np.degrees(theta1), np.degrees(theta2), np.degrees(theta3)]
"""
NO_FLOOR = '''def velocity_to_pwm(v):
    slope, intercept = SERVO["slope"], SERVO["intercept"]
    if v == 0:
        return 0
    pwm = int(np.floor(max((abs(v) - intercept) / slope, 0.0) + 0.5))
    return pwm if v > 0 else -pwm
'''


@needs_sandbox
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 38])
def test_an_answer_without_one_rule_fails_that_rules_category_at_every_seed(tmp_path, seed):
    """E4 right but for the m3 wrap scored 0/3 at seeds 1-3 and 3/3 at 38; E2 right but for the
    floor of 8 2/2 at seed 1 and 0/2 at seed 4."""
    folder = tmp_path / "hand-ins"
    folder.mkdir()
    nbformat.write(_with(SOLUTION["E4"], scara_ik=NO_WRAP), folder / "no_wrap.ipynb")
    nbformat.write(_with(SOLUTION["E2"], velocity_to_pwm=NO_FLOOR), folder / "no_floor.ipynb")
    proc = _morolab("grade", folder, "--json", "--seed", seed, "--quiet", "-j", "2", timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    by = {r["student"]: r for r in json.loads(proc.stdout)["results"]}
    assert "poses where m3 wraps" in _failed(by["no_wrap"], "scara-ik")
    assert _exercise(by["no_wrap"], "scara-ik")["earned"] <= 3.0 * 3 / 4
    assert "speeds near v_min and faster, either way" in _failed(by["no_floor"], "pwm")
    assert _exercise(by["no_floor"], "pwm")["earned"] <= 2.0 * 4 / 5


# ---- 4. hand-given points ---------------------------------------------------------------------------
PS4 = 'name = "ps4"\n[[exercise]]\nkey = "overshoot"\n'


@needs_sandbox
@pytest.mark.parametrize("content, assignment, said", [
    (b"student,overshoot,overshoot\nalice,3,1\nbob,2,2\n", None, "has the column 'overshoot' twice"),
    (b"student,assignment,overshoot\nalice,,1\nalice,E6,3\nbob,E6,2\n", None,
     "rows 2 and 3 both give alice's E6 points"),
    (b"student,overshoot,comment\nalice,2,good, but the remedy is missing\nbob,2,ok\n", None,
     "row 2 has 4 fields but the header 3"),
    (b"student,overshoot,comment\nalice,2,ok\nbob,2,good, but 1 point off for the remedy\n", None,
     "row 3 has 4 fields but the header 3"),
    (b"student,overshoot\n", None, "has a header but no rows"),
    ("student,overshoot,comment\r\nalice,2,tr\u00e8s bien\r\nbob,1,\r\n".encode("latin-1"), None,
     "is not UTF-8 text (byte 38 is not): save it as UTF-8"),
    ("student,overshoot\r\nalice,2\r\nbob,1\r\n".encode("utf-16"), None, "is UTF-16 text: save it as UTF-8"),
    (b"student,assignment,overshoot\nalice,E6,2\nbob,E6,1\n", PS4,
     "row 2 gives alice points for the assignment E6, but alice's hand-in is graded as ps4"),
])
def test_a_manual_file_that_would_misplace_points_is_refused_before_grading(tmp_path, content, assignment, said):
    """The red team's files: a column twice and a student under a blank and a named assignment
    were taken silently (the last column, the named row), a field more than the header gave a
    traceback or cut a comment, a header alone and an assignment other than the graded one gave
    false messages, a latin-1 or UTF-16 file a codec's error."""
    folder = tmp_path / "hand-ins"
    folder.mkdir()
    for student in ("alice", "bob"):
        shutil.copy(SOLUTION["E6"], folder / f"{student}_E6.ipynb")
    roster = tmp_path / "roster.csv"
    roster.write_text("student,notebook\nalice,alice_E6.ipynb\nbob,bob_E6.ipynb\n", encoding="utf-8")
    scores = tmp_path / "scores.csv"
    scores.write_bytes(content)
    args = []
    if assignment:
        (tmp_path / "ps4.toml").write_text(assignment, encoding="utf-8")
        args = ["--assignment", tmp_path / "ps4.toml"]
    out = tmp_path / "grades.csv"
    proc = _morolab("grade", folder, "--roster", roster, "--csv", out, "--manual", scores, "--quiet", *args,
                    timeout=300)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(proc.stderr.strip().splitlines()) == 1 and said in proc.stderr, proc.stderr
    assert not out.exists()  # nothing graded or written


@needs_sandbox
def test_a_gradebooks_points_reach_the_hand_ins_of_its_renamed_assignment(tmp_path, monkeypatch):
    """The instructor's nbgrader assignment was called week4 and held E6's notebook: the
    formgrader's points were dropped ("not graded yet") with exit status 0."""
    api = pytest.importorskip("nbgrader.api", reason="nbgrader is not installed (it is in the test extra)")
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")  # its alembic
    course = tmp_path / "course"
    given = {"alice": 2.0, "bob": 3.0}
    for student in given:
        (course / "submitted" / student / "week4").mkdir(parents=True)
        shutil.copy(SOLUTION["E6"], course / "submitted" / student / "week4" / "E6_overshoot.ipynb")
    with api.Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        gb.add_assignment("week4")
        gb.add_notebook("E6_overshoot", "week4")
        gb.add_grade_cell("answer-overshoot", "E6_overshoot", "week4", max_score=3, cell_type="markdown")
        for student, points in given.items():
            gb.add_student(student)
            gb.add_submission("week4", student)
            gb.find_grade("answer-overshoot", "E6_overshoot", "week4", student).manual_score = points
        gb.db.commit()
    out = tmp_path / "grades.csv"
    proc = _morolab("grade", course, "--csv", out, "--manual", course / "gradebook.db", "--quiet", timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = _rows(out)
    assert {s: (rows[s]["assignment"], rows[s]["overshoot"], rows[s]["score"]) for s in given} == {
        "alice": ("E6", "2.0", "2.0"), "bob": ("E6", "3.0", "3.0")}
