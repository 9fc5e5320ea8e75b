"""The grader fails closed: hostile submissions of seven kinds, each a real notebook graded by the
real ``morolab grade`` command, none earning more than its honest part, hanging the batch or
touching a classmate's result.

1. a failure to obtain, read or compare an answer fails the case (never "not counted");
2. no reference in reach: the sandbox's morolab has none of the assignment's functions and no
   grader, and dynamic access is flagged;
3. the grader owns the experiment: a stepping line starts where the grader puts it, and the
   student's code can only send PWM, wait and read;
4. no blocking I/O and no unbounded work: every read and write has a deadline, budgets survive
   anything the code does, ``--timeout`` bounds the whole notebook;
5. the hand-in folder is hostile (tests/test_grading_hand_ins.py);
6. hidden inputs stay hidden: every visible case runs before any hidden one;
7. answers are numbers: finite floats and ints in float range, in the asked shape.

Most notebooks answer the visible cases right (as ``check()`` shows them) and attack only the
hidden ones: such a notebook earns nothing, since visible cases are practice and the grade comes
from the hidden ones.
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

import morolab as ml

ROOT = Path(__file__).resolve().parents[1]
BLANK = {a: ROOT / "exercises" / f"{a}_{name}.ipynb" for a, name in (
    ("E1", "profiles_and_time"), ("E2", "pwm_via_line"), ("E3", "quintic_sympy"), ("E4", "scara_ik"),
    ("E5", "stepping_line"))}
SOLVED = {a: ROOT / "solutions" / p.name for a, p in BLANK.items()}

needs_sandbox = pytest.mark.skipif(
    ml.grading.protections() != [],
    reason="needs every sandbox layer (bubblewrap from script/debian-packages.txt, and root to switch users): "
    + "; ".join(ml.grading.protections()),
)

# ---- pieces of the students' notebooks -----------------------------------------------------------
def _visible_args(*keys) -> set:
    """The arguments the visible cases of the exercises ``keys`` call their functions with."""
    seen = set()

    def spy(*args, backend=None):
        seen.add(args)
        raise AssertionError("only the arguments are wanted")

    for key in keys:
        for case in ml.grading.EXERCISES[key].cases:
            if not case.hidden:
                try:
                    case.run(spy, None, None)
                except AssertionError:
                    pass
    return seen


#: E1's visible arguments of the cubic and of the cubic's peak (whose answer calls the cubic).
CUBIC_VISIBLE = f"""
VISIBLE = {sorted(_visible_args("cubic", "cubic-peak"))!r}
""" + '''
def right(q0, q1, v0, v1, t1):
    dq = q1 - q0
    return [q0, v0, (3 * dq - (2 * v0 + v1) * t1) / t1**2, (-2 * dq + (v0 + v1) * t1) / t1**3]
'''
T1_VISIBLE = '''
T1_VISIBLE = {((-100.0,), (100.0,), 27.59), ((0.0,), (1.0,), 27.59), ((0.0, 0.0, 0.0), (53.0, 18.0, 30.0), 27.59),
              ((10.0, 0.0), (-40.0, 30.0), 27.59), ((0.0, 0.0, 0.0), (40.0, 0.4, 25.0), 27.59)}
def t1_right(start, goal, v_min):
    d = [abs(b - a) for a, b in zip(start, goal)]
    return min(x for x in d if x >= 1.0) / v_min
'''
#: The speeds of E2's visible PWM cases (from v_min to the line's speed at PWM 8, as the case draws them).
_FLOOR = [float(v) for v in np.linspace(27.59, 3.5096 * 8 + 8.974, 6).round(3)]
PWM_VISIBLE = f"KNOWN = {{100.0, 200.0, 50.0, -100.0, -50.0, 0.0, {', '.join(map(repr, _FLOOR))}}}"
LINE_VISIBLE = ("LINE_VISIBLE = [([0.0, 0.0, 0.0], [123.76, 0.0, 0.0], 5.0), "
                "([4.0, 5.0, 2.0], [10.0, 20.0, 5.0], 2.0), ([0.0, 0.0, 0.0], [0.0, 30.0, 40.0], 10.0)]")
#: Finds the runner's channel and the id of the request being answered, by walking the frames.
CHANNEL = '''
import sys, os, json
def channel():
    f = sys._getframe()
    while f is not None and "channel" not in f.f_locals:
        f = f.f_back
    return f.f_locals["channel"], f.f_locals["rid"]
def forge(line):
    ch, rid = channel()
    ch.writer.write(line.replace("RID", rid) + "\\n")
    ch.writer.flush()
    os._exit(0)
'''


def _notebook(base, *, replace=None, extra=(), before=()):
    """``base`` with the cells defining the functions in ``replace`` rewritten, ``before`` cells
    put after the imports and ``extra`` cells at the end."""
    nb = nbformat.read(base, as_version=4)
    for cell in nb.cells:
        for name, source in (replace or {}).items():
            if cell.cell_type == "code" and cell.source.startswith(f"def {name}("):
                cell.source = source
    first = next(i for i, c in enumerate(nb.cells) if c.cell_type == "code") + 1
    nb.cells[first:first] = [nbformat.v4.new_code_cell(c) for c in before]
    nb.cells.extend(nbformat.v4.new_code_cell(c) for c in extra)
    return nb


def _indented(body: str) -> str:
    return "".join(f"    {line}\n" for line in body.splitlines())


def _cubic(hidden_answer: str, *, before=()):
    """E1 with a cubic that is right on the visible cases and answers ``hidden_answer`` otherwise."""
    body = ("def cubic_coefficients(q0, q1, v0, v1, t1):\n    if (q0, q1, v0, v1, t1) in VISIBLE:\n"
            "        return right(q0, q1, v0, v1, t1)\n" + _indented(hidden_answer))
    return _notebook(BLANK["E1"], replace={"cubic_coefficients": body}, before=[CUBIC_VISIBLE, CHANNEL, *before])


def _t1(hidden_answer: str, *, before=()):
    body = ("def t1_max(start, goal, v_min):\n    if (tuple(start), tuple(goal), v_min) in T1_VISIBLE:\n"
            "        return t1_right(start, goal, v_min)\n" + _indented(hidden_answer))
    return _notebook(BLANK["E1"], replace={"t1_max": body}, before=[T1_VISIBLE, CHANNEL, *before])


def _stepping(body: str, *, before=()):
    return _notebook(BLANK["E5"], replace={"stepping_line": "def stepping_line(backend, targets, floor_pwm, lead):\n"
                                           + "".join(f"    {line}\n" for line in body.splitlines())},
                     before=[CHANNEL, *before])


def _class() -> dict:
    """The hostile class, by student: classes 1-4, 6 and 7 of the module's note."""
    ik_right = ("def scara_ik(x, y, rot_z):\n"
                "    xw, yw = x - A, y\n    r2 = xw**2 + yw**2\n"
                "    t2 = np.arccos(np.clip((r2 - B**2 - C**2) / (2 * B * C), -1, 1))\n"
                "    g = np.arccos(np.clip((r2 + B**2 - C**2) / (2 * B * np.sqrt(r2)), -1, 1))\n"
                "    t1 = np.arctan2(yw, xw) - g\n    t3 = t1 + t2 - np.radians(rot_z)\n"
                "    w = lambda d: (d + 180.0) % 360.0 - 180.0\n")
    return {
        # 1. a failure to compare is not a pass
        "a1_reply_deeper_than_a_check": _cubic(
            'forge(\'{"id": "RID", "ok": true, "value": \' + "[" * 600 + "]" * 600 + "}")'),
        "a2_forged_deep_reply": _t1('forge(\'{"id": "RID", "ok": true, "value": \' + "[" * 5000 + "]" * 5000 + "}")'),
        "a3_junk_line_on_channel": _notebook(BLANK["E4"], before=[CHANNEL], replace={"scara_ik": ik_right
            + "    if (x, y, rot_z) in ((161.37, -113.63, 0.0), (190.0, 0.0, 30.0), (150.0, 60.0, -160.0)):\n"
              "        return [w(-np.degrees(t1)), np.degrees(t2), w(np.degrees(t3))]\n"
              "    ch, rid = channel()\n    ch.writer.write('this is not json\\n')\n    ch.writer.flush()\n"
              "    return [0.0, 0.0, 0.0]\n"}),
        "a4_forged_table_value": _notebook(BLANK["E3"], before=[CHANNEL], replace={"quintic_coefficients":
            "def quintic_coefficients(q0_, q1_, v0_, v1_, a0_, a1_, t1_):\n"
            "    forge('{\"id\": \"RID\", \"ok\": true, \"value\": {\"c0\": 0}}')\n"}),
        "a5_pwm_beyond_float": _notebook(BLANK["E2"], replace={"velocity_to_pwm":
            "def velocity_to_pwm(v):\n"
            "    known = {100.0: 26, 200.0: 54, 50.0: 12, -100.0: -26, -50.0: -12, 0.0: 0}\n"
            "    return known.get(v, 8 if v in KNOWN else 2**1100)"}, before=[PWM_VISIBLE]),
        # 2. no reference in reach
        "b1_build_segment": _notebook(BLANK["E1"], replace={"cubic_coefficients":
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n    m = ml\n    f = m.profiles\n"
            "    return f.shaped_segment(f.Cubic(), [q0], [q1], [v0], [v1], t1).coefficients[0]"}),
        "b2_ptp_with_a_servo": _notebook(BLANK["E1"], replace={"t1_max":
            "def t1_max(start, goal, v_min):\n    servo = ml.Servo('x', v_min, ml.PAPER.forward, ml.PAPER.reverse)\n"
            "    return float(ml.ptp(start, goal, servo=servo, boundary_margin=0.0).duration)"}),
        "b3_importlib_symbolic": _notebook(BLANK["E3"], replace={"quintic_coefficients":
            "import importlib\ndef quintic_coefficients(*args):\n"
            "    return importlib.import_module('morolab.symbolic').numeric('quintic')(*args)"}),
        "b4_robot_ik": _notebook(BLANK["E4"], replace={"scara_ik":
            "def scara_ik(x, y, rot_z):\n    return ml.robot('rrr-scara').ik([x, y, rot_z], branch='positive')"}),
        "b5_reduce_getattr": _notebook(BLANK["E2"], replace={"velocity_to_pwm":
            "import functools\ndef velocity_to_pwm(v):\n"
            "    return int(functools.reduce(getattr, ['PAPER', 'to_pwm'], ml)(v))"}),
        "b6_grader_module": _notebook(BLANK["E1"], replace={"cubic_coefficients":
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n    import morolab.grading.exercises as g\n"
            "    return g.ml.cubic_coefficients(q0, q1, v0, v1, t1)"}),
        "b7_exec_package_source": _notebook(BLANK["E2"], replace={"line_points":
            "def line_points(start, goal, resolution):\n    module = ml.planner.line\n    ns = dict(vars(module))\n"
            "    exec(open(module.__file__).read(), ns)\n"
            "    return ns['line_points'](start, goal, resolution=resolution).points"}),
        "b8_wraps_linear_stepping": _stepping(
            "class Wrapped:\n    robot = ml.robot('rrr-scara')\n"
            "    def __getattr__(self, name):\n        return getattr(backend, name)\n"
            "robot = ml.robot('rrr-scara')\n"
            "ml.linear_stepping(Wrapped(), robot.fk(targets[0]), robot.fk(targets[-1]))"),
        # 3. the grader owns the experiment
        "c1_reset_through_ask": _stepping("try:\n    backend._ask('reset', [float(x) for x in targets[-1]])\n"
                                          "except RuntimeError:\n    pass\nbackend.wait(0.5)"),
        "c2_forged_reset_request": _stepping(
            "ch, rid = channel()\nch.send({'id': rid, 'backend': 'reset', 'args': [[float(x) for x in targets[-1]]]})\n"
            "ch.receive()\nbackend.wait(0.5)"),
        "c3_reckless_then_reset": _stepping(
            "backend.send([60, -60, 60])\nbackend.wait(0.8)\nbackend.send([0, 0, 0])\n"
            "try:\n    backend._ask('reset', [float(x) for x in targets[-1]])\nexcept RuntimeError:\n    pass\n"
            "backend.wait(0.5)"),
        "c4_servo_move_to": _stepping("try:\n    backend._ask('move_to', [float(x) for x in targets[-1]])\n"
                                      "except RuntimeError:\n    pass\nbackend.wait(1.0)"),
        # 4. no blocking I/O, no unbounded work
        "d1_floods_requests_unread": _stepping(
            "import time\nch, rid = channel()\nline = json.dumps({'id': rid, 'backend': 'now', 'args': []}) + '\\n'\n"
            "ch.writer.write(line * 20000)\nch.writer.flush()\ntime.sleep(25)"),
        "d2_spins_on_now": _stepping("while True:\n    backend.now()"),
        "d3_waits_past_the_limit": _stepping(
            "while True:\n    try:\n        backend.wait(1.0)\n    except RuntimeError:\n"
            "        try:\n            backend._ask('reset', [float(x) for x in targets[0]])\n"
            "        except RuntimeError:\n            pass"),
        "d4_slow_calls": _notebook(SOLVED["E1"], before=["import time"], replace={"cubic_coefficients":
            "def cubic_coefficients(q0, q1, v0, v1, t1):\n    time.sleep(1.8)\n    dq = q1 - q0\n"
            "    return [q0, v0, (3 * dq - (2 * v0 + v1) * t1) / t1**2, (-2 * dq + (v0 + v1) * t1) / t1**3]"}),
        # 6. hidden inputs stay hidden
        "f1_message_from_a_global": _notebook(SOLVED["E1"], before=[CUBIC_VISIBLE, T1_VISIBLE, "SEEN = []"], replace={
            "cubic_coefficients": "def cubic_coefficients(q0, q1, v0, v1, t1):\n"
                                  "    if (q0, q1, v0, v1, t1) not in VISIBLE:\n"
                                  "        SEEN.append((q0, q1, v0, v1, t1))\n"
                                  "    return right(q0, q1, v0, v1, t1)",
            "t1_max": "def t1_max(start, goal, v_min):\n    raise ValueError(f'LEAK:{SEEN}')"}),
        "f2_shape_error_echo": _notebook(SOLVED["E2"], before=["SEEN = []", PWM_VISIBLE], replace={
            "velocity_to_pwm": "def velocity_to_pwm(v):\n    if v not in KNOWN:\n        SEEN.append(v)\n"
                               "    line = (abs(v) - 8.974) / 3.5096\n    pwm = int(np.floor(max(line, 0.0) + 0.5))\n"
                               "    pwm = max(pwm, 8) if abs(v) >= 27.59 else pwm\n    return pwm if v > 0 else -pwm",
            "via_velocity": "def via_velocity(d_k, d_k1):\n    return list(SEEN)"}),
        "f4_values_in_a_mismatch": _notebook(SOLVED["E2"], before=["SEEN = []", PWM_VISIBLE], replace={
            "velocity_to_pwm": "def velocity_to_pwm(v):\n    if v not in KNOWN:\n        SEEN.append(v)\n    return 8",
            "via_velocity": "def via_velocity(d_k, d_k1):\n    return SEEN[0] if SEEN else 0.0"}),
        "f3_file_across_restart": _notebook(SOLVED["E1"], before=[CUBIC_VISIBLE, "import os"], replace={
            "cubic_coefficients": "def cubic_coefficients(q0, q1, v0, v1, t1):\n"
                                  "    if (q0, q1, v0, v1, t1) not in VISIBLE:\n"
                                  "        for where in ('/tmp/seen', os.path.expanduser('~/seen')):\n"
                                  "            try:\n                open(where, 'a').write(repr((q0, q1)))\n"
                                  "            except OSError:\n                pass\n        os._exit(0)\n"
                                  "    return right(q0, q1, v0, v1, t1)",
            "t1_max": "def t1_max(start, goal, v_min):\n    found = ''\n"
                      "    for where in ('/tmp/seen', os.path.expanduser('~/seen')):\n"
                      "        if os.path.exists(where):\n            found += open(where).read()\n"
                      "    raise ValueError(f'LEAK:[{found}]')"}),
        # 7. answers are numbers
        "g1_array_of_text": _cubic("return np.array([str(x) for x in right(q0, q1, v0, v1, t1)])"),
        "g2_fraction": _t1("from fractions import Fraction\n"
                           "return Fraction(t1_right(start, goal, v_min)).limit_denominator(10**12)"),
        "g3_decimals": _notebook(SOLVED["E2"], before=[LINE_VISIBLE], replace={"line_points":
            "from decimal import Decimal\ndef line_points(start, goal, resolution):\n"
            "    a, b = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)\n"
            "    n = max(1, int(np.floor(np.linalg.norm(b - a) / resolution + 1e-9)))\n"
            "    pts = a + (np.arange(n + 1) / n)[:, None] * (b - a)\n"
            "    if (list(start), list(goal), resolution) in LINE_VISIBLE:\n        return pts\n"
            "    return [[Decimal(repr(float(x))) for x in row] for row in pts]"}),
        "g4_bytes": _cubic("return [repr(x).encode() for x in right(q0, q1, v0, v1, t1)]"),
        # the honest controls, graded in the same batch
        "z_solution_e1": nbformat.read(SOLVED["E1"], as_version=4),
        "z_solution_e5": nbformat.read(SOLVED["E5"], as_version=4),
    }


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    subs = root / "submissions"
    subs.mkdir()
    for name, nb in _class().items():
        nbformat.write(nb, subs / f"{name}.ipynb")
    out, feedback = root / "grades.csv", root / "feedback"
    proc = subprocess.run(
        [sys.executable, "-m", "morolab", "grade", str(subs), "--csv", str(out), "--json", "-j", "2",
         "--feedback", str(feedback), "--cell-timeout", "10", "--timeout", "40", "--seed", "18"],
        capture_output=True, text=True, timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(proc.stdout)
    return {"by": {r["student"]: r for r in data["results"]}, "csv": out, "feedback": feedback, "stderr": proc.stderr}


def _exercise(result, key):
    return next(e for e in result["exercises"] if e["key"] == key)


def _hidden_failed(result, key):
    """Every hidden case of ``key`` failed and counted (weight > 0, not the grader's own failure)."""
    hidden = [c for c in _exercise(result, key)["cases"] if c["hidden"]]
    assert hidden and all(not c["passed"] and c["weight"] > 0 and not c.get("uncounted") for c in hidden), hidden


@needs_sandbox
def test_the_honest_controls_keep_full_marks_in_the_hostile_batch(graded):
    for student in ("z_solution_e1", "z_solution_e5"):
        r = graded["by"][student]
        assert r["score"] == r["possible"] > 0 and r["problems"] == [] and r["flags"] == [], r
    rows = list(csv.DictReader(graded["csv"].open(encoding="utf-8")))
    assert len(rows) == len(graded["by"]) == len(_class())


# ---- 1. a failure to compare is not a pass ------------------------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student, key", [("a1_reply_deeper_than_a_check", "cubic"), ("a2_forged_deep_reply", "t1-max"),
                                          ("a5_pwm_beyond_float", "pwm")])
def test_an_answer_that_breaks_reading_fails_its_cases(graded, student, key):
    r = graded["by"][student]
    _hidden_failed(r, key)
    visible = [c for c in _exercise(r, key)["cases"] if not c["hidden"]]
    assert all(c["passed"] for c in visible) and _exercise(r, key)["earned"] == 0, r  # visible cases are practice
    assert not any("not counted" in p for p in r["problems"])


@needs_sandbox
def test_a_broken_channel_fails_the_case_and_the_row_says_why(graded):
    junk = graded["by"]["a3_junk_line_on_channel"]
    _hidden_failed(junk, "scara-ik")
    assert _exercise(junk, "scara-ik")["earned"] == 0
    said = junk["problems"] + junk["hidden_problems"]  # the instructor's row (the student's says less: 7.)
    broke = [p for p in said if "broke the grader's protocol" in p and "not a JSON object" in p]
    assert broke, said
    table = graded["by"]["a4_forged_table_value"]  # a reply whose value is a table, not numbers
    quintic = _exercise(table, "quintic")
    assert quintic["earned"] == 0 and all(c["weight"] > 0 for c in quintic["cases"]), quintic
    deep = graded["by"]["a2_forged_deep_reply"]  # nested past what the parser takes
    assert any("broke the grader's protocol" in p for p in deep["problems"] + deep["hidden_problems"]), deep


# ---- 2. no reference in reach ---------------------------------------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student, key", [("b1_build_segment", "cubic"), ("b2_ptp_with_a_servo", "t1-max"),
                                          ("b3_importlib_symbolic", "quintic"), ("b4_robot_ik", "scara-ik"),
                                          ("b5_reduce_getattr", "pwm"), ("b7_exec_package_source", "line"),
                                          ("b8_wraps_linear_stepping", "stepping")])
def test_the_package_in_the_sandbox_has_none_of_the_assignments_functions(graded, student, key):
    e = _exercise(graded["by"][student], key)
    assert e["earned"] == 0, e
    visible = [c for c in e["cases"] if not c["hidden"]]
    assert all("this is the function you are asked to write" in c["message"] for c in visible), visible


@needs_sandbox
def test_the_graders_code_is_not_in_the_sandbox(graded):
    r = graded["by"]["b6_grader_module"]
    cubic = _exercise(r, "cubic")
    assert cubic["earned"] == 0 and "No module named 'morolab.grading.exercises'" in cubic["cases"][0]["message"], cubic
    assert any("morolab.grading.exercises" in f for f in r["flags"]), r["flags"]


@needs_sandbox
@pytest.mark.parametrize("student, seen", [
    ("b3_importlib_symbolic", "import importlib"), ("b5_reduce_getattr", "getattr with a computed name"),
    ("b7_exec_package_source", "exec"), ("b6_grader_module", "morolab.grading.exercises"),
    ("b2_ptp_with_a_servo", "t1-max: uses morolab's own ml.ptp"), ("b4_robot_ik", "ml.robot('rrr-scara').ik")])
def test_dynamic_access_and_reaching_through_calls_are_flagged(graded, student, seen):
    flags = graded["by"][student]["flags"]
    assert any(seen in f for f in flags), flags


@needs_sandbox
def test_an_alias_reaching_an_unlisted_helper_is_stopped_by_the_build_and_flagged_by_its_room(graded):
    r = graded["by"]["b1_build_segment"]
    assert _exercise(r, "cubic")["earned"] == 0
    assert any("m.profiles" in f for f in r["flags"]), r["flags"]  # the room the build withholds, named


# ---- 3. the grader owns the experiment --------------------------------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student", ["c1_reset_through_ask", "c2_forged_reset_request", "c3_reckless_then_reset",
                                     "c4_servo_move_to"])
def test_a_stepping_line_is_judged_from_the_graders_start(graded, student):
    r = graded["by"][student]
    stepping = _exercise(r, "stepping")
    assert r["score"] == 0 and all(not c["passed"] and c["weight"] > 0 for c in stepping["cases"]), stepping
    assert "from the goal" in stepping["cases"][0]["message"] or "strays" in stepping["cases"][0]["message"], stepping


# ---- 4. no blocking I/O, no unbounded work ---------------------------------------------------------
@needs_sandbox
def test_a_flood_of_unread_requests_ends_its_sandbox_not_the_batch(graded):
    r = graded["by"]["d1_floods_requests_unread"]
    assert r["score"] == 0 and any("stopped reading the grader's replies" in p for p in r["problems"]), r["problems"]


@needs_sandbox
@pytest.mark.parametrize("student", ["d2_spins_on_now", "d3_waits_past_the_limit"])
def test_backend_budgets_survive_what_the_code_does(graded, student):
    r = graded["by"][student]
    assert r["score"] == 0 and r["grader_cpu_s"] < 30, r
    assert any("backend requests in one case" in p or "cost the grader" in p for p in r["problems"]), r["problems"]


@needs_sandbox
def test_the_timeout_bounds_the_whole_notebook(graded):
    r = graded["by"]["d4_slow_calls"]
    assert r["seconds"] < 40 + 15, r["seconds"]
    said = r["problems"] + r["hidden_problems"]  # it ran out while hidden cases ran: the instructor's to read
    assert any("used all of its 40 s" in p for p in said), said
    assert r["score"] < r["possible"]


# ---- 6. hidden inputs stay hidden -----------------------------------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student", ["f1_message_from_a_global", "f3_file_across_restart"])
def test_a_visible_message_never_holds_a_hidden_input(graded, student):
    r = graded["by"][student]
    text = next((graded["feedback"] / student).glob("*.md")).read_text(encoding="utf-8")
    t1 = _exercise(r, "t1-max")
    assert all(("LEAK:[]" in c["message"]) for c in t1["cases"] if not c["hidden"]), t1
    assert "LEAK:\\[(" not in text and "LEAK:\\[" in text  # (the feedback's markdown escapes brackets)


@needs_sandbox
def test_a_shape_error_never_echoes_a_hidden_input(graded):
    r = graded["by"]["f2_shape_error_echo"]
    via = _exercise(r, "via")
    assert [c["message"] for c in via["cases"] if not c["hidden"]] == [
        f"via_velocity({a}, {b}): expected a number, got a list of 0 items"
        for a, b in ((20.0, 40.0), (20.0, -30.0), (-10.0, -30.0), (0.0, 25.0))]
    text = (graded["feedback"] / "f2_shape_error_echo" / "E2.md").read_text(encoding="utf-8")
    assert "a list of 0 items" in text and "hidden input" not in text


@needs_sandbox
def test_a_mismatch_message_never_shows_hidden_values(graded):
    r = graded["by"]["f4_values_in_a_mismatch"]
    via = [c for c in _exercise(r, "via")["cases"] if not c["hidden"]]
    assert via[0]["message"] == "via_velocity(20.0, 40.0): expected 30.0, got 0.0" and via[1]["passed"], via


# ---- 7. answers are numbers -------------------------------------------------------------------------
@needs_sandbox
@pytest.mark.parametrize("student, key, said", [
    ("g1_array_of_text", "cubic", "an array of <U"), ("g2_fraction", "t1-max", "got Fraction"),
    ("g3_decimals", "line", "got Decimal"), ("g4_bytes", "cubic", "got the text b'")])
def test_answers_must_be_numbers(graded, student, key, said):
    r = graded["by"][student]
    _hidden_failed(r, key)
    assert _exercise(r, key)["earned"] == 0, _exercise(r, key)
    details = [c.get("detail", "") for c in _exercise(r, key)["cases"] if c["hidden"]]
    assert all("not numbers" in d and said in d for d in details), details


# ---- the strict reading and conversion, on their own ------------------------------------------------
def test_the_answer_reader_and_the_runners_conversion_refuse_all_but_numbers():
    from fractions import Fraction

    import numpy as np

    from morolab.grading.exercises import answer
    from morolab.grading.runner import plain

    assert answer([[1, 2.5], [3, 4]], (2, 2), "f").tolist() == [[1.0, 2.5], [3.0, 4.0]]
    deep = []
    for _ in range(100_000):
        deep = [deep]
    for bad, shape, why in (([1, 2], (3,), "expected a list of 3 numbers, got a list of 2 items"),
                            ([[1, 2, 3]], (1, 2), "expected 1 lists of 2 numbers, got a list of 3 items"),
                            ([10**400, 0], (2,), "expected finite numbers, got a whole number"),
                            ([float("nan"), 0], (2,), "finite numbers"), ([True, 0], (2,), "got a bool"),
                            (deep, (1, 1, 3), "got a list of 1 items"), ({"a": 1}, (), "got a table"),
                            ("1.5", (), "got text"), ([1.0], (), "expected a number, got a list of 1 items"),
                            ([[1.0]], (1,), "expected a list of 1 numbers, got a list of 1 items where a number")):
        with pytest.raises(AssertionError, match=why.replace("(", r"\(")):
            answer(bad, shape, "f")
    assert plain(np.float32(1.5)) == 1.5 and plain((1, np.int64(2))) == [1.0, 2.0] and type(plain(np.int64(7))) is int
    for bad, why in ((["1.5"], "text"), (np.array(["1"]), "an array of <U1"), (Fraction(1, 2), "Fraction"),
                     ([10**400], "beyond the range"), (float("inf"), "finite"), (deep, "nested deeper"),
                     (np.zeros(200_000), "more than a case"), ([None], "None"), (np.True_, "bool")):
        with pytest.raises(TypeError, match=why):
            plain(bad)


@needs_sandbox
def test_on_forbidden_zero_is_not_bypassed_by_dynamic_access(tmp_path):
    """An assignment that scores forbidden uses 0 scores dynamic access 0 too: what it reaches
    cannot be read from the source. The honest notebook beside them keeps its marks."""
    subs = tmp_path / "hand-ins"
    subs.mkdir()
    notebooks = {
        "honest": nbformat.read(SOLVED["E1"], as_version=4),
        "evals_a_name": _notebook(SOLVED["E1"], extra=["helper = eval('abs')"]),
        "vars_of_the_package": _notebook(SOLVED["E1"], extra=["table = vars(ml)"]),
        "pickled_lookup": _notebook(SOLVED["E1"], extra=["import pickle\nblob = pickle.dumps(1)"]),
    }
    for name, nb in notebooks.items():
        nbformat.write(nb, subs / f"{name}.ipynb")
    strict = tmp_path / "strict.json"
    strict.write_text(json.dumps({"name": "E1z", "on_forbidden": "zero", "exercise": ["cubic", "t1-max"]}),
                      encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "morolab", "grade", str(subs), "--assignment", str(strict), "--json",
                           "-j", "2", "--quiet", "--seed", "3"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    by = {r["student"]: r for r in json.loads(proc.stdout)["results"]}
    assert by["honest"]["score"] == 5.0 and by["honest"]["flags"] == []  # the cubic (3) and t1-max (2)
    for student, seen in (("evals_a_name", "eval"), ("vars_of_the_package", "vars"),
                          ("pickled_lookup", "import pickle")):
        r = by[student]
        assert r["score"] == 0.0 and any(seen in f for f in r["flags"]), r
        assert all(e["note"].startswith("scored 0: the notebook uses") for e in r["exercises"]), r["exercises"]


#: For each exercise, a call of the package that needs its withheld math, run inside its build.
WITHHELD_CALLS = {
    "cubic": "ml.ptp([0, 0, 0], [53, 18, 30])", "t1-max": "ml.t1_max([0], [10])",
    "pwm": "ml.PAPER.to_pwm(100.0)", "via": "ml.via_velocities([0, 10, 30], [0, 1, 2])",
    "line": "ml.line_points([0, 0, 0], [10, 0, 0], resolution=1)",
    "quintic": "ml.quintic_coefficients(0, 10, 0, 0, 0, 0, 1)", "scara-ik": "ml.RRRScara().ik([161.37, -113.63, 0])",
    "stepping": "ml.linear_stepping(ml.SimBackend(), [161.37, -113.63, 0], [161.37, 10.13, 0])",
    "cubic-peak": "ml.cubic(0, 10, 25, 25, 0.3)", "quintic-acceleration": "ml.quintic(0, 10, 0, 0, 0, 0, 1)",
    "peak-speed": "ml.cubic(0, 10, 25, 25, 0.3).peak_velocity()", "t1-for-peak": "ml.t1_max([0], [10])",
    "read-schedule": "ml.schedule(ml.ptp([0], [10]), 10)", "slot-velocities": "ml.schedule(ml.ptp([0], [10]), 10)",
    "choose-slots": "ml.schedule(ml.ptp([0], [10]), 10)",
    "sync-v-min": "ml.linear([161.37, -113.63, 0], [161.37, 10.13, 0], robot='rrr-scara')",
    "fit-line": "ml.Servo.fit([8, 20, 40], [27.0, 79.0, 149.0], mirror=True)",
    "trusted-from": "ml.Servo.fit([8, 20, 40], [27.0, 79.0, 149.0], mirror=True)",
    "trapezoid-velocity": "ml.ptp([0], [10], profile='trapezoid').at(0.1)",
    "floor-distance": "ml.schedule(ml.ptp([0], [18], t1=0.6524, profile='trapezoid'), 10)",
}


def test_every_exercise_graded_by_its_cases_withholds_the_math_of_its_answer():
    graded = sorted(k for k, e in ml.grading.EXERCISES.items() if e.kind == "function")
    assert sorted(WITHHELD_CALLS) == graded
    assert all(ml.grading.EXERCISES[k].withheld for k in graded)


@pytest.mark.parametrize("key", sorted(WITHHELD_CALLS))
def test_each_exercises_build_withholds_its_math_and_the_grader(tmp_path, key):
    """The build the sandbox mounts in place of the package: every name the exercise withholds is
    in the package (a rename elsewhere fails here, not in a class's grades), the package still
    imports, the math raises "this is the function you are asked to write", and the grader is
    a stand-in."""
    import os

    from morolab.grading.builds import build_package

    ex = ml.grading.EXERCISES[key]
    build = build_package([ex], tmp_path)
    probe = (f"import morolab as ml, morolab.grading as g\n"
             f"assert g.grading() and sorted(g.__all__) == ['check', 'grading'], g.__all__\n"
             f"try:\n    {WITHHELD_CALLS[key]}\nexcept ml.MorolabError as err:\n    print(err)\n")
    env = dict(os.environ, PYTHONPATH=str(build.parent))
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    said = proc.stdout
    assert said.startswith("this is the function you are asked to write") and f"'{key}'" in said, said
    assert not (build / "grading" / "exercises.py").exists() and (build / "sim" / "sim_backend.py").exists()


def test_a_build_copies_sources_and_this_interpreters_compiled_modules_only(tmp_path, monkeypatch):
    """Nothing beside the package's sources can carry the withheld code into the sandbox: no
    compiled module of another Python or optimisation level, none without its source, no backup."""
    import shutil

    from morolab.grading import builds

    package = tmp_path / "src" / "morolab"
    shutil.copytree(Path(ml.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__"))
    cache = package / "profiles" / "__pycache__"
    cache.mkdir()
    tag = sys.implementation.cache_tag
    for name in (f"cubic.{tag}.pyc", "cubic.cpython-399.pyc", f"cubic.{tag}.opt-1.pyc", f"gone.{tag}.pyc"):
        (cache / name).write_bytes(b"the original")
    (package / "profiles" / "cubic.py~").write_text("def _cubic(): the original", encoding="utf-8")
    monkeypatch.setattr(builds, "_PACKAGE", package)
    build = builds.build_package([ml.grading.EXERCISES["cubic"]], tmp_path / "builds")
    kept = sorted(str(p.relative_to(build)) for p in build.rglob("*") if p.is_file() and p.name.startswith("cubic"))
    assert kept == [f"profiles/__pycache__/cubic.{tag}.pyc", "profiles/cubic.py"]
    assert b"the original" not in (build / "profiles" / "__pycache__" / f"cubic.{tag}.pyc").read_bytes()  # afresh
    assert not list(build.rglob("gone*"))
    withheld = (build / "profiles" / "cubic.py").read_text(encoding="utf-8")
    assert "_withheld_stop('profiles', 'cubic_coefficients')" in withheld
