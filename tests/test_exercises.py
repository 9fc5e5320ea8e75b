"""Exercises that teach and grade fairly, checked in the students' own ``check()`` and in the
grader's parts without a sandbox: every rule a prompt states has a visible case, and an answer
that breaks one rule fails the visible case of that rule; hidden cases come in named categories;
criteria, rubrics and variants as an assignment file states them; hand-given points read and
refused as they should be. (Graded through the sandbox: tests/test_grading_exercises.py.)"""

import json
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest

import morolab as ml
from exercise_answers import BREAKS_ONE_RULE, RIGHT, first_stepping_attempt
from morolab.grading import ASSIGNMENTS, EXERCISES, load_assignment
from morolab.grading.assignments import Assignment
from morolab.grading.manual import apply_manual, check_manual, read_manual
from morolab.grading.reports import csv_row, feedback_text
from morolab.grading.reading import checks, read_notebook
from morolab.grading.variants import parameter_source, run_with_parameters, student_params

ROOT = Path(__file__).resolve().parents[1]
V_MIN, VB = ml.PAPER.v_min, ml.PAPER.v_min - ml.BOUNDARY_MARGIN


# ---- every rule has a visible case (tests/test_exercise_rules.py: and a hidden category) -------
def test_the_students_check_names_the_hidden_categories_and_runs_none():
    report = ml.grading.check("t1-max", lambda start, goal, v_min: 0.0)
    assert not any(c.hidden for c in report.cases)
    for category in ("joints moving backwards count by their distance", "a joint that moves less than 1° is left out"):
        assert category in report.note


def _t1_right(start, goal, v_min):
    d = np.abs(np.subtract(goal, start, dtype=float))
    return float(d[d >= 1.0].min() / v_min)


def _failed_rules(key, function, parameters=None) -> set[str]:
    ex = EXERCISES[key]
    report = ml.grading.check(key, function, parameters)
    rules = {c.name: c.rule for c in ex.cases}
    return {rules[c.name] for c in report.cases if not c.passed}


def test_a_t1_max_without_abs_and_the_one_degree_rule_fails_visible_checks():
    """The issue's example: such an answer used to score 2/2 in check() and 0.857/2 when graded."""

    def naive(start, goal, v_min):
        return float(min(np.subtract(goal, start)) / v_min)

    assert {"backwards", "less than 1°"} <= _failed_rules("t1-max", naive)
    assert _failed_rules("t1-max", _t1_right) == set()

    def abs_only(start, goal, v_min):
        return float(np.abs(np.subtract(goal, start)).min() / v_min)

    assert _failed_rules("t1-max", abs_only) == {"less than 1°"}


@pytest.mark.parametrize("key, answer, parameters, rule", BREAKS_ONE_RULE,
                         ids=[f"{k}-{r}-{i}" for i, (k, _, _, r) in enumerate(BREAKS_ONE_RULE)])
def test_an_answer_that_breaks_one_rule_fails_the_visible_case_of_that_rule(key, answer, parameters, rule):
    assert rule in _failed_rules(key, answer, parameters)


@pytest.mark.parametrize("key", sorted(RIGHT))
def test_the_right_answers_pass_every_visible_case(key):
    answer, parameters = RIGHT[key]
    assert _failed_rules(key, answer, parameters) == set(), key


def test_the_schedules_to_read_are_each_explained_by_one_k():
    from morolab.grading.sets_design import _explained_by_one_k

    choices = [(0.0, 10.0, "cubic", 25.0, 10, 0.3), (0.0, 40.0, "quintic", 22.0, 7, 1.2),
               (10.0, 70.0, "cubic", 0.0, 12, 2.0), (30.0, -20.0, "quintic", 15.0, 5, 1.5),
               (0.0, 30.0, "cubic", 25.0, 16, 1.05)]
    assert all(_explained_by_one_k(*c) for c in choices)


# ---- criteria: E5 judged on three, each against the reference ----------------------------------
def test_a_first_stepping_attempt_earns_part_of_each_criterion_it_nearly_meets():
    report = ml.grading.check("stepping", first_stepping_attempt())
    (case,) = report.cases
    assert 0 < report.earned < report.points and 0 < case.score < 1
    said = re.search(r"first attempt that stops\s+every joint when the longest arrives earns about ([\d.]+) of 4",
                     (ROOT / "README.md").read_text())
    assert said and round(report.earned, 1) == float(said.group(1))  # the README's figure (the paper's line, seed 0)
    assert [p["criterion"] for p in case.parts] == ["final error", "line deviation", "stops"]
    assert all(0 < p["score"] < 1 for p in case.parts), case.parts
    assert "full marks up to" in case.parts[1]["message"]  # the final error and stops: capped by the line


def test_a_stepping_line_that_never_moves_earns_no_criterion():
    report = ml.grading.check("stepping", lambda backend, targets, floor_pwm, lead: backend.wait(0.5))
    assert report.earned == 0 and all(p["score"] == 0 for p in report.cases[0].parts)
    assert "of the way along the line" in report.cases[0].parts[1]["message"]


def test_an_assignment_states_criteria_weights_and_they_change_the_score():
    spec = {"name": "E5w", "exercise": [{"key": "stepping", "criteria": {"final error": 0, "stops": 3}}]}
    a = Assignment.from_dict(spec)
    assert a.items[0].criteria_weights == {"final error": 0.0, "line deviation": 1.0, "stops": 3.0}
    assert load_assignment("E5").items[0].criteria_weights == {"final error": 2.0, "line deviation": 1.0, "stops": 1.0}
    for bad, said in (({"final errors": 1}, "has no criterion 'final errors'"), ({"stops": -1}, "a number >= 0"),
                      ({"final error": 0, "line deviation": 0, "stops": 0}, "at least one criterion")):
        with pytest.raises(ml.InvalidInputError, match=said):
            Assignment.from_dict({"name": "x", "exercise": [{"key": "stepping", "criteria": bad}]})
    with pytest.raises(ml.InvalidInputError, match="not judged on criteria"):
        Assignment.from_dict({"name": "x", "exercise": [{"key": "cubic", "criteria": {"x": 1}}]})


# ---- rubrics and hand-given points -------------------------------------------------------------
def test_a_rubric_is_checked_and_shown_with_the_points_given():
    rubric = [{"points": 2, "for": "the lags"}, {"points": 1, "for": "a remedy"}]
    a = Assignment.from_dict({"name": "ps", "exercise": [{"key": "overshoot", "rubric": rubric}]})
    assert a.items[0].rubric == ((2.0, "the lags"), (1.0, "a remedy"))
    for bad, said in (([{"points": 1, "for": "x"}], "add up to 1, but the exercise is worth 3"),
                      ([{"points": 3}], r"needs points \(a number\) and for"), ("two lags", "a rubric is a list")):
        with pytest.raises(ml.InvalidInputError, match=said):
            Assignment.from_dict({"name": "ps", "exercise": [{"key": "overshoot", "rubric": bad}]})
    with pytest.raises(ml.InvalidInputError, match="a rubric is for a manual exercise"):
        Assignment.from_dict({"name": "ps", "exercise": [{"key": "cubic", "rubric": rubric}]})
    assert sum(p for p, _ in ASSIGNMENTS["E6"].items[0].rubric) == EXERCISES["overshoot"].points


def _e6_result(student="s1"):
    return {"student": student, "assignment": "E6", "notebook": "E6.ipynb", "score": 0.0, "possible": 0.0,
            "manual": 3.0, "manual_earned": None, "problems": [], "flags": [], "answers": {"overshoot": "It coasts."},
            "exercises": [{"key": "overshoot", "title": "Why", "points": 3.0, "earned": 0.0, "kind": "manual",
                           "cases": [], "note": "graded by hand", "rubric": [[1.0, "the lags"], [2.0, "a remedy"]]}]}


def test_hand_given_points_go_into_the_csv_row_and_the_feedback(tmp_path):
    scores = tmp_path / "scores.csv"
    scores.write_text("student,overshoot,comment\ns1,2.5,Name the second lag too.\n", encoding="utf-8")
    before = _e6_result()
    header = ["overshoot"]
    assert csv_row(before, header)[2:6] == [0.0, 3.0, "", ""]  # score, possible, overshoot (to grade), manual_points
    placed = check_manual(scores, read_manual(scores), {("s1", "E6"): ASSIGNMENTS["E6"]})
    assert list(placed) == [("s1", "E6")]
    apply_manual([before], placed)
    assert csv_row(before, header)[2:6] == [2.5, 3.0, 2.5, 2.5]
    text = feedback_text(before)
    assert "Score: **2.5 / 3** (2.5 of 3 given by hand)" in text and "2.5 / 3, graded by hand" in text
    assert "- 1 point for the lags" in text and "- 2 points for a remedy" in text
    assert "Your instructor's comment: Name the second lag too." in text and "> It coasts." in text


@pytest.mark.parametrize("content, said", [
    ("name,overshoot\ns1,1\n", "needs a column 'student'"),
    ("student,overshot\ns1,1\n", "has a column 'overshot', which is no exercise"),
    ("student,cubic\ns1,1\n", "'cubic', which is graded by its cases, not by hand"),
    ("student,overshoot\ns1,lots\n", "row 2 gives overshoot 'lots': give a number"),
    ("student,overshoot\ns1,nan\n", "give a number of points"),
    ("student,overshoot\ns1,4\n", "row 2 gives s1 4 points for overshoot, which is worth 3"),
    ("student,overshoot\ns1,-1\n", "gives s1 -1 points for overshoot"),
    ("student,overshoot\nzed,1\n", "zed has no hand-in among these notebooks"),
    ("student,overshoot\ns1,1\ns1,2\n", "gives s1 twice"),
])
def test_a_bad_manual_file_is_refused_with_one_line(tmp_path, content, said):
    scores = tmp_path / "scores.csv"
    scores.write_text(content, encoding="utf-8")
    with pytest.raises(ml.InvalidInputError, match=said) as err:
        check_manual(scores, read_manual(scores), {("s1", "E6"): ASSIGNMENTS["E6"]})
    assert "\n" not in str(err.value) and str(err.value).startswith("the manual scores scores.csv:")


PS4 = Assignment.from_dict({"name": "ps4", "exercise": ["overshoot"]})


@pytest.mark.parametrize("content, graded, said", [
    (b"student,overshoot,overshoot\ns1,3,1\n", None, "has the column 'overshoot' twice (columns 2 and 3): keep one"),
    (b"student,assignment,overshoot\ns1,,1\ns1,E6,3\n", None, "rows 2 and 3 both give s1's E6 points"),
    (b"student,overshoot,comment\ns1,2,good, but the remedy is missing\n", None,
     "row 2 has 4 fields but the header 3: a comma inside a comment? Put the comment in double quotes"),
    (b"student,overshoot,comment\ns1,2,ok\ns2,2,good, but 1 point off\n", {("s1", "E6"): 0, ("s2", "E6"): 0},
     "row 3 has 4 fields but the header 3"),
    (b"student,overshoot\n", None, "has a header but no rows: add a row per student graded by hand"),
    (b"", None, "is empty: give a header row"),
    (b"\n\n", None, "is empty: give a header row"),
    ("student,overshoot,comment\r\ns1,2,tr\u00e8s bien\r\n".encode("latin-1"), None,
     "is not UTF-8 text (byte 35 is not): save it as UTF-8"),
    ("student,overshoot\r\ns1,2\r\n".encode("utf-16"), None, "is UTF-16 text: save it as UTF-8"),
    (b"student,assignment,overshoot\ns1,E6,2\n", {("s1", "ps4"): PS4},
     "row 2 gives s1 points for the assignment E6, but s1's hand-in is graded as ps4: write that in its assignment "
     "column, or leave it empty"),
    (b"student,overshoot\ns1,2\n", {("s1", "E6"): 0, ("s1", "E12"): ASSIGNMENTS["E12"]},
     "row 2 gives s1 points without saying for which assignment, and s1's hand-ins are graded as E12 and E6: add an "
     "'assignment' column"),
    (b"student,overshoot,\ns1,2,x\n", None, "column 3 has no name in the header row: name it or remove it"),
])
def test_hand_given_points_go_to_one_hand_in_each_or_the_file_is_refused(tmp_path, content, graded, said):
    """The red team's manual files: a column twice (the last silently won), a student under a blank
    and a named assignment (the named row won), a field more than the header (a traceback, or a
    comment silently cut), a header alone ("needs a column 'student'"), an assignment other than
    the graded one ("add an 'assignment' column"), a file not in UTF-8 (a codec's error)."""
    graded = {k: (ASSIGNMENTS["E6"] if v == 0 else v) for k, v in (graded or {("s1", "E6"): 0}).items()}
    scores = tmp_path / "scores.csv"
    scores.write_bytes(content)
    with pytest.raises(ml.InvalidInputError) as err:
        check_manual(scores, read_manual(scores), graded)
    assert said in str(err.value) and "\n" not in str(err.value), str(err.value)
    assert str(err.value).startswith("the manual scores scores.csv:")


def test_a_gradebooks_points_go_to_the_hand_in_of_its_nbgrader_folder(tmp_path):
    """The red team's gradebook named the assignment after its nbgrader folder (week4) while the
    notebook was graded as E6: the points were dropped with exit status 0."""
    scores = {("s1", "week4"): {"overshoot": (2.0, "", None)}, ("s1", "week5"): {"overshoot": (1.0, "", None)},
              ("zed", "week4"): {"overshoot": (3.0, "", None)}}
    graded = {("s1", "E6"): ASSIGNMENTS["E6"], ("s1", "week4"): ASSIGNMENTS["E6"]}
    left_out: list = []
    placed = check_manual(tmp_path / "gradebook.db", scores, graded, strict=False, left_out=left_out)
    assert placed == {("s1", "E6"): {"overshoot": (2.0, "", None)}}
    assert left_out == ["s1's points for week5, which no hand-in here is graded as or handed in under"]
    result = _e6_result()
    apply_manual([result], placed)
    assert result["manual_earned"] == 2.0


def test_a_manual_score_for_a_question_the_students_assignment_lacks_is_refused(tmp_path):
    scores = tmp_path / "scores.csv"
    scores.write_text("student,overshoot\ns1,1\n", encoding="utf-8")
    with pytest.raises(ml.InvalidInputError, match="E1 has no such question"):
        check_manual(scores, read_manual(scores), {("s1", "E1"): ASSIGNMENTS["E1"]})
    (tmp_path / "junk.db").write_bytes(b"not a database at all" * 50)
    with pytest.raises(ml.InvalidInputError, match="is not nbgrader's gradebook"):
        read_manual(tmp_path / "junk.db")


def _e6_copy(*below: str) -> str:
    """E6's student copy, its answer cell left as handed out, with markdown cells added below it."""
    nb = nbformat.read(ROOT / "exercises" / "E6_overshoot.ipynb", as_version=4)
    at = next(i for i, c in enumerate(nb.cells) if c.metadata.get("morolab", {}).get("answer") == "overshoot")
    nb.cells[at + 1:at + 1] = [nbformat.v4.new_markdown_cell(text) for text in below]
    return nbformat.writes(nb)


def test_an_answer_cell_left_as_the_stub_is_no_answer_and_one_written_below_it_is_found():
    """The red team's E6: the stub "YOUR ANSWER HERE" was quoted as the answer, and the answer
    written in a new cell below it was never read."""
    got = read_notebook(_e6_copy(), checks())
    assert got["answers"]["overshoot"] == ""
    assert got["answer_notes"]["overshoot"] == "not answered: the answer cell still reads YOUR ANSWER HERE"
    got = read_notebook(_e6_copy("It coasts on after PWM 0.", "  ", "## Notes", "not part of it"), checks())
    assert got["answers"]["overshoot"] == "It coasts on after PWM 0."
    assert got["answer_notes"]["overshoot"] == ("the answer cell still reads YOUR ANSWER HERE: the answer was taken "
                                                "from the cell below it")
    solved = read_notebook((ROOT / "solutions" / "E6_overshoot.ipynb").read_text(encoding="utf-8"), checks())
    assert "overshoot" not in solved["answer_notes"] and "coast" in solved["answers"]["overshoot"]


# ---- variants: each student's own numbers ------------------------------------------------------
def test_variants_are_stable_per_student_and_differ_between_students():
    for key in ("pwm", "stepping", "t1-for-peak", "sync-v-min", "fit-line"):
        ex = EXERCISES[key]
        one, again, other = (student_params(ex, s, True) for s in ("s001", "s001", "s002"))
        assert one == again != other, key
        assert sorted(one) == sorted(ex.parameters.default), key
        assert student_params(ex, "s001", False) == ex.parameters.default
    assert student_params(EXERCISES["fit-line"], "s9", True) == student_params(EXERCISES["trusted-from"], "s9", True)


def test_the_grader_runs_a_notebook_with_its_students_numbers_and_says_when_they_were_others():
    text = (ROOT / "solutions" / "E2_pwm_via_line.ipynb").read_text(encoding="utf-8")
    got = read_notebook(text, checks())
    assert len(got["parameters"]) == 1 and "SERVO = " in got["cells"][got["parameters"][0]]
    mine = parameter_source([EXERCISES["pwm"]], {"pwm": student_params(EXERCISES["pwm"], "s1", True)}, own=True)
    run, problem, moved = run_with_parameters(got["cells"], got["parameters"], mine)
    assert problem == "other" and moved == 0 and run.count(mine) == 1 and len(run) == len(got["cells"])
    same, problem, _ = run_with_parameters(run, got["parameters"], mine)
    assert problem == ""
    inserted, problem, moved = run_with_parameters(got["cells"], [], mine)
    assert problem == "missing" and moved == 1 and inserted[0] == mine and inserted[1:] == got["cells"]


def test_each_solutions_parameters_cell_holds_everyones_numbers():
    for path in sorted((ROOT / "solutions").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        a = ASSIGNMENTS[nb.metadata["morolab"]["assignment"]]
        exercises = [i.exercise for i in a.items if i.exercise.parameters is not None]
        cells = [c for c in nb.cells if c.metadata.get("morolab", {}).get("parameters")]
        if not exercises:
            assert cells == [], path.name
            continue
        expected = parameter_source(exercises, {e.key: e.parameters.default for e in exercises}, own=False)
        assert [c.source for c in cells] == [expected], path.name
        assert all(e.parameters.name in json.dumps(nb) for e in exercises)


def test_the_readmes_exercise_table_is_the_shipped_assignments():
    """The instructor's guide lists every shipped set with each exercise's key and points, and the
    hidden categories the grader runs, in order."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    rows = {cells[0]: cells for cells in (
        [c.strip() for c in line.strip().strip("|").split("|")] for line in text.splitlines()
        if re.match(r"^\| E\d+ \|", line))}
    assert sorted(rows) == sorted(ASSIGNMENTS), sorted(rows)
    for name, a in ASSIGNMENTS.items():
        _, notebook, exercises, categories = rows[name]
        assert (ROOT / "solutions" / f"{notebook.strip('`')}.ipynb").is_file(), notebook
        listed = dict(re.match(r"`([a-z0-9-]+)`: (.*)", part).groups()
                      for part in re.split(r"; (?=`[a-z0-9-]+`: )", exercises))
        assert list(listed) == a.keys, (name, list(listed))
        for item in a.items:
            assert re.search(rf"\({item.points:g}[:)]", listed[item.key]), (name, item.key)
        hidden = [", ".join(c.name for c in i.exercise.cases if c.hidden) for i in a.items]
        assert categories == "; ".join(h for h in hidden if h), (name, categories)
