"""The lessons as a course: what each one promises, asks and quotes.

- Lesson 0's table names every notebook in notebooks/, and names no notebook that is not there.
- Each core lesson opens with its outcomes, asks at least three checked questions (cells tagged
  ``question``), ends with a "Next" line and holds at most 1,000 words of text; no paragraph of more
  than 20 words is repeated across three or more lessons; no code line is wider than the editor.
- Every question a lesson asks is in the question bank, and the bank asks nothing no lesson asks.
- Run in a real kernel, every question cell of the shipped notebook says "not yet answered", and the
  same cell with its model answer filled in says "right"; the lesson's own check cell, which holds
  the numbers its text quotes against the computation, passes, and each of those numbers is in the
  text as printed.
- Slips a reader found once stay fixed (each pinned below with what was wrong).
"""

from __future__ import annotations

import ast
import json
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: The core lessons: the course (lesson 0 says so); the others are optional.
CORE = ["01_morobot_and_motors", "01a_inverse_kinematics", "02_cubic_polynomials", "03_quintic_polynomials",
        "04_synchronisation", "05_motor_control", "06_continuous_ptp", "07_linear_movement"]
#: Optional lessons that get the core's treatment all the same (outcomes, checked questions, a path).
TREATED = [*CORE, "11_other_profiles"]
MAX_WORDS = 1000
#: The widest code line a student reads (characters): the editor's width at 1366 px with the file
#: browser open is about 115 characters of JupyterLab's code font; the browser test measures it.
MAX_CODE_LINE = 99

#: Model answers, as a student would type them (formulas, not the bank's own computation).
SOLUTIONS = {
    "L0.1": "18 / 27.59",
    "L1.1": "50 / 1.812",
    "L1.2": "(27.59 - 8.974) / 3.5096",
    "L1.3": "27.59",
    "L1a.1": "[47.0 + 92.9, 70.52]",
    "L1a.2": "np.hypot(161.37 - 47.0, -113.63)",
    "L1a.3": "RRR.ik([161.37, -113.63, 0], branch='negative')",
    "L2.1": "(3 * 10 - (2 * 25 + 25) * 0.3) / 0.3**2",
    "L2.2": "1.5 * 10 / 0.3 - 0.5 * 25",
    "L2.3": "26.00 * 0.3",
    "L3.1": "25 + 1.875 * (10 / 0.3 - 25)",
    "L3.2": "10 / 0.3",
    "L3.3": "(25 + 1.875 * (53 * 27.59 / 18 - 25)) / (25 + 1.5 * (53 * 27.59 / 18 - 25))",
    "L4.1": "200 / 27.59",
    "L4.2": "1.5 * 18 / 1.0 - 0.5 * 25",
    "L4.3": "3",
    "L4.4": "0.525",
    "L5.1": "round((41.03 - 8.974) / 3.5096)",
    "L5.2": "27.37 * 18 / 27.59",
    "L5.3": "2",
    "L5.4": "int(np.argmax([ml.ptp(HOME, g).peak_velocity()[0] for g in MOVES])) + 1",
    "L6.1": "(50 / 1.5 + 40 / 1.0) / 2",
    "L6.2": "27.59 - 2.59",
    "L6.3": "1.0 + (60 - 40) / 40",
    "L6.4": "(94 - 88) / 27.59",
    "L6.5": "2",
    "L7.1": "[4 + 3 / 8 * 6, 5 + 3 / 8 * 15, 2 + 3 / 8 * 3]",
    "L7.2": "int(123.76 // 5)",
    "L7.3": "5 / (1 / 27.59)",
    "L7.4": "3.0",
    "L9.1": "np.radians(1) * np.hypot(150 - 47, -100)",
    "L9.2": "10 / 27.59",
    "L9.3": "0.5 * (1 - math.erf((119.5 * 360 / 4096 - 10.45) / (0.2 * math.sqrt(2))))",
    "L11.1": "2",
    "L11.2": "4",
    "L11.3": "35.05 / 15.45",
}


def _nb(path: Path) -> dict:
    return json.loads(path.read_text())


def _markdown(nb: dict) -> list[str]:
    return ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown"]


def _words(text: str) -> int:
    return len(re.findall(r"\S+", text))


def _questions(nb: dict) -> list[tuple[int, str]]:
    """(cell index, key) of every question cell."""
    out = []
    for i, cell in enumerate(nb["cells"]):
        if "question" in cell["metadata"].get("tags", []):
            keys = re.findall(r"""ml\.question\(\s*["']([^"']+)["']""", "".join(cell["source"]))
            assert len(keys) == 1, f"cell {i} is tagged question but asks {keys}"
            out.append((i, keys[0]))
    return out


def test_lesson_0_lists_every_notebook_and_only_those():
    table = "\n".join(_markdown(_nb(ROOT / "notebooks" / "00_start_here.ipynb")))
    rows = re.findall(r"^\| `([^`]+)` \|.*\| (core|optional|start) \|", table, re.M)
    listed = {name for name, _ in rows}
    present = {p.stem for p in NOTEBOOKS}
    assert present - listed == set(), f"lesson 0's table misses {sorted(present - listed)}"
    assert listed - present == set(), f"lesson 0's table names notebooks that are not there: {sorted(listed - present)}"
    kinds = dict(rows)
    assert sorted(n for n, k in kinds.items() if k == "core") == sorted(CORE)
    for name, kind in kinds.items():
        row = re.search(rf"^\| `{re.escape(name)}` \|(.*)$", table, re.M).group(1)
        assert re.search(r"\d+ min", row), f"lesson 0 gives no time for {name}"


def _course_order() -> list[str]:
    """The notebooks in the order lesson 0's table lists them."""
    table = "\n".join(_markdown(_nb(ROOT / "notebooks" / "00_start_here.ipynb")))
    return re.findall(r"^\| `([^`]+)` \|", table, re.M)


def _practise_column(name: str) -> set[str]:
    """The exercise sets lesson 0's table names in ``name``'s practise column."""
    table = "\n".join(_markdown(_nb(ROOT / "notebooks" / "00_start_here.ipynb")))
    row = re.search(rf"^\| `{re.escape(name)}` \|(.*)\|\s*$", table, re.M).group(1)
    return set(re.findall(r"\bE\d+\b", row.rsplit("|", 1)[-1]))


@pytest.mark.parametrize("name", TREATED)
def test_lesson_has_outcomes_questions_and_a_path(name):
    nb = _nb(ROOT / "notebooks" / f"{name}.ipynb")
    first = "".join(nb["cells"][0]["source"])
    outcomes = first.split("**After this lesson you can**", 1)
    assert len(outcomes) == 2, f"{name} does not open with its outcomes"
    bullets = re.findall(r"^- ", outcomes[1].split("\n\n")[0], re.M)
    assert 2 <= len(bullets) <= 4, f"{name} names {len(bullets)} outcomes"
    assert len(_questions(nb)) >= 3, f"{name} asks fewer than three checked questions"
    text = "\n".join(_markdown(nb))
    path = re.search(r"\*\*Next:\*\*(.*?)\*\*Practise:\*\*(.*?)(?:\n\n|$)", text, re.S)
    assert path, f"{name} does not end with 'Next: ... Practise: ...'"
    order = _course_order()
    following = order[order.index(name) + 1]
    if following.startswith("A"):  # after the last numbered lesson come the appendices
        assert "appendices" in path.group(1), f"{name}: its next line does not point to the appendices"
    else:
        assert f"`{following}`" in path.group(1), f"{name}: next is {following}, its line says {path.group(1)!r}"
    named = set(re.findall(r"\bE\d\b", path.group(2)))
    sets = {p.stem.split("_")[0] for p in (ROOT / "exercises").glob("E*.ipynb")}
    assert named and named <= sets, f"{name} practises {sorted(named)}; the sets are {sorted(sets)}"
    assert _practise_column(name) <= named, f"{name}: lesson 0 says it is practised by {_practise_column(name)}"


@pytest.mark.parametrize("name", CORE)
def test_core_lesson_is_at_most_1000_words(name):
    words = sum(_words(t) for t in _markdown(_nb(ROOT / "notebooks" / f"{name}.ipynb")))
    assert words <= MAX_WORDS, f"{name} has {words} words of text, more than {MAX_WORDS}"


def test_every_lesson_opens_with_one_line_on_how_to_use_it():
    for path in NOTEBOOKS:
        if path.stem == "00_start_here":
            continue
        lines = "".join(_nb(path)["cells"][0]["source"]).split("\n")
        pointer = [line for line in lines if "lesson 0" in line.lower() and "how to work" in line.lower()]
        assert pointer, f"{path.stem}: no pointer to lesson 0 in its first cell"
        assert "Shift+Enter" not in "\n".join(lines), f"{path.stem} repeats lesson 0's instructions"


def _paragraphs(nb: dict) -> set[str]:
    out = set()
    for text in _markdown(nb):
        for para in re.split(r"\n\s*\n", text):
            flat = " ".join(para.split())
            if _words(flat) > 20:
                out.add(flat)
    return out


def test_no_long_paragraph_is_repeated_across_three_lessons():
    seen: dict[str, list[str]] = {}
    for path in NOTEBOOKS:
        for para in _paragraphs(_nb(path)):
            seen.setdefault(para, []).append(path.stem)
    repeated = {p[:80]: names for p, names in seen.items() if len(names) >= 3}
    assert not repeated, repeated


def test_no_code_line_is_wider_than_the_editor():
    wide = []
    for path in NOTEBOOKS:
        for i, cell in enumerate(_nb(path)["cells"]):
            if cell["cell_type"] == "code":
                wide += [f"{path.stem} cell {i}: {len(line)} characters" for line in "".join(cell["source"]).split("\n")
                         if len(line) > MAX_CODE_LINE]
    assert not wide, "\n".join(wide)


def test_every_question_is_in_the_bank_and_the_bank_asks_nothing_else():
    from morolab.grading import question_bank  # noqa: F401
    from morolab.grading.questions import QUESTIONS

    asked = [key for path in NOTEBOOKS for _, key in _questions(_nb(path))]
    assert len(asked) == len(set(asked)), "a question is asked twice"
    assert set(asked) == set(QUESTIONS), (sorted(set(QUESTIONS) - set(asked)), sorted(set(asked) - set(QUESTIONS)))
    assert set(SOLUTIONS) == set(QUESTIONS)
    for path in NOTEBOOKS:
        number = path.stem.split("_")[0].lstrip("0") or "0"
        for _, key in _questions(_nb(path)):
            assert key.startswith(f"L{number}."), f"{path.stem} asks {key}"


def _check_cell(nb: dict):
    cells = [c for c in nb["cells"] if "check" in c["metadata"].get("tags", [])]
    return cells


def test_each_lesson_checks_its_own_numbers_out_of_the_way():
    for path in NOTEBOOKS:
        nb = _nb(path)
        cells = _check_cell(nb)
        assert len(cells) == 1 and cells[0] is nb["cells"][-1], f"{path.stem}: its check is not its last cell"
        assert cells[0]["metadata"].get("jupyter", {}).get("source_hidden"), f"{path.stem}: its check is not folded"
        text = "\n".join(_markdown(nb))
        for key in _quoted(cells[0]):
            assert re.search(rf"(?<![\d.]){re.escape(key)}(?![\d])", text), \
                f"{path.stem}: its check pins {key}, which its text does not print"
        assert not re.search(r"(?im)^#+ *self-test", text), f"{path.stem} still has a Self-test heading"


def _quoted(cell) -> list[str]:
    """The keys of the check_quotes({...}) call in a check cell."""
    tree = ast.parse("".join(cell["source"]))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "check_quotes":
            return [k.value for k in node.args[0].keys]
    return []


# ---- run in a real kernel ---------------------------------------------------------------------


def _execute(path: Path, extra: dict[int, str]):
    """Run the notebook in a fresh kernel with ``extra[i]`` run right after cell i; returns the
    executed notebook (cells, with the extra cells in place)."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    cells = []
    for i, cell in enumerate(nb.cells):
        cells.append(cell)
        if i in extra:
            new = nbformat.v4.new_code_cell(extra[i])
            new.metadata["filled_in"] = True
            cells.append(new)
    nb.cells = cells
    saved = {name: os.environ.get(name) for name in ("MOROLAB_TEST", "MPLBACKEND")}
    os.environ.update(MOROLAB_TEST="1", MPLBACKEND="Agg")  # the kernel inherits them: no robot, no images
    try:
        NotebookClient(nb, timeout=600, kernel_name="python3", allow_errors=True,
                       resources={"metadata": {"path": str(path.parent)}}).execute()
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
    return nb


def _text(cell) -> str:
    out = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            out.append(o["text"])
        elif o.get("output_type") == "error":
            out.append(f"ERROR {o['ename']}: {o['evalue']}")
        elif "text/plain" in o.get("data", {}):
            out.append(o["data"]["text/plain"])
    return "\n".join(out)


@pytest.mark.notebooks
@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if _questions(_nb(p))], ids=lambda p: p.stem)
def test_questions_say_not_yet_answered_and_right_with_the_answer(path):
    nb = _nb(path)
    questions = _questions(nb)
    extra = {}
    for i, key in questions:
        source = "".join(nb["cells"][i]["source"])
        assert re.search(r"^answer = \.\.\.", source, re.M), f"{key}: the shipped cell has no '...' stub"
        extra[i] = re.sub(r"^answer = \.\.\.", f"answer = {SOLUTIONS[key]}", source, count=1, flags=re.M)
    ran = _execute(path, extra | {len(nb["cells"]) - 1: DRAW_FIGURES})
    errors = [f"cell {i}: {_text(c)[:300]}" for i, c in enumerate(ran.cells)
              if any(o.get("output_type") == "error" for o in c.get("outputs", []))]
    assert not errors, "\n".join(errors)
    shipped = [c for c in ran.cells if "question" in c.metadata.get("tags", [])]
    filled = [c for c in ran.cells if c.metadata.get("filled_in")]
    for (_, key), a, b in zip(questions, shipped, filled):
        assert f"{key}: not yet answered" in _text(a), _text(a)
        assert f"{key}: right" in _text(b), f"{key} with {SOLUTIONS[key]}: {_text(b)}"
    check = ran.cells[-2]  # the last is the figures' drawing, added below
    assert "Error" not in _text(check) and "numbers its text quotes" in _text(check)
    glyphs = [line for c in ran.cells for line in _text(c).splitlines() if "missing from" in line]
    assert not glyphs, "\n".join(glyphs)


#: Run after a lesson: draw every figure it left open, and print the glyphs its fonts lack.
DRAW_FIGURES = """
import warnings as _w
import matplotlib.pyplot as _plt
with _w.catch_warnings(record=True) as _caught:
    _w.simplefilter("always")
    for _n in _plt.get_fignums():
        _plt.figure(_n).canvas.draw()
print("\\n".join(str(_m.message) for _m in _caught if "missing from" in str(_m.message)) or "all glyphs drawn")
"""


def test_the_players_glyphs_are_in_the_font_it_names():
    from fontTools.ttLib import TTFont

    import morolab as ml
    from morolab import viz

    html = viz.animate(ml.robot("rrr-scara"), ml.ptp([0, 0, 0], [30, 20, 10]), fps=5).html
    html = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", html)
    assert "DejaVu Sans" in viz.PLAYER_FONT and f"font-family:{viz.PLAYER_FONT}" in html
    system = Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")
    import matplotlib

    font = system if system.exists() else Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    cmap = TTFont(str(font)).getBestCmap()
    import html as _html

    glyphs = {ch for ch in _html.unescape(html) if ord(ch) > 127}
    missing = sorted(f"U+{ord(ch):04X}" for ch in glyphs if ord(ch) not in cmap)
    assert not missing, f"glyphs the player uses that {font.name} lacks: {missing}"


# ---- slips a reader found, pinned -------------------------------------------------------------


def _text_of(name: str) -> str:
    return "\n".join(_markdown(_nb(ROOT / "notebooks" / f"{name}.ipynb")))


def test_the_paper_is_quoted_as_it_is():
    # Table 2 has five moves; the nine are lesson 5's own.
    for name in ("05_motor_control", "10_many_moves"):
        assert not re.search(r"paper (measured|ran) nine", _text_of(name), re.I)
        assert re.search(r"five", _text_of(name))
    # the quintic's ratio is computed, not "about 25 %"
    assert "25 %" not in _text_of("10_many_moves")
    # Fig. 9's count of intermediate points: the paper is ambiguous, and the lesson says so
    assert "ambiguous" in _text_of("07_linear_movement")
    # reversal at zero (5.2) against slightly below v_min (4.3.2): the paper contradicts itself
    assert "contradicts itself" in _text_of("06_continuous_ptp")
    assert "turned with the velocity set to zero" not in _text_of("06_continuous_ptp")
    # joint 3's 30° is the course's choice
    for name in ("00_start_here", "03_quintic_polynomials", "05_motor_control"):
        assert re.search(r"we choose 30°|30° \(our choice|30° is our choice", _text_of(name)), name
    # joint 2's "exact" 18° against the simulator's
    assert "exact" in _text_of("05_motor_control") and "short" in _text_of("05_motor_control")
    # the closed forms, not the "larger factors", explain the quintic's higher peak
    assert "1.875" in _text_of("03_quintic_polynomials")
    # lesson 0 has no panel
    assert "re-plan" not in _text_of("00_start_here")


def _assigned(name: str, variable: str):
    """The literal value a lesson's code assigns to ``variable``."""
    for cell in _nb(ROOT / "notebooks" / f"{name}.ipynb")["cells"]:
        source = re.sub(r"^\s*[%!].*$", "", "".join(cell["source"]), flags=re.M)  # IPython's magics out
        if cell["cell_type"] == "code":
            for node in ast.walk(ast.parse(source)):
                if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == variable for t in node.targets):
                    return ast.literal_eval(node.value)
    raise AssertionError(f"{name} assigns no {variable}")


def test_the_table_2_run_plays_the_moves_its_question_is_about():
    # L5.4's expected move is computed from the bank's copy of the moves: lessons 5 and 11 show the same
    from morolab.grading.question_bank import TABLE_2_MOVES

    for name in ("05_motor_control", "11_other_profiles"):
        assert [tuple(m) for m in _assigned(name, "MOVES")] == list(TABLE_2_MOVES), name


def test_which_motor_the_simulator_is_said_once_and_consistently():
    for name in ("01_morobot_and_motors", "02_cubic_polynomials"):
        text = _text_of(name)
        assert "joint $j$ Table 1's motor $j$" in text or "motor 1" in text, name
    assert "`ServoDynamics()`\n> alone is motor 3" in _text_of("01_morobot_and_motors") or \
        "alone is motor 3" in _text_of("01_morobot_and_motors")


def test_a_lesson_that_runs_the_simulator_says_it_is_a_model():
    for path in NOTEBOOKS:
        nb = _nb(path)
        code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
        if re.search(r"SimBackend|simulate_many|ServoDynamics|ClosedLoop", code):
            assert re.search(r"(?i)model assumption", "\n".join(_markdown(nb))), path.stem


def test_the_inverse_kinematics_lesson_teaches_what_e4_asks():
    text = _text_of("01a_inverse_kinematics")
    for needed in ("law of cosines", "m_2 \\ge 0", "[-180°, 180°)", "motor 1 turns the opposite way"):
        assert needed in text, needed
    e4 = "\n".join(_markdown(_nb(ROOT / "solutions" / "E4_scara_ik.ipynb")))
    assert "m_2 \\ge 0" in e4 and "[-180, 180)" in e4


# ---- the panels: what a student met in the browser, pinned where Python can see it -------------


def test_lesson_4_plans_the_travel_time_its_slider_shows():
    from morolab.widgets import TravelTimeExplorer

    panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    for shown in (0.650, 0.645, 0.4):
        panel.t1.value = shown
        assert f"t1 = {shown:.3f} s" in panel.message_text and round(panel.trajectory.duration, 3) == shown
    panel.t1.value = panel.t1.max
    assert round(panel.trajectory.duration, 4) == round(panel.t1_max, 4)


def test_lesson_4_draws_each_raised_command_in_its_joints_colour():
    import numpy as np

    from morolab.widgets import TravelTimeExplorer
    from morolab.widgets.panels import COLORS

    panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    for t1 in (panel.t1.max, 0.4):  # some raised (joint 2's, not joint 1's), then none
        panel.t1.value = t1
        sched = panel.schedule
        raised = sched.raised
        # one mark for every joint's raised commands; an unfilled triangle's outline takes its point's colour
        mark = panel.raised
        assert mark.stroke is None and not mark.fill and len(mark.x) == int(raised.sum())
        joints = np.nonzero(raised.T)[0]
        assert mark.colors[:len(joints)] == [COLORS[j] for j in joints]
        np.testing.assert_allclose(mark.y, sched.velocity.T[raised.T])
        dots = panel.dots
        assert dots.colors == [COLORS[j] for j in range(3) for _ in sched.sample_t]
        np.testing.assert_allclose(dots.y, sched.planned.T.ravel())
    panel.t1.value = panel.t1.max
    assert panel.schedule.raised[:, 1].any() and not panel.schedule.raised[:, 0].any()
    assert set(panel.raised.colors) == {COLORS[1]}


def test_lesson_6s_via_times_make_eq_18_average_unequal_slopes():
    from morolab.widgets import ViaPointExplorer

    panel = ViaPointExplorer()
    panel.via2.value = 60.0
    d1, d2 = 40 / 1.0, 20 / 0.6
    assert abs(panel.via_velocities[0] - (d1 + d2) / 2) < 1e-9 and d1 != d2
    panel.time2.value = 1.0                     # not after via point 1: refused, and said
    assert "does not come after via point 1" in panel.error


def test_a_panel_says_how_to_bring_it_back_only_when_its_kernel_is_gone():
    from morolab.widgets import TravelTimeExplorer
    from morolab.widgets.panels import PANEL_CSS, REVIVE

    box = TravelTimeExplorer([0, 0, 0], [53, 18, 30]).widget
    notes = [c for c in box.children if "morolab-revive" in c._dom_classes]
    assert len(notes) == 1 and "Run the cells above and this cell again" in REVIVE
    assert ".morolab-revive { display: none; }" in PANEL_CSS and ".jupyter-widgets-disconnected" in PANEL_CSS
    assert "--bq-content-font-color: var(--jp-content-font-color1)" in PANEL_CSS  # not bqplot's orange


def test_lesson_9s_panel_shows_each_setting_as_it_first_ran():
    import morolab as ml
    from morolab.widgets import ControlPanel

    panel = ControlPanel(ml.SimBackend("rrr-scara", seed=0), control="closed", move="PTP (209, 0) -> (150, -100)")
    first = dict(panel.metrics)
    panel.control.value = "open"
    panel.control.value = "closed"
    assert panel.metrics == first and len(panel.runs) == 2
    assert "run once and kept" in panel.note.value


def test_the_model_and_the_figures_say_what_they_show():
    # lesson 2's Fig. 5 run shows what the motor does, not only the commanded steps
    code = "\n".join("".join(c["source"]) for c in _nb(ROOT / "notebooks" / "02_cubic_polynomials.ipynb")["cells"]
                     if c["cell_type"] == "code")
    assert "viz.plot_commands_and_motor(" in code
    # simulator assumptions are not stated as servo facts
    assert "residuals are not noise" not in _text_of("01_morobot_and_motors")
    braking = [p for p in _text_of("09_beyond_the_paper").split("\n\n") if "brakes on PWM 0" in p]
    assert braking and all("Model assumption" in p for p in braking)
    # the closed loop's particle counts are explained where they are used
    appendix = " ".join(_text_of("A9_inside_the_closed_loop").split())
    assert "1500 per joint" in appendix and "300 per joint" in appendix
    # lesson 4 promises no red "refused" message that no setting in range produces
    assert not re.search(r"(?i)in red|red .{0,20}refus", _text_of("04_synchronisation"))


def test_lesson_10s_map_titles_do_not_overlap():
    import numpy as np

    from morolab import viz

    targets = np.random.default_rng(0).uniform(-150, 200, (400, 3))
    shown = np.ones(len(targets), bool)
    for titles, title in ((["cubic PTP from home to 12345 targets"], ""),
                          (["cubic", "quintic"], "peak joint speed"),
                          (["cubic: median 12.34 mm", "quintic: median 12.34 mm"], "final TCP error")):
        maps = {name: (shown, np.linspace(0, 1, len(targets))) for name in titles}
        fig = viz.plot_workspace_maps(targets, maps, label="x", start=(210.42, 0), title=title).figure
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        texts = [ax.title for ax in fig.axes if ax.get_title()] + ([fig._suptitle] if fig._suptitle else [])
        boxes = [t.get_window_extent(renderer) for t in texts]
        page = fig.bbox
        for i, box in enumerate(boxes):
            assert page.x0 <= box.x0 and box.x1 <= page.x1 and box.y1 <= page.y1, f"{texts[i].get_text()} is cut off"
            for other in boxes[i + 1:]:
                assert not box.overlaps(other), f"{titles}: two titles overlap"
        import matplotlib.pyplot as plt

        plt.close(fig)


#: The paper's section numbers, which the lessons cite as "4.3.1" or "(5.1)".
SECTIONS = {"3.1", "3.2", "4.1", "4.2", "5.1", "5.2", "5.3"}
#: The paper's own results a lesson's text quotes without computing them (Table 2's cubic median;
#: v_min, Table 1's motor 3, is also ml.PAPER.v_min).
PAPER_VALUES = {"27.59", "5.05"}
#: A9 quotes the printed tables of benchmarks/bench_control.py (too slow to run in a lesson).
QUOTES_BENCHMARKS = {"A9_inside_the_closed_loop"}


@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if p.stem not in QUOTES_BENCHMARKS], ids=lambda p: p.stem)
def test_every_decimal_a_lesson_quotes_is_computed_or_given(path):
    """A number with a decimal point in a lesson's text is one its check pins against the computation
    (which the notebook tests run), an input its code states, a section of the paper or one of the
    paper's results. Whole numbers (counts, degrees of a move) are left out: most are inputs."""
    nb = _nb(path)
    code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    pinned = set(_quoted(nb["cells"][-1]))
    quoted = set(re.findall(r"(?<![\w.])\d+\.\d+(?![\d.])", "\n".join(_markdown(nb))))
    given = {n for n in quoted if re.search(rf"(?<![\w.]){re.escape(n)}(?![\d])", code)}
    loose = sorted(quoted - pinned - given - SECTIONS - PAPER_VALUES)
    assert not loose, f"{path.stem}'s text quotes {loose}: pin each in its check (check_quotes) or compute it in a cell"


def test_the_readmes_six_week_plan_follows_the_lessons():
    """Every core lesson is in a week of the README's plan, every exercise set is handed out once,
    and never before the lessons that lesson 0's table says it practises."""
    readme = (ROOT / "README.md").read_text()
    plan = readme.split("**A six-week unit.**", 1)[1].split("\n\n", 2)[1]
    rows = re.findall(r"^\| (\d) \| ([^|]+) \| ([^|]*) \|", plan, re.M)
    assert [int(w) for w, _, _ in rows] == list(range(1, 7)), "the plan is not six weeks"
    week_of = {}
    for week, lessons, _ in rows:
        for lesson in re.findall(r"\b(\d+a?)\b", lessons.split("(")[0]):
            week_of[lesson] = int(week)
    order = _course_order()
    number = {name: name.split("_")[0].lstrip("0") or "0" for name in order if not name.startswith("A")}
    assert all(number[name] in week_of for name in CORE), f"core lessons missing from the plan: {week_of}"
    handed = {s: int(week) for week, _, sets in rows for s in re.findall(r"\bE\d+\b", sets)}
    sets = sorted(p.stem.split("_")[0] for p in (ROOT / "exercises").glob("E*.ipynb"))
    assert sorted(handed) == sets, f"the plan hands out {sorted(handed)}, the sets are {sets}"
    for name in CORE:
        for s in _practise_column(name):
            assert week_of[number[name]] <= handed[s], f"{s} is handed out before {name}, which it practises"
