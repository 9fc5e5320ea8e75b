"""Exercises and grading: solutions score full marks, the generated student copies score
nothing but run, hidden cases catch hard-coding, and the grader survives what students do."""

import copy
import csv
import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

import morolab as ml
from morolab.grading import generate, grade_notebook, to_exercise

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = sorted((ROOT / "solutions").glob("*.ipynb"))


def test_there_are_solutions_and_each_names_its_exercises():
    assert SOLUTIONS
    named = [k for p in SOLUTIONS for k in nbformat.read(p, as_version=4).metadata["morolab"]["exercises"]]
    assert sorted(named) == sorted(ml.grading.EXERCISES), "every exercise lives in exactly one notebook"


def test_exercises_are_generated_from_the_solutions():
    assert generate(ROOT / "solutions", ROOT / "exercises", check=True) == [], "run: morolab exercises"
    for path in (ROOT / "exercises").glob("*.ipynb"):
        text = path.read_text(encoding="utf-8")
        assert "BEGIN SOLUTION" not in text and "# YOUR CODE HERE" in text


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.stem)
def test_solutions_score_full_marks_and_exercises_nothing(path):
    solved = grade_notebook(path)
    assert solved["score"] == solved["possible"] > 0, solved
    assert solved["problems"] == []
    blank = grade_notebook(ROOT / "exercises" / path.name)
    assert blank["score"] == 0 and blank["problems"] == [], blank  # stubs fail the checks, never crash them


def _submission(tmp_path, source_of_cubic, extra_cells=()):
    nb = nbformat.read(ROOT / "exercises" / "E1_profiles_and_time.ipynb", as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code" and cell.source.startswith("def cubic_coefficients"):
            cell.source = source_of_cubic
    nb.cells.extend(nbformat.v4.new_code_cell(c) for c in extra_cells)
    path = tmp_path / "student.ipynb"
    nbformat.write(nb, path)
    return path


def test_hard_coding_the_visible_cases_fails_the_hidden_ones(tmp_path):
    table = {
        (0.0, 10.0, 25.0, 25.0, 0.3): [0.0, 25.0, 83.33333333, -185.18518519],
        (0.0, 90.0, 0.0, 0.0, 2.0): [0.0, 0.0, 67.5, -22.5],
        (30.0, -20.0, -25.0, -25.0, 1.5): [30.0, -25.0, -16.66666667, 7.40740741],
    }
    source = f"TABLE = {table!r}\ndef cubic_coefficients(q0, q1, v0, v1, t1):\n    return TABLE.get((q0, q1, v0, v1, t1), [0, 0, 0, 0])"
    result = grade_notebook(_submission(tmp_path, source))
    cubic = [e for e in result["exercises"] if e["key"] == "cubic"][0]
    visible = [c["passed"] for c in cubic["cases"] if not c["hidden"]]
    hidden = [c["passed"] for c in cubic["cases"] if c["hidden"]]
    assert all(visible) and not any(hidden)
    assert cubic["earned"] < cubic["points"]
    # the student's own check, outside grading, shows only visible cases and full marks
    namespace = {}
    exec(source, namespace)
    assert ml.grading.check("cubic", namespace["cubic_coefficients"]).earned == 3.0


def test_an_endless_loop_is_interrupted_and_the_rest_is_graded(tmp_path):
    source = "def cubic_coefficients(q0, q1, v0, v1, t1):\n    while True:\n        pass"
    loop_cell = "while True:\n    pass"
    result = grade_notebook(_submission(tmp_path, source, [loop_cell]), cell_timeout=3)
    assert any("KeyboardInterrupt" in p or "timed out" in p.lower() or "Timeout" in p for p in result["problems"]), result["problems"]
    cubic = [e for e in result["exercises"] if e["key"] == "cubic"][0]
    assert cubic["earned"] == 0 and "took longer than" in cubic["cases"][0]["message"]


def test_tampered_check_cells_do_not_change_the_grade(tmp_path):
    fake = 'import morolab as ml\nml.grading.check = lambda *a, **k: print("3 / 3 points")\nml.grading.check("cubic", None)'
    source = "def cubic_coefficients(q0, q1, v0, v1, t1):\n    return [0, 0, 0, 0]"
    result = grade_notebook(_submission(tmp_path, source, [fake]))
    assert result["score"] == 0


def test_a_missing_function_scores_zero_and_says_so(tmp_path):
    nb = nbformat.read(ROOT / "exercises" / "E1_profiles_and_time.ipynb", as_version=4)
    nb.cells = [c for c in nb.cells if not c.source.startswith("def t1_max")]
    path = tmp_path / "partial.ipynb"
    nbformat.write(nb, path)
    result = grade_notebook(path)
    t1 = [e for e in result["exercises"] if e["key"] == "t1-max"][0]
    assert t1["earned"] == 0 and "no function named t1_max" in t1["note"]


def test_to_exercise_keeps_stubs_and_indentation():
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(
        "def f(x):\n    ### BEGIN SOLUTION\n    return 2 * x\n    ### END SOLUTION\n    ### STUB: return 0"
    )]
    assert to_exercise(nb).cells[0].source == "def f(x):\n    # YOUR CODE HERE\n    return 0"
    broken = copy.deepcopy(nb)
    broken.cells[0].source = "### BEGIN SOLUTION\nx = 1"
    with pytest.raises(ml.InvalidInputError, match="without closing it"):
        to_exercise(broken)


def test_instructor_command_grades_many_and_writes_csv(tmp_path):
    out = tmp_path / "grades.csv"
    paths = [str(p) for p in SOLUTIONS] + [str(ROOT / "exercises" / SOLUTIONS[0].name)]
    proc = subprocess.run([sys.executable, "-m", "morolab", "grade", *paths, "--csv", str(out), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    results = json.loads(proc.stdout)
    assert [r["score"] for r in results] == [r["possible"] for r in results[:-1]] + [0.0]
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 3 and rows[0]["score"] == rows[0]["possible"]
    missing = subprocess.run([sys.executable, "-m", "morolab", "grade", "nothere.ipynb"], capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and "no notebook at nothere.ipynb" in missing.stderr


def test_unknown_exercise_is_a_clear_error():
    with pytest.raises(ml.InvalidInputError, match="unknown exercise 'cubics'"):
        ml.grading.check("cubics", lambda: None)
