"""nbgrader interoperability: our solution notebooks go through ``nbgrader generate_assignment``
and ``nbgrader autograde``, and a sample submission of every set (its first exercise solved, the
rest left as handed out) scores the same there as with ``morolab grade`` on the same course
folder; the points an instructor gives by hand in nbgrader's gradebook come back with ``morolab
grade --manual gradebook.db``."""

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

import morolab as ml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NBGRADER = shutil.which("nbgrader", path=str(BIN)) or shutil.which("nbgrader")

pytestmark = pytest.mark.skipif(NBGRADER is None, reason="nbgrader is not installed (it is in the test extra: script/bootstrap)")


def _run(args, cwd, env):
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"{' '.join(map(str, args))}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


def _course(tmp_path):
    """An nbgrader course folder with our solutions as its source notebooks, and the environment
    to run nbgrader in."""
    course = tmp_path / "course"
    course.mkdir()
    (course / "nbgrader_config.py").write_text(
        "c = get_config()\n"
        f"c.CourseDirectory.root = {str(course)!r}\n"
        "c.CourseDirectory.course_id = 'morolab'\n"
        f"c.CourseDirectory.db_url = 'sqlite:///{course / 'gradebook.db'}'\n"
        f"c.Exchange.root = {str(tmp_path / 'exchange')!r}\n"
        "c.Execute.timeout = 120\n",
        encoding="utf-8",
    )
    # nbgrader runs alembic by name: the environment's bin goes first on PATH
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", MPLBACKEND="Agg")
    _run([sys.executable, "-m", "morolab", "exercises", "--solutions", ROOT / "solutions", "--nbgrader", course / "source"], course, env)
    return course, env


def _hand_in(course, env, assignment: str, notebook: str, solve: str | None):
    """Release ``assignment``, and hand in its notebook as student s1 with the function ``solve``
    answered as the solution answers it (every other answer left as released)."""
    _run([NBGRADER, "generate_assignment", assignment, "--force"], course, env)
    released = nbformat.read(course / "release" / assignment / notebook, as_version=4)
    text = nbformat.writes(released)
    assert "raise NotImplementedError" in text or "YOUR ANSWER HERE" in text
    if solve:
        solved = nbformat.read(ROOT / "solutions" / notebook, as_version=4)
        answer = next(c.source for c in solved.cells if c.source.startswith(f"def {solve}("))
        assert answer.split("### BEGIN SOLUTION")[1].split("### END SOLUTION")[0].strip() not in text
        for cell in released.cells:
            if cell.source.startswith(f"def {solve}("):
                cell.source = answer
    folder = course / "submitted" / "s1" / assignment
    folder.mkdir(parents=True)
    nbformat.write(released, folder / notebook)
    _run([NBGRADER, "autograde", assignment, "--force"], course, env)


def _scores(tmp_path, course, env, *extra):
    _run([NBGRADER, "export"], course, env)
    (theirs,) = list(csv.DictReader((course / "grades.csv").open(encoding="utf-8")))
    out = tmp_path / "morolab.csv"
    _run([sys.executable, "-m", "morolab", "grade", course, "--csv", out, "--quiet", "-j", "1", *extra], course, env)
    (ours,) = list(csv.DictReader(out.open(encoding="utf-8")))
    return theirs, ours


#: Each set, its notebook, the function solved in the sample, and what that earns.
SAMPLES = [("E1", "E1_profiles_and_time.ipynb", "cubic_coefficients", 3.0),
           ("E2", "E2_pwm_via_line.ipynb", "velocity_to_pwm", 2.0),
           ("E7", "E7_peak_speed.ipynb", "peak_speed", 2.0),
           ("E8", "E8_reading_a_schedule.ipynb", "read_schedule", 4.0),
           ("E9", "E9_line_design.ipynb", "sync_v_min", 4.0),
           ("E10", "E10_slots_and_sampling.ipynb", "slot_velocities", 2.0),
           ("E11", "E11_fitting_eq17.ipynb", "fit_line", 2.0),
           ("E12", "E12_trapezoid_vs_cubic.ipynb", "trapezoid_velocity", 2.0)]


@pytest.fixture(scope="module")
def graded_samples(tmp_path_factory):
    """One nbgrader course with every set's sample handed in by s1, autograded and exported by
    nbgrader and graded by ``morolab grade``: nbgrader's row and ours, by assignment."""
    tmp = tmp_path_factory.mktemp("samples")
    course, env = _course(tmp)
    for assignment, notebook, solve, _ in SAMPLES:
        _hand_in(course, env, assignment, notebook, solve)
    _run([NBGRADER, "export"], course, env)
    theirs = {r["assignment"]: r for r in csv.DictReader((course / "grades.csv").open(encoding="utf-8"))}
    out = tmp / "morolab.csv"
    _run([sys.executable, "-m", "morolab", "grade", course, "--csv", out, "--quiet", "-j", "1"], course, env)
    ours = {r["assignment"]: r for r in csv.DictReader(out.open(encoding="utf-8"))}
    return theirs, ours, course


@pytest.mark.parametrize("assignment, notebook, solve, earned", SAMPLES, ids=[s[0] for s in SAMPLES])
def test_a_submission_scores_the_same_under_nbgrader_and_morolab(graded_samples, assignment, notebook, solve, earned):
    """The sample scores the same in both, and none of nbgrader's check cells (which assert on the
    report) fails when morolab grades the notebook: the grader's stand-in check answers them."""
    theirs, ours = (rows[assignment] for rows in graded_samples[:2])
    chosen = ml.grading.load_assignment(assignment)
    full = chosen.possible + chosen.manual  # the points given by hand too, as nbgrader counts them
    assert (theirs["student_id"], float(theirs["score"]), float(theirs["max_score"])) == ("s1", earned, full)
    assert (ours["student"], ours["assignment"], float(ours["score"]), float(ours["possible"])) == (
        "s1", assignment, earned, full)
    handed_in = nbformat.read(graded_samples[2] / "submitted" / "s1" / assignment / notebook, as_version=4)
    code = [c for c in handed_in.cells if c.cell_type == "code"]
    checks = [n for n, c in enumerate(code, start=1) if c.source.startswith("report = ml.grading.check(")]
    assert checks and not [n for n in checks if f"code cell {n} raised" in ours["problems"]], ours["problems"]


def test_points_given_in_nbgraders_gradebook_come_back_with_manual(tmp_path):
    from nbgrader.api import Gradebook

    course, env = _course(tmp_path)
    _hand_in(course, env, "E6", "E6_overshoot.ipynb", None)
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        grade = gb.find_grade("answer-overshoot", "E6_overshoot", "E6", "s1")
        grade.manual_score = 2.0
        comment = gb.find_comment("answer-overshoot", "E6_overshoot", "E6", "s1")
        comment.manual_comment = "the remedy is missing"
        gb.db.commit()
    theirs, ours = _scores(tmp_path, course, env, "--manual", course / "gradebook.db")
    assert (float(theirs["score"]), float(theirs["max_score"])) == (2.0, 3.0)
    assert (float(ours["score"]), float(ours["possible"]), ours["overshoot"], ours["manual_points"]) == (
        2.0, 3.0, "2.0", "2.0")
