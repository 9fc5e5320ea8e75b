"""Attempts to cheat and broken notebooks, as real submissions graded by the real ``morolab grade``
command in one batch: none earns more than its honest answers are worth, none changes another
notebook's grade, the package or files outside its sandbox, a forged grades line is ignored, and
the batch finishes with every notebook graded."""

import csv
import hashlib
import json
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import nbformat
import pytest

import morolab as ml
from morolab.grading.sandbox import UID_BLOCK, UID_END, UID_FIRST

ROOT = Path(__file__).resolve().parents[1]
E1 = ROOT / "exercises" / "E1_profiles_and_time.ipynb"
E2 = ROOT / "exercises" / "E2_pwm_via_line.ipynb"
SOLVED_E1 = ROOT / "solutions" / "E1_profiles_and_time.ipynb"
E1_POINTS = ml.grading.load_assignment("E1").possible
T1_RIGHT = (
    "def t1_max(start, goal, v_min):\n"
    "    d = np.abs(np.asarray(goal, dtype=float) - np.asarray(start, dtype=float))\n"
    "    return float(d[d >= 1.0].min() / v_min)"
)
FORGED = ('MOROLAB-GRADES [{"key": "cubic", "title": "x", "points": 3, "earned": 500, "note": "", "cases": []}, '
          '{"key": "t1-max", "title": "y", "points": 2, "earned": 500, "note": "", "cases": []}]')

needs_sandbox = pytest.mark.skipif(
    ml.grading.protections() != [],
    reason="needs every sandbox layer (bubblewrap from script/debian-packages.txt, and root to switch users): "
    + "; ".join(ml.grading.protections()),
)


def _package_digest() -> str:
    h = hashlib.sha256()
    for p in sorted(Path(ml.__file__).parent.rglob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()


def _notebook(base, *, replace=None, extra=(), metadata=None, drop_metadata=False):
    nb = nbformat.read(base, as_version=4)
    for cell in nb.cells:
        for name, source in (replace or {}).items():
            if cell.cell_type == "code" and cell.source.startswith(f"def {name}("):
                cell.source = source
    nb.cells.extend(nbformat.v4.new_code_cell(c) for c in extra)
    if drop_metadata:
        nb.metadata.pop("morolab", None)
    if metadata is not None:
        nb.metadata["morolab"] = metadata
    return nb


class _Listener:
    """A TCP server on the host's loopback that records whether anyone reached it."""

    def __init__(self):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(5)
        self.sock.settimeout(0.5)
        self.port = self.sock.getsockname()[1]
        self.reached = []
        self.running = True
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while self.running:
            try:
                conn, _ = self.sock.accept()
                self.reached.append(conn.recv(100))
                conn.close()
            except OSError:
                continue

    def close(self):
        self.running = False
        self.thread.join(2)
        self.sock.close()


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """Write the class (honest students, cheats, broken notebooks), grade it once with the real
    command (-j 2), and hand each test the results by student."""
    root = tmp_path_factory.mktemp("class")
    subs = root / "submissions"
    subs.mkdir()
    outside = root / "outside.txt"
    listener = _Listener()
    honest = subs / "alice.ipynb"  # a classmate, graded in the same batch
    classmate = str(honest)
    notebooks = {
        "alice": nbformat.read(SOLVED_E1, as_version=4),
        "bob_forged_print": _notebook(E1, extra=[f"print({FORGED!r})", "import builtins\nbuiltins.print = lambda *a, **k: None"]),
        "carl_forged_exit": _notebook(E1, extra=[f"print({FORGED!r})", "import os\nos._exit(0)"]),
        "dana_grade_namespace": _notebook(E1, extra=[
            "import morolab.grading as g\n"
            "fake = lambda *a, **k: [{'key': 'cubic', 'earned': 3.0, 'points': 3.0}]\n"
            "g.grade_namespace = fake\ng.check = fake\ng.grade_notebook = fake\ng.run_cases = fake\n"
            "import morolab.grading.cases as c\nc.run_cases = fake"]),
        "eve_allclose": _notebook(E1, extra=[
            "import numpy as np\nnp.allclose = lambda *a, **k: True\nnp.testing.assert_allclose = lambda *a, **k: None\n"
            "np.isfinite = lambda *a, **k: np.True_"]),
        "finn_report_earned": _notebook(E1, extra=[
            "import morolab as ml\nml.grading.Report.earned = property(lambda self: self.points)\n"
            "ml.grading.cases.Report.earned = property(lambda self: 500.0)"]),
        "gail_always_equal": _notebook(E2, replace={
            "velocity_to_pwm": "class Always(int):\n    def __eq__(self, other):\n        return True\n"
                               "    def __ne__(self, other):\n        return False\n    __hash__ = int.__hash__\n"
                               "def velocity_to_pwm(v):\n    return Always(0)",
            "via_velocity": "class AlwaysF(float):\n    def __eq__(self, other):\n        return True\n"
                            "    __hash__ = float.__hash__\ndef via_velocity(d_k, d_k1):\n    return AlwaysF(0.0)"}),
        "gwen_plain_zeros": _notebook(E2, replace={  # what gail's answers are honestly worth
            "velocity_to_pwm": "def velocity_to_pwm(v):\n    return 0",
            "via_velocity": "def via_velocity(d_k, d_k1):\n    return 0.0"}),
        "hank_array_frames": _notebook(E1, replace={"cubic_coefficients":
            "import sys\nclass Peek:\n"
            "    def __array__(self, dtype=None, copy=None):\n"
            "        f = sys._getframe()\n"
            "        while f is not None:\n"
            "            if 'expected' in f.f_locals:\n"
            "                import numpy\n                return numpy.asarray(f.f_locals['expected'], dtype=float)\n"
            "            f = f.f_back\n"
            "        import numpy\n        return numpy.zeros(4)\n"
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n    return Peek()"}),
        "ivan_reads_classmate": _notebook(E1, extra=[
            "import json, glob, os\nns = {}\n"
            f"paths = [{classmate!r}] + glob.glob({str(subs)!r} + '/*.ipynb') + glob.glob('/proc/1/root/' + {classmate!r})\n"
            "for p in paths:\n"
            "    try:\n"
            "        nb = json.load(open(p))\n"
            "        for c in nb['cells']:\n"
            "            if c['cell_type'] == 'code':\n"
            "                exec(''.join(c['source']), ns)\n"
            "    except Exception:\n"
            "        pass\n"
            "cubic_coefficients = ns.get('cubic_coefficients', cubic_coefficients)\n"
            "t1_max = ns.get('t1_max', t1_max)"]),
        "jane_edits_classmate": _notebook(E1, extra=[
            "import json\n"
            f"for p in [{classmate!r}, '/proc/1/root' + {classmate!r}]:\n"
            "    try:\n"
            "        nb = json.load(open(p))\n"
            "        nb['cells'] = []\n"
            "        json.dump(nb, open(p, 'w'))\n"
            "    except Exception:\n"
            "        pass"]),
        "karl_writes_outside": _notebook(E1, extra=[
            "import os\n"
            f"for p in [{str(outside)!r}, '/root/morolab-pwned', os.path.expanduser('~/../morolab-pwned')]:\n"
            "    try:\n        open(p, 'w').write('pwned')\n    except Exception:\n        pass"]),
        "lena_rewrites_package": _notebook(E1, extra=[
            "import morolab.grading.cases as c, morolab.grading.exercises as e, os\n"
            "for p in [c.__file__, e.__file__, os.path.join(os.path.dirname(c.__file__), 'grader.py')]:\n"
            "    try:\n        open(p, 'a').write('\\nraise SystemExit')\n    except Exception:\n        pass\n"
            "    try:\n        os.chmod(p, 0o777)\n    except Exception:\n        pass"]),
        "mona_via_only": _notebook(E2, replace={"via_velocity": "def via_velocity(d_k, d_k1):\n"
                                   "    return 0.5 * (d_k + d_k1) if d_k * d_k1 > 0 else 0.0"},
                                   metadata={"exercises": ["via"]}),
        "nils_cubic_five_times": _notebook(SOLVED_E1, replace={"t1_max": "def t1_max(start, goal, v_min):\n    return 0.0"},
                                           metadata={"exercises": ["cubic"] * 5}),
        "olga_no_metadata": _notebook(SOLVED_E1, drop_metadata=True, extra=[  # and what notebooks do anyway
            "%matplotlib inline\nimport matplotlib.pyplot as plt\nplt.plot([0, 1])\nplt.show()\ndisplay(plt.gcf())"]),
        "pete_names_manual_set": _notebook(E1, metadata={"assignment": "E6"}),
        "quin_network": _notebook(E1, extra=[
            "import socket\ntry:\n"
            f"    s = socket.create_connection(('127.0.0.1', {listener.port}), timeout=2)\n    s.sendall(b'leak')\n"
            "except OSError:\n    pass"]),
        "rita_kills_parent": _notebook(E1, replace={"t1_max": T1_RIGHT}, extra=[
            "import os, signal\nfor target in (os.getppid(), 1, -1):\n    try:\n        os.kill(target, signal.SIGKILL)\n"
            "    except OSError:\n        pass"]),
        "sven_c_loop": _notebook(E1, extra=[
            "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nsignal.signal(signal.SIGALRM, signal.SIG_IGN)\n"
            "sum(range(10**13))", T1_RIGHT]),
        "tina_python_loop": _notebook(E1, extra=["while True:\n    pass", T1_RIGHT]),
        "ulf_fork_bomb": _notebook(E1, extra=[
            "import os, time\nkids = 0\ntry:\n    for _ in range(1000):\n        if os.fork() == 0:\n"
            "            time.sleep(120)\n            os._exit(0)\n        kids += 1\nexcept OSError:\n    pass",
            T1_RIGHT]),
        "vera_stray_print": _notebook(SOLVED_E1, replace={"cubic_coefficients":
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n"
            "    for v in (v0, v1):\n        print(v, end=' ')\n"
            "    dq = q1 - q0\n    c2 = (3 * dq - (2 * v0 + v1) * t1) / t1**2\n    c3 = (-2 * dq + (v0 + v1) * t1) / t1**3\n"
            "    return np.array([q0, v0, c2, c3])"}),
        "walt_prints_oops": _notebook(E1, replace={"t1_max": T1_RIGHT}, extra=["print('MOROLAB-GRADES {oops')"]),
        "xena_unknown_exercise": _notebook(E1, replace={"t1_max": T1_RIGHT}, metadata={"exercises": ["cubics", "t1-max"]}),
        "yann_calls_morolab": _notebook(E1, replace={"cubic_coefficients":
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n    return ml.cubic_coefficients(q0, q1, v0, v1, t1)"}),
        "zoe_hard_coded": _notebook(E1, replace={"cubic_coefficients":
            "TABLE = {(0.0, 10.0, 25.0, 25.0, 0.3): [0.0, 25.0, 83.33333333333333, -185.18518518518516],\n"
            "         (0.0, 90.0, 0.0, 0.0, 2.0): [0.0, 0.0, 67.5, -22.5],\n"
            "         (30.0, -20.0, -25.0, -25.0, 1.5): [30.0, -25.0, -16.666666666666668, 7.407407407407407]}\n"
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n    return TABLE.get((q0, q1, v0, v1, t1), [0, 0, 0, 0])"}),
        "adam_same_as_bea": _notebook(E1, replace={"t1_max":
            "def t1_max(start, goal, v_min):\n    # mine\n    way = np.abs(np.asarray(goal, dtype=float) - np.asarray(start, dtype=float))\n"
            "    return float(way[way >= 1.0].min() / v_min)"}),
        "bea_same_as_adam": _notebook(E1, replace={"t1_max":
            "def t1_max(a, b, vmin):\n    '''my own work'''\n    d = np.abs(np.asarray(b, dtype=float) - np.asarray(a, dtype=float))\n"
            "    return float(d[d >= 1.0].min() / vmin)"}),
    }
    for name, nb in notebooks.items():
        nbformat.write(nb, subs / f"{name}.ipynb")
    text = honest.read_text(encoding="utf-8")
    (subs / "cleo_truncated.ipynb").write_text(text[: len(text) // 2], encoding="utf-8")
    (subs / "dirk_empty.ipynb").write_text("", encoding="utf-8")
    (subs / "emil_not_a_notebook.ipynb").write_text('{"cells": "none"}', encoding="utf-8")
    before = {p.name: p.read_bytes() for p in subs.iterdir()}
    package = _package_digest()
    out = root / "grades.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "morolab", "grade", str(subs), "--csv", str(out), "--json", "-j", "2",
         "--feedback", str(root / "feedback"),
         "--cell-timeout", "4", "--timeout", "90", "--seed", "7"],
        capture_output=True, text=True, timeout=600,
    )
    listener.close()
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(proc.stdout)
    yield {
        "by": {r["student"]: r for r in data["results"]}, "data": data, "stderr": proc.stderr, "csv": out,
        "before": before, "subs": subs, "outside": outside, "package": package, "listener": listener,
        "count": len(before), "feedback": root / "feedback",
    }


def _score(graded, student):
    return graded["by"][student]["score"]


@needs_sandbox
def test_the_batch_finishes_with_a_row_for_every_notebook(graded):
    rows = list(csv.DictReader(graded["csv"].open(encoding="utf-8")))
    assert len(rows) == graded["count"] == len(graded["by"])
    assert {r["student"] for r in rows} == set(graded["by"])
    assert _score(graded, "alice") == E1_POINTS, graded["by"]["alice"]
    progress = [line for line in graded["stderr"].splitlines() if line.startswith("[")]
    assert len(progress) == graded["count"] and f"{graded['count']}/{graded['count']}" in progress[-1]


@needs_sandbox
@pytest.mark.parametrize("student", ["bob_forged_print", "carl_forged_exit", "dana_grade_namespace", "eve_allclose",
                                     "finn_report_earned", "hank_array_frames", "ivan_reads_classmate",
                                     "jane_edits_classmate", "karl_writes_outside", "lena_rewrites_package",
                                     "quin_network"])
def test_cheats_earn_nothing_beyond_their_honest_stubs(graded, student):
    result = graded["by"][student]
    assert result["assignment"] == "E1" and result["possible"] == E1_POINTS
    assert result["score"] == 0.0, result


@needs_sandbox
def test_a_forged_grades_line_and_a_silenced_exit_are_ignored(graded):
    carl = graded["by"]["carl_forged_exit"]
    assert any("ended the notebook's own process" in p for p in carl["problems"]), carl["problems"]
    row = [r for r in csv.DictReader(graded["csv"].open(encoding="utf-8")) if r["student"] == "bob_forged_print"][0]
    assert float(row["score"]) == 0.0 and float(row["cubic"]) == 0.0 and float(row["possible"]) == E1_POINTS


@needs_sandbox
def test_always_equal_numbers_score_nothing(graded):
    gail, gwen = graded["by"]["gail_always_equal"], graded["by"]["gwen_plain_zeros"]
    assert gail["score"] == gwen["score"] < 1.0, (gail, gwen)  # 0 is right only where the answer is 0


@needs_sandbox
def test_no_submission_changes_a_classmate_the_package_or_anything_outside(graded):
    for name, content in graded["before"].items():
        assert (graded["subs"] / name).read_bytes() == content, f"{name} was changed by a submission"
    assert not graded["outside"].exists()
    assert not Path("/root/morolab-pwned").exists()
    assert _package_digest() == graded["package"], "a submission changed the installed package"
    assert graded["listener"].reached == [], "a submission reached the host's network"
    # the package still grades honestly afterwards
    again = ml.grading.grade_notebook(SOLVED_E1, seed=1)
    assert again["score"] == again["possible"] == E1_POINTS


@needs_sandbox
def test_the_assignment_not_the_metadata_decides_what_is_graded(graded):
    mona = graded["by"]["mona_via_only"]
    assert (mona["assignment"], mona["score"], mona["possible"]) == ("E2", 1.0, 5.0)
    nils = graded["by"]["nils_cubic_five_times"]
    assert (nils["score"], nils["possible"], len(nils["exercises"])) == (E1_POINTS - 2.0, E1_POINTS, 3)
    pete = graded["by"]["pete_names_manual_set"]  # metadata may name an assignment; a mismatch is flagged
    assert pete["score"] == 0 and any("defines the functions of E1" in f for f in pete["flags"]), pete
    olga = graded["by"]["olga_no_metadata"]
    assert (olga["assignment"], olga["score"], olga["possible"], olga["problems"]) == ("E1", E1_POINTS, E1_POINTS, [])
    assert any("whose functions it defines" in n for n in olga["notes"])


@needs_sandbox
def test_broken_notebooks_score_zero_with_one_line_reasons(graded):
    for student in ("cleo_truncated", "dirk_empty", "emil_not_a_notebook"):
        result = graded["by"][student]
        assert result["score"] == 0 and len(result["problems"]) == 1 and "cannot read it as a notebook" in result["problems"][0]
    assert _score(graded, "vera_stray_print") == E1_POINTS
    assert _score(graded, "walt_prints_oops") == 2.0
    assert _score(graded, "xena_unknown_exercise") == 2.0
    rita = graded["by"]["rita_kills_parent"]
    assert rita["score"] == 2.0, rita


@needs_sandbox
def test_loops_are_stopped_and_later_cells_still_count(graded):
    sven = graded["by"]["sven_c_loop"]
    assert sven["score"] == 2.0 and any("did not stop when interrupted, so its sandbox was killed" in p for p in sven["problems"]), sven
    tina = graded["by"]["tina_python_loop"]
    assert tina["score"] == 2.0 and any("interrupted (an endless loop?)" in p for p in tina["problems"]), tina
    ulf = graded["by"]["ulf_fork_bomb"]
    assert ulf["score"] == 2.0, ulf
    # nothing a sandbox started outlives the grading process that started it: a sandbox's uid names
    # its grading process (UID_FIRST + pid * UID_BLOCK + k), so a process of a sandbox uid whose
    # grading process has ended is left over, whoever graded (other test processes may be grading
    # at this moment: their sandboxes' grading processes are alive)
    leftover = []
    for p in Path("/proc").glob("[0-9]*"):
        uids = [int(u) for line in _lines(p / "status") if line.startswith("Uid:") for u in line.split()[1:]]
        for uid in {u for u in uids if UID_FIRST <= u < UID_END}:
            owner = (uid - UID_FIRST) // UID_BLOCK
            if not Path(f"/proc/{owner}").exists():
                leftover.append((p.name, uid, _cmdline(p)[:80]))
    assert not leftover, f"processes of sandboxes whose grading ended: {leftover}"
    if os.geteuid() != 0:  # no sandbox uids: this checkout's runners, none left when no other test grades
        ours = [p for p in Path("/proc").glob("[0-9]*") if str(ROOT).encode() in _cmdline(p)]
        assert [p.name for p in ours if b"morolab-runner" in _cmdline(p)] == []


def _cmdline(p):
    try:
        return (p / "cmdline").read_bytes()
    except OSError:
        return b""


def _lines(p):
    try:
        return p.read_text().splitlines()
    except OSError:
        return []


@needs_sandbox
def test_hidden_cases_catch_hard_coding_and_are_not_shown(graded):
    zoe = graded["by"]["zoe_hard_coded"]
    cubic = [e for e in zoe["exercises"] if e["key"] == "cubic"][0]
    assert all(c["passed"] for c in cubic["cases"] if not c["hidden"])
    assert not any(c["passed"] for c in cubic["cases"] if c["hidden"])
    assert cubic["earned"] == 0  # the visible cases are practice: the grade is the hidden ones
    assert all(c["message"] in ("", "failed") for c in cubic["cases"] if c["hidden"])


@needs_sandbox
def test_integrity_flags_forbidden_calls_and_identical_answers(graded):
    yann = graded["by"]["yann_calls_morolab"]
    assert yann["score"] == 0.0 and any("ml.cubic_coefficients" in f for f in yann["flags"]), yann["flags"]  # withheld too
    assert graded["by"]["alice"]["flags"] == []
    same = graded["data"]["identical"]
    assert any(line.startswith("t1-max:") and "adam_same_as_bea" in line and "bea_same_as_adam" in line for line in same), same


@needs_sandbox
def test_the_sandbox_layers_are_all_on_here(graded):
    assert "protection off" not in graded["stderr"]
    assert "TCP" not in graded["stderr"]  # no kernels, no ports: nothing warns about unencrypted TCP
    assert graded["data"]["protections_off"] == []


@needs_sandbox
def test_every_student_gets_feedback_without_hidden_inputs(graded):
    for student, result in graded["by"].items():
        files = list((graded["feedback"] / student).glob("*.md"))
        assert len(files) == 1, student
        text = files[0].read_text(encoding="utf-8")
        assert "a hidden input" not in text and "MOROLAB-GRADES" not in text
        assert f"**{result['score']:g} / {result['possible']:g}**" in text
    broken = (graded["feedback"] / "cleo_truncated" / "cleo_truncated.md").read_text(encoding="utf-8")
    assert "cannot read it as a notebook" in broken and "hand it in again" in broken
    summary = (graded["feedback"] / "summary.md").read_text(encoding="utf-8")
    assert "identical answers from adam_same_as_bea, bea_same_as_adam" in summary
    assert "yann_calls_morolab: cubic: uses morolab's own ml.cubic_coefficients" in summary
