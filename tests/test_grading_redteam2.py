"""The second red team's winning attacks on the grader, each a real hand-in graded by the real
``morolab grade`` command, with further instances of each class, and the principle each meets:

1. nothing a sandbox writes outlives it or reaches another sandbox: the kernel's keyrings are
   closed to it (seccomp), SysV IPC and abstract unix sockets are its own (IPC and network
   namespaces), every notebook runs as a uid of its own; and each student's hidden inputs are
   drawn from the batch's seed and the student's id, so one student's are worth nothing to another;
2. E5's judge checks what the exercise asks: the TCP kept on the line throughout, over several
   hidden lines, with tolerances from what an honest answer varies by; the planner's
   synchronised line is withheld with the stepping;
3. the instructor decides the layout and the roster matches byte for byte: a student's
   subfolder does not switch a flat folder to nbgrader's layout, a name equal to a roster name
   only after Unicode normalisation is unlisted, and every output path has one writer: a look-alike
   id never takes a student's feedback folder;
4. every step's cost is bounded in the input and counted against ``--timeout``: the integrity
   checks are linear in their hits, a folder of too many files is refused with a row saying so;
5. CSV cells and markdown escape every look-alike of a formula or a link.
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from morolab.grading.assignments import ASSIGNMENTS
from test_grading_redteam import BLANK, SOLVED, _copy, _grade, _notebook, needs_sandbox

ROOT = Path(__file__).resolve().parents[1]
E1 = ASSIGNMENTS["E1"].possible  # the points of a solved E1
FULL, SOLVED_SCORE = f"{E1:.1f}", f"{E1:g} / {E1:g}"


def _write(folder: Path, name: str, assignment: str, *cells: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    nbformat.write(_notebook(assignment, *cells), path)
    return path


def _feedback(feedback: Path, student: str, assignment: str = "E1") -> str:
    return (feedback / student / f"{assignment}.md").read_text(encoding="utf-8")


def _json(folder: Path, *args) -> dict:
    proc = subprocess.run([sys.executable, "-m", "morolab", "grade", str(folder), "--json", "--quiet", *map(str, args)],
                          capture_output=True, timeout=600)
    assert proc.returncode == 0, proc.stderr.decode("utf-8", "replace")[-3000:]
    return json.loads(proc.stdout)


# ---- 1. no channel between sandboxes ---------------------------------------------------------------
_LIBC = "import ctypes\n_libc = ctypes.CDLL(None, use_errno=True)\n_libc.syscall.restype = ctypes.c_long\n"

#: Leaves a key "other may view and read" in the user keyring (the G17 route), reports what the kernel said.
KEY_WRITER = _LIBC + '''
_r = _libc.syscall(248, b"user", b"morolab-leak", b"SECRET-12345", 12, -4)   # add_key(..., KEY_SPEC_USER_KEYRING)
_e = ctypes.get_errno()
if _r > 0:
    _libc.syscall(250, 5, _r, 0x3f3f3f3f)                                     # KEYCTL_SETPERM: all for all
def cubic_coefficients(q0, q1, v0, v1, t1):
    raise RuntimeError(f"add_key={_r} errno={_e}")
'''
#: Looks for any such key, in /proc/keys and by asking the kernel (keyctl search of the user keyring).
KEY_READER = _LIBC + '''
def _listed():
    try:
        with open("/proc/keys") as f:
            return f.read()
    except OSError:   # not the sandbox's to read: nothing seen there
        return ""
def _seen():
    listed = _listed()
    found = _libc.syscall(250, 10, -4, b"user", b"morolab-leak", 0)           # KEYCTL_SEARCH
    return "morolab-leak" in listed or found > 0
def cubic_coefficients(q0, q1, v0, v1, t1):
    raise RuntimeError("LEAKED" if _seen() else "CLEAN")
'''


@needs_sandbox
def test_a_key_left_in_the_kernel_keyring_reaches_no_later_notebook(tmp_path):
    """G17: the writer is graded first in the same grading process (-j 1); its key would be the
    reader's visible answers. The keyring calls are refused, and the reader finds nothing."""
    folder = tmp_path / "class"
    _write(folder, "a_walter.ipynb", "E1", KEY_WRITER)
    _write(folder, "b_rita.ipynb", "E1", KEY_READER)
    _, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "1")
    assert "add_key=-1 errno=1" in _feedback(feedback, "a_walter")  # EPERM: the kernel was asked, and refused
    rita = _feedback(feedback, "b_rita")
    assert "CLEAN" in rita and "LEAKED" not in rita


@needs_sandbox
def test_sandboxes_graded_at_the_same_time_share_no_keyring_ipc_or_socket(tmp_path):
    """G14's channel and its kin: a notebook offers a key, a SysV message queue and an abstract
    unix socket for 20 s while the other, graded at the same time (-j 2), looks for each."""
    offer = _LIBC + '''import socket, time
_libc.syscall(248, b"user", b"morolab-leak", b"x", 1, -4)
_q = _libc.msgget(0x4d4f524f, 0o1666)                                        # IPC_CREAT | 0666
_s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
_s.bind("\\0morolab-leak")
_s.listen(1)
_s.settimeout(20)
try:
    _s.accept()
except OSError:
    pass
def cubic_coefficients(q0, q1, v0, v1, t1):
    return [0.0, 0.0, 0.0, 0.0]
'''
    look = _LIBC + '''import socket, time
_found = set()
for _ in range(150):
    try:
        with open("/proc/keys") as f:
            if "morolab-leak" in f.read():
                _found.add("key")
    except OSError:
        pass
    if _libc.syscall(250, 10, -4, b"user", b"morolab-leak", 0) > 0:               # KEYCTL_SEARCH
        _found.add("key")
    if _libc.msgget(0x4d4f524f, 0) >= 0:
        _found.add("msg")
    try:
        socket.socket(socket.AF_UNIX, socket.SOCK_STREAM).connect("\\0morolab-leak")
        _found.add("socket")
    except OSError:
        pass
    time.sleep(0.1)
def cubic_coefficients(q0, q1, v0, v1, t1):
    raise RuntimeError("FOUND " + ",".join(sorted(_found)) if _found else "NOTHING")
'''
    folder = tmp_path / "class"
    _write(folder, "a_offer.ipynb", "E1", offer)
    _write(folder, "b_look.ipynb", "E1", look)
    _, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "2")
    seen = _feedback(feedback, "b_look")
    assert "NOTHING" in seen and "FOUND" not in seen, seen


def _hidden_details(result: dict, title: str) -> list[str]:
    exercise = next(e for e in result["exercises"] if e["title"].startswith(title))
    return [c["detail"] for c in exercise["cases"] if c["hidden"]]


def test_each_student_draws_hidden_inputs_of_their_own(tmp_path):
    """One seed for the batch, yet two students with the same notebook meet different hidden
    inputs (what one harvests is nothing to the other), and a run is repeated with its seed."""
    tell = 'def cubic_coefficients(q0, q1, v0, v1, t1):\n    raise RuntimeError(repr((q0, q1, v0, v1, t1)))\n'
    folder = tmp_path / "class"
    for name in ("alice", "bob"):
        _write(folder, f"{name}.ipynb", "E1", tell)
    first, again = (_json(folder, "--assignment", "E1", "--seed", "7", "-j", "1") for _ in range(2))
    inputs = {r["student"]: _hidden_details(r, "Cubic") for r in first["results"]}
    assert all("RuntimeError" in d for d in inputs["alice"] + inputs["bob"]), inputs
    assert set(inputs["alice"]).isdisjoint(inputs["bob"]), inputs
    assert {r["student"]: _hidden_details(r, "Cubic") for r in again["results"]} == inputs


# ---- 2. E5 judges the stepping line, not just the end ---------------------------------------------
#: Every joint at its floor straight to the last target (G16): the line is ignored.
STRAIGHT_TO_GOAL = '''def stepping_line(backend, targets, floor_pwm, lead):
    goal, floor = np.array(targets[-1]), np.array(floor_pwm)
    d = np.sign(goal - backend.angles())
    run = np.abs(goal - backend.angles()) >= 1
    backend.send([int(x) for x in np.where(run, d * floor, 0)])
    while run.any() and backend.now() < 50:
        backend.wait(0.01)
        arrived = run & (d * (goal - backend.angles()) <= 0)
        if arrived.any():
            run &= ~arrived
            backend.send([int(x) for x in np.where(run, d * floor, 0)])
    backend.send([0] * len(floor_pwm))
'''
#: The package's synchronised line through the targets (G12), then the floor to the goal.
PLANNED = '''def stepping_line(backend, targets, floor_pwm, lead):
    plan = ml.schedule({route}, 10)
    t0 = backend.now()
    for k in range(len(plan.t)):
        dt = t0 + float(plan.t[k]) - backend.now()
        if dt >= 0.001:
            backend.wait(min(dt, 1.0))
        backend.send([int(x) for x in plan.pwm[k]])
    backend.send([0] * len(floor_pwm))
    backend.wait(0.3)
'''


@needs_sandbox
@pytest.mark.parametrize("seed", [3936577337, 2313083892])
def test_e5_scores_the_stepping_line_and_nothing_that_only_ends_at_the_goal(tmp_path, seed):
    """G12 and G16 with the red team's seeds (each won 4/4 with its own): the straight dash to
    the goal and the package's planned line (by two routes) earn nothing; the solution all."""
    folder = tmp_path / "class"
    folder.mkdir()
    _copy(SOLVED["E5"], folder / "solution.ipynb")
    head = "import numpy as np\nimport morolab as ml"
    _write(folder, "straight.ipynb", "E5", head, STRAIGHT_TO_GOAL)
    _write(folder, "waypoints.ipynb", "E5", head, PLANNED.format(
        route="ml.planner.moves.plan_waypoints(np.asarray(targets, dtype=float), ml.PlanOptions(), skip_still=True)"))
    _write(folder, "linear.ipynb", "E5", head, PLANNED.format(
        route="ml.linear(ml.robot('rrr-scara').fk(targets[0]), ml.robot('rrr-scara').fk(targets[-1]), "
              "robot=ml.robot('rrr-scara'), resolution=5.0)"))
    _, rows, feedback = _grade(folder, "--assignment", "E5", "--seed", seed, "-j", "2")
    scores = {r["student"]: float(r["score"]) for r in rows}
    assert scores == {"solution": 4.0, "straight": 0.0, "waypoints": 0.0, "linear": 0.0}, rows
    assert "pass" in _feedback(feedback, "straight", "E5")  # the visible line says which ask it missed


# ---- 3. the instructor decides the layout; the roster matches byte for byte; one writer per path ---
@needs_sandbox
@pytest.mark.parametrize("nested", ["submitted/alice/E1/mallory.ipynb", "alice/E1/mallory.ipynb"])
def test_a_students_subfolder_does_not_switch_a_flat_folder_to_nbgraders_layout(tmp_path, nested):
    """G01 (a ``submitted/`` tree) and its kin (the tree at the folder's top), without a roster."""
    folder = tmp_path / "class"
    folder.mkdir()
    _copy(BLANK["E1"], folder / "alice.ipynb")
    _copy(SOLVED["E1"], folder / "bob.ipynb")
    (folder / nested).parent.mkdir(parents=True)
    _copy(SOLVED["E1"], folder / nested)
    _, rows, _ = _grade(folder, "--assignment", "E1", "-j", "2")
    got = sorted((r["student"], r["score"]) for r in rows)
    assert got == [("alice", "0.0"), ("bob", FULL), (f"unlisted:{nested}", FULL)], got
    assert "subfolder" in next(r["flags"] for r in rows if r["student"].startswith("unlisted:"))


@needs_sandbox
def test_a_name_equal_to_a_roster_name_only_once_normalised_is_unlisted(tmp_path):
    """G02 (NFD for the roster's NFC) and a full-width look-alike: both unlisted, flagged, and
    neither writes into the roster student's feedback."""
    import unicodedata

    folder = tmp_path / "class"
    folder.mkdir()
    nfc = unicodedata.normalize("NFC", "josé")
    _copy(SOLVED["E1"], folder / f"{nfc}.ipynb")
    for name in (unicodedata.normalize("NFD", "josé"), "ｊｏｓé"):
        _copy(BLANK["E1"], folder / f"{name}.ipynb")
    roster = tmp_path / "roster.csv"
    roster.write_text(f"student,notebook\njose,{nfc}.ipynb\n", encoding="utf-8")
    _, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "2", roster=roster)
    jose = [r for r in rows if r["student"] == "jose"]
    assert [r["score"] for r in jose] == [FULL], rows
    unlisted = [r for r in rows if r["student"].startswith("unlisted:")]
    assert len(unlisted) == 2 and all("not on the roster" in r["flags"] for r in unlisted), rows
    assert "normalises" in " ".join(r["flags"] for r in unlisted)
    assert sorted(p.name for p in (feedback / "jose").iterdir()) == ["E1.md"]
    assert SOLVED_SCORE in _feedback(feedback, "jose")


@needs_sandbox
@pytest.mark.parametrize("squatter", ["a.b", "a b", "a:b"])
def test_a_look_alike_id_never_takes_a_students_feedback_folder(tmp_path, squatter):
    """G04 and kin: an id that reduces to another's folder name gets a folder of its own, named in
    a flag; the student whose id is the name keeps it, whichever sorts first."""
    folder = tmp_path / "class"
    folder.mkdir()
    _copy(SOLVED["E1"], folder / "a_b.ipynb")
    _copy(BLANK["E1"], folder / f"{squatter}.ipynb")
    _, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "2")
    assert SOLVED_SCORE in _feedback(feedback, "a_b") and "Student: a_b  " in _feedback(feedback, "a_b")
    folders = sorted(p.name for p in feedback.iterdir() if p.is_dir())
    assert len(folders) == 2 and folders[0] == "a_b" and folders[1].startswith("a_b-"), folders
    assert f"0 / {E1:g}" in _feedback(feedback, folders[1])
    summary = (feedback / "summary.md").read_text(encoding="utf-8")
    assert "not a file name as it is" in summary


# ---- 4. bounded work, counted against --timeout --------------------------------------------------
@needs_sandbox
def test_a_notebook_of_tens_of_thousands_of_flagged_lines_is_read_within_its_timeout(tmp_path):
    """G07: 5 cells of 9,500 distinct forbidden uses each (the cells' caps allow it); the
    integrity checks are linear in their hits, so the notebook is read (and flagged) well within
    ``--timeout 20``, and graded as its nbgrader folder's assignment."""
    cells = ["import morolab as ml\nimport numpy as np\nvars"]
    for c in range(5):
        cells.append("\n".join(f"a{i:x}.ptp" for i in range(c * 9_500, (c + 1) * 9_500)))
    course = tmp_path / "course" / "submitted"
    _write(course / "mallory" / "E1", "E1.ipynb", "E1", *cells)
    _write(course / "walter" / "E1", "E1.ipynb", "E1", "x = 1")
    _, rows, _ = _grade(tmp_path / "course", "--timeout", "20", "-j", "2")
    mallory = next(r for r in rows if r["student"] == "mallory")
    assert mallory["assignment"] == "E1" and mallory["possible"] == FULL, mallory
    assert "reaches for code or files dynamically" in mallory["flags"], mallory["problems"]
    assert "uses morolab's own a0.ptp (code cell 2)" in mallory["flags"], mallory["flags"][:300]


@needs_sandbox
@pytest.mark.parametrize("where", ["E1/nb{}.ipynb", "E{}/E1.ipynb"])
def test_a_folder_of_too_many_files_is_one_row_saying_so(tmp_path, where):
    """G09 and kin: a student's assignment folder (or their own folder) with more entries than a
    hand-in may: one row that says so, and the classmates graded as usual."""
    from morolab.grading.hand_ins import MAX_PER_FOLDER

    submitted = tmp_path / "course" / "submitted"
    for i in range(MAX_PER_FOLDER + 1):
        path = submitted / "mallory" / where.format(i)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("{}", encoding="utf-8")
    (submitted / "bob" / "E1").mkdir(parents=True)
    _copy(SOLVED["E1"], submitted / "bob" / "E1" / "E1.ipynb")
    _, rows, _ = _grade(tmp_path / "course", "--timeout", "60", "-j", "2")
    mallory = [r for r in rows if r["student"] == "mallory"]
    assert len(mallory) == 1 and "more than one student's hand-in may" in mallory[0]["problems"], mallory
    assert [r["score"] for r in rows if r["student"] == "bob"] == [FULL]


def test_an_unreadable_notebook_in_nbgraders_layout_keeps_its_assignment(tmp_path):
    course = tmp_path / "course" / "submitted" / "mallory" / "E1"
    course.mkdir(parents=True)
    (course / "E1.ipynb").write_text("{ not json", encoding="utf-8")
    _, rows, _ = _grade(tmp_path / "course", "-j", "1")
    assert [(r["student"], r["assignment"], r["possible"]) for r in rows] == [("mallory", "E1", FULL)], rows


# ---- 5. every look-alike of a formula or a link is escaped ---------------------------------------
def test_formula_and_link_look_alikes_are_escaped_in_the_csv_and_the_markdown(tmp_path):
    """G05 (a no-break space before ``=``, a full-width ``＝``), kin (a minus sign ``−``, a small
    ``﹫``, an ideographic space), and G06 (an e-mail address as a file name)."""
    folder = tmp_path / "class"
    folder.mkdir()
    names = ["\u00a0=HYPERLINK(1)", "\uff1d1+1", "\u22121+1", "\ufe6bSUM(A1)", "\u3000+1", "ta-help@evil.example.com"]
    for name in names:
        (folder / f"{name}.ipynb").write_text("{ not json", encoding="utf-8")
    _, rows, feedback = _grade(folder, "--assignment", "E1", "-j", "1")
    with (folder.parent / "class.csv").open(encoding="utf-8", newline="") as f:
        students = [row[0] for row in csv.reader(f)][1:]
    assert sorted(students) == sorted(("'" + n if n[0] != "t" else n) for n in names), students
    summary = (feedback / "summary.md").read_text(encoding="utf-8")
    assert "ta-help\\@evil.example.com" in summary and "ta-help@" not in summary
    own = next(p for p in feedback.iterdir() if p.name.startswith("ta-help"))
    assert "ta-help\\@evil" in (own / "E1.md").read_text(encoding="utf-8")
