"""nbgrader interoperability: our solution notebook goes through ``nbgrader generate_assignment``
and ``nbgrader autograde``, and a sample submission scores the same there as with ``morolab
grade`` on the same course folder."""

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NBGRADER = shutil.which("nbgrader", path=str(BIN)) or shutil.which("nbgrader")

pytestmark = pytest.mark.skipif(NBGRADER is None, reason="nbgrader is not installed (it is in the test extra: script/bootstrap)")


def _run(args, cwd, env):
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"{' '.join(map(str, args))}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_a_submission_scores_the_same_under_nbgrader_and_morolab(tmp_path):
    course = tmp_path / "course"
    course.mkdir()
    (course / "nbgrader_config.py").write_text(
        "c = get_config()\n"
        f"c.CourseDirectory.root = {str(course)!r}\n"
        "c.CourseDirectory.course_id = 'morolab'\n"
        f"c.CourseDirectory.db_url = 'sqlite:///{course / 'gradebook.db'}'\n"
        f"c.Exchange.root = {str(tmp_path / 'exchange')!r}\n"
        "c.Execute.timeout = 60\n",
        encoding="utf-8",
    )
    # nbgrader runs alembic by name: the environment's bin goes first on PATH
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", MPLBACKEND="Agg")
    _run([sys.executable, "-m", "morolab", "exercises", "--solutions", ROOT / "solutions", "--nbgrader", course / "source"], course, env)
    _run([NBGRADER, "generate_assignment", "E1", "--force"], course, env)
    released = nbformat.read(course / "release" / "E1" / "E1_profiles_and_time.ipynb", as_version=4)
    assert "raise NotImplementedError" in nbformat.writes(released) and "dq = q1 - q0" not in nbformat.writes(released)
    # the student solves the cubic and leaves the travel time unsolved
    solved = nbformat.read(ROOT / "solutions" / "E1_profiles_and_time.ipynb", as_version=4)
    answer = next(c.source for c in solved.cells if c.source.startswith("def cubic_coefficients"))
    for cell in released.cells:
        if cell.source.startswith("def cubic_coefficients"):
            cell.source = answer
    folder = course / "submitted" / "s1" / "E1"
    folder.mkdir(parents=True)
    nbformat.write(released, folder / "E1_profiles_and_time.ipynb")
    _run([NBGRADER, "autograde", "E1", "--force"], course, env)
    _run([NBGRADER, "export"], course, env)
    (theirs,) = list(csv.DictReader((course / "grades.csv").open(encoding="utf-8")))
    out = tmp_path / "morolab.csv"
    _run([sys.executable, "-m", "morolab", "grade", course, "--csv", out, "--quiet", "-j", "1"], course, env)
    (ours,) = list(csv.DictReader(out.open(encoding="utf-8")))
    assert (theirs["student_id"], float(theirs["score"]), float(theirs["max_score"])) == ("s1", 3.0, 5.0)
    assert (ours["student"], ours["assignment"], float(ours["score"]), float(ours["possible"])) == ("s1", "E1", 3.0, 5.0)
