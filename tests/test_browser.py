"""The course as a student sees it: JupyterLab in Debian's chromium, driven by Playwright.

The headless notebook tests (nbval) prove the lessons' code runs; they cannot see the page. These
tests serve a copy of the lessons and exercises from one private JupyterLab in its dark theme,
in a 1366 px window with the file browser open (a notebook column of about 930 px), and:

- start the course as a student does, with ``script/lab``, and see that the address it prints
  opens lesson 0 and the file browser shows the course (lessons, exercises, firmware), not the
  package;
- open every lesson and exercise, run all cells and fail on any error output, any broken widget,
  any output wider than its cell (or an image shown smaller than it was drawn), any code line
  wider than its editor, any panel figure narrower than a readable width, any status line or
  label whose contrast is too low against the dark theme, and any request that leaves the local
  server (a CDN);
- check lesson 6's via-point panel after Run All: the text's defaults, 40° and 20°, both
  reversals; then type a via point onto the start angle and see the refusal in the panel;
- type a travel time into lesson 4's panel and see the figure and the kernel follow;
- save lesson 6, reopen it in a fresh page with a fresh kernel that runs nothing, and see every
  figure (images, and the panel drawn from its saved widget state), with no "model not found",
  and the panel saying how to bring it back to life (a live panel never says it);
- fail where a panel's first figure does not fit in the notebook's view below the panel's top.
  (With "No Kernel" chosen, JupyterLab's widget manager does not read saved widget state at
  all: it asks the kernel first and gives up when there is none. Static figures are images and
  show either way.)

It needs /usr/bin/chromium (Debian's ``chromium`` package) and the ``playwright`` Python
package (no ``playwright install``). Without them it skips, naming what is missing; with CI=true
it never skips.
"""

import json
import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

import labdriver

ROOT = labdriver.ROOT
LESSONS = sorted((ROOT / "notebooks").glob("*.ipynb"))
EXERCISES = sorted((ROOT / "exercises").glob("*.ipynb"))
#: The dark theme; and every cell laid out (no windowing), so that every output can be measured.
SETTINGS = {"@jupyterlab/apputils-extension:themes": {"theme": "JupyterLab Dark"},
            "@jupyterlab/notebook-extension:tracker": {"windowingMode": "none"}}
#: Lessons with a live panel, and the number of panel figures each shows.
PANEL_FIGURES = {"04_synchronisation": 1, "06_continuous_ptp": 3, "07_linear_movement": 2, "09_beyond_the_paper": 2}
#: The narrowest panel figure (px) whose axes still read well (tick labels do not run together).
MIN_FIGURE_PX = 320
#: WCAG's minimum contrast for normal text.
MIN_CONTRAST = 4.5


def _require():
    lack = labdriver.missing()
    if lack:
        message = labdriver.missing_message(lack)
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """One private JupyterLab (dark theme) serving a copy of notebooks/ and exercises/, and one
    browser page: (lab, browser)."""
    _require()
    scratch = tmp_path_factory.mktemp("lab")
    root = scratch / "root"
    for folder in ("notebooks", "exercises"):  # what script/lab shows of the course
        shutil.copytree(ROOT / folder, root / folder, ignore=shutil.ignore_patterns("__pycache__"))
    with labdriver.Lab(root, scratch, SETTINGS) as lab:
        paths = labdriver.labextension_paths(lab.env)
        for ext in labdriver.LABEXTENSIONS:
            assert any((Path(p) / ext / "package.json").is_file() for p in paths), \
                f"front-end extension {ext} not on the labextensions path {paths}"
        with labdriver.Browser() as browser:
            yield lab, browser


@pytest.fixture
def page(course):
    """The course's page, its console and request logs cleared; every kernel shut down after."""
    lab, browser = course
    browser.console.clear()
    browser.requests.clear()
    yield browser.page
    for session in lab.api("GET", "/api/sessions") or []:
        lab.api("DELETE", f"/api/sessions/{session['id']}")


def _evidence(course, tmp_path):
    lab, browser = course
    print(browser.evidence(tmp_path))
    print(f"server log ({lab.log_path}):\n{lab.log_tail()}")


#: Everything a student would see as broken, measured in the open notebook.
PAGE_CHECKS_JS = """(args) => {
    const [minFigure] = args;
    const nb = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook');
    const problems = [];
    const cells = [...nb.querySelectorAll('.jp-Cell')];
    const luminance = (rgb) => {
        const c = rgb.map(v => { v /= 255; return v <= 0.03928 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4); });
        return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    };
    const parse = (s) => (s.match(/[\\d.]+/g) || []).map(Number);
    const background = (el) => {
        for (let e = el; e; e = e.parentElement) {
            const c = parse(getComputedStyle(e).backgroundColor);
            if (c.length >= 3 && (c.length < 4 || c[3] > 0.5)) return c.slice(0, 3);
        }
        return [255, 255, 255];
    };
    const contrast = (el) => {
        const a = luminance(parse(getComputedStyle(el).color).slice(0, 3)), b = luminance(background(el));
        return (Math.max(a, b) + 0.05) / (Math.min(a, b) + 0.05);
    };
    cells.forEach((cell, i) => {
        const where = `cell ${i + 1}`;
        for (const out of cell.querySelectorAll('.jp-OutputArea-output')) {
            const area = out.getBoundingClientRect();
            if (out.scrollWidth > out.clientWidth + 2)
                problems.push(`${where}: output ${out.scrollWidth} px wide in a ${out.clientWidth} px cell`);
            for (const el of out.querySelectorAll('img, canvas, svg, .widget-box, table')) {
                const r = el.getBoundingClientRect();
                if (r.width > 0 && r.right > area.right + 2)
                    problems.push(`${where}: ${el.tagName.toLowerCase()} ends at ${Math.round(r.right)} px, its cell at ${Math.round(area.right)} px`);
            }
            for (const img of out.querySelectorAll('img')) {
                const shown = img.getBoundingClientRect().width;
                if (img.naturalWidth > shown + 2)
                    problems.push(`${where}: a ${img.naturalWidth} px figure squeezed into ${Math.round(shown)} px`);
            }
            for (const fig of out.querySelectorAll('.bqplot')) {
                const w = fig.getBoundingClientRect().width;
                if (w < minFigure) problems.push(`${where}: a panel figure only ${Math.round(w)} px wide`);
            }
            for (const el of out.querySelectorAll('.morolab-panel .widget-html-content, .morolab-panel .widget-label, .morolab-panel .widget-readout')) {
                if (!el.textContent.trim()) continue;
                const c = contrast(el);
                if (c < args[1]) problems.push(`${where}: "${el.textContent.trim().slice(0, 40)}" has contrast ${c.toFixed(2)}:1`);
            }
            for (const el of out.querySelectorAll('.widget-label')) {
                if (el.scrollWidth > el.clientWidth + 1)
                    problems.push(`${where}: the label "${el.textContent}" is cut off`);
            }
        }
    });
    const view = nb.closest('.jp-WindowedPanel-outer') || nb.parentElement;
    for (const panel of nb.querySelectorAll('.morolab-panel')) {
        const fig = panel.querySelector('.bqplot');
        const need = fig ? fig.getBoundingClientRect().bottom - panel.getBoundingClientRect().top : 0;
        if (need > view.clientHeight)
            problems.push(`a panel's first figure ends ${Math.round(need)} px below its top, `
                          + `in a ${view.clientHeight} px view`);
        for (const note of panel.querySelectorAll('.morolab-revive'))
            if (args[2] && note.offsetParent !== null) problems.push('a live panel says its kernel is gone');
    }
    cells.forEach((cell, i) => {
        for (const scroller of cell.querySelectorAll('.jp-InputArea .cm-scroller')) {
            if (scroller.scrollWidth > scroller.clientWidth + 2)
                problems.push(`cell ${i + 1}: a code line ${scroller.scrollWidth} px wide `
                              + `in a ${scroller.clientWidth} px editor`);
        }
    });
    const text = nb.innerText;
    for (const bad of ['Error displaying widget', 'Failed to load model class', 'Traceback (most recent call last)'])
        if (text.includes(bad)) problems.push(`the page reads "${bad}"`);
    problems.push(...[...nb.querySelectorAll('.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.error"]')]
        .map(e => `error output: ${e.innerText.slice(0, 300)}`));
    problems.push(...[...nb.querySelectorAll('.jupyter-widgets-error-widget')].map(e => 'a widget error box'));
    const reprs = [...nb.querySelectorAll('.jp-OutputArea-output')].filter(o => /^(VBox|HBox|Figure)\\(/.test(o.innerText.trim()));
    problems.push(...reprs.map(o => `a widget shown as text: ${o.innerText.slice(0, 60)}`));
    const measured = (sel) => [...nb.querySelectorAll(sel)].filter(e => e.getBoundingClientRect().width > 0).length;
    return {problems, images: measured('.jp-OutputArea-output img'), figures: measured('.jp-OutputArea-output .bqplot'),
            allImages: nb.querySelectorAll('.jp-OutputArea-output img').length,
            imageOutputs: nb.querySelectorAll('.jp-OutputArea-output[data-mime-type="image/png"]').length};
}"""


def _check_page(page, lab, browser, panel_figures: int | None = None, *, live: bool = True) -> list[str]:
    found = page.evaluate(PAGE_CHECKS_JS, [MIN_FIGURE_PX, MIN_CONTRAST, live])
    problems = found["problems"]
    # every figure was measured: each image output laid out, each panel figure drawn
    if found["images"] != found["allImages"] or found["images"] < found["imageOutputs"]:
        problems.append(f"measured {found['images']} of {found['allImages']} images "
                        f"({found['imageOutputs']} image outputs)")
    if panel_figures is not None and found["figures"] != panel_figures:
        problems.append(f"{found['figures']} panel figures drawn, expected {panel_figures}")
    outside = [u for u in browser.requests
               if not u.startswith(lab.base) and not u.startswith(("data:", "blob:", "about:"))]
    problems += [f"a request that leaves the server: {u}" for u in outside]
    return problems


def _printed_address(log: Path, proc, timeout: float = 120.0) -> str:
    """The address the server prints for a student to open (the 127.0.0.1 one)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = re.search(r"http://127\.0\.0\.1:\d+/\S+", log.read_text())
        if found:
            return found.group(0)
        if proc.poll() is not None:
            break
        time.sleep(0.3)
    raise AssertionError(f"script/lab printed no address (exit {proc.poll()}):\n{log.read_text()[-3000:]}")


def _listing(page) -> list[str]:
    items = page.locator(".jp-DirListing-content .jp-DirListing-itemText")
    items.first.wait_for()
    return sorted(t.strip() for t in items.all_text_contents())


def test_script_lab_opens_lesson_0_with_the_course_in_the_file_browser(tmp_path):
    _require()
    env = labdriver.server_env(tmp_path, SETTINGS)
    log = tmp_path / "script-lab.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            ["bash", str(ROOT / "script" / "lab"), "--no-browser", f"--port={labdriver.free_port()}",
             "--ServerApp.port_retries=0", "--LabApp.news_url=None"],
            cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True)
    try:
        address = _printed_address(log, proc)
        assert "/lab/tree/notebooks/00_start_here.ipynb?token=" in address, address
        with labdriver.Browser() as browser:
            page = browser.page
            page.goto(address)
            labdriver.wait_for_kernel(page)
            tab = page.locator(".lm-DockPanel-tabBar .lm-TabBar-tab.lm-mod-current .lm-TabBar-tabLabel")
            assert tab.text_content() == "00_start_here.ipynb", "the address does not open lesson 0"
            here = _listing(page)
            assert "00_start_here.ipynb" in here and "01_morobot_and_motors.ipynb" in here, here
            page.locator(".jp-BreadCrumbs-home").click()
            page.wait_for_function("() => [...document.querySelectorAll('.jp-DirListing-itemText')]"
                                   ".some(e => e.textContent.trim() === 'exercises')")
            assert _listing(page) == ["arduino", "exercises", "notebooks"], \
                "the file browser shows more than the course"
            outside = [u for u in browser.requests if not u.startswith(address.split("/lab")[0])
                       and not u.startswith(("data:", "blob:", "about:"))]
            assert not outside, outside
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.parametrize("notebook", LESSONS + EXERCISES, ids=lambda p: p.stem)
def test_notebook_runs_and_fits_in_the_browser(course, page, notebook, tmp_path):
    lab, browser = course
    try:
        labdriver.open_notebook(page, lab, f"{notebook.parent.name}/{notebook.name}")
        assert set(labdriver.LABEXTENSIONS) <= labdriver.served_extensions(page)
        labdriver.run_all(page)
        time.sleep(1.0)  # the last outputs' front ends (widgets, images) settle
        problems = _check_page(page, lab, browser, PANEL_FIGURES.get(notebook.stem, 0))
        assert not problems, f"{notebook.name}:\n" + "\n".join(problems)
        if notebook.stem.startswith("06"):
            _lesson_6_defaults_and_refusal(page)
    except BaseException:
        _evidence(course, tmp_path)
        raise


def _panel(page, label: str):
    return page.locator(".morolab-panel").filter(has=page.locator(".widget-label", has_text=label)).first


def _slider(panel, page, label: str):
    return panel.locator(".widget-slider").filter(has=page.locator(".widget-label", has_text=label))


def _type(slider, value: str):
    readout = slider.locator(".widget-readout")
    readout.click()
    readout.fill(value)
    readout.press("Enter")


def _lesson_6_defaults_and_refusal(page):
    """After Run All the panel shows the text's defaults; a refused plan says why in the panel."""
    panel = _panel(page, "via point 1")
    panel.scroll_into_view_if_needed()
    status = panel.locator(".morolab-status .widget-html-content")
    assert "via points 40° and 20°: reversal, reversal" in status.text_content(), status.text_content()
    via1, via2 = _slider(panel, page, "via point 1 ["), _slider(panel, page, "via point 2 [")
    assert via1.locator(".widget-readout").text_content() == "40" and via2.locator(".widget-readout").text_content() == "20"
    assert panel.locator(".bqplot").count() == 3
    _type(via1, "0")  # the start angle: no move in segment 1
    page.wait_for_function("el => el.textContent.includes('Not re-planned')", arg=status.element_handle())
    assert "segment 1" in status.text_content()
    titles = panel.locator(".bqplot .mainheading")
    assert "still showing the last plan (via points 40°, 20°)" in titles.first.text_content()
    _type(via1, "60")
    page.wait_for_function("el => el.textContent.includes('via points 60° and 20°')", arg=status.element_handle())
    assert "Not re-planned" not in status.text_content()


#: The path of joint 1's planned velocity in a TravelTimeExplorer (its first Lines mark, first line).
CURVE_JS = "el => [...el.querySelectorAll('.bqplot path.line')].map(p => p.getAttribute('d') || '').join('|')"


def test_travel_time_panel_follows_a_typed_value(course, page, tmp_path):
    lab, browser = course
    try:
        labdriver.open_notebook(page, lab, "notebooks/04_synchronisation.ipynb")
        labdriver.run_all(page)
        panel = _panel(page, "travel time t1")
        panel.scroll_into_view_if_needed()
        status = panel.locator(".morolab-status .widget-html-content")
        page.wait_for_function("el => el.textContent.includes('t1 = 0.652 s')", arg=status.element_handle())
        t1 = _slider(panel, page, "travel time t1")
        assert float(t1.locator(".widget-readout").text_content()) == pytest.approx(0.652, abs=1e-9)
        before = panel.evaluate(CURVE_JS)
        assert before.count("L") > 50, "the figure has no curves"
        _type(t1, "0.4")
        page.wait_for_function("el => el.textContent.includes('t1 = 0.400 s')", arg=status.element_handle())
        page.wait_for_function(f"el => ({CURVE_JS})(el) !== {json.dumps(before)}", arg=panel.element_handle())
        state = labdriver.kernel_json(page, '{"t1": panel.t1.value, "duration": panel.trajectory.duration, '
                                             '"peak": float(max(panel.curves.y[0]))}')
        assert state["t1"] == pytest.approx(0.4, abs=1e-9) and state["duration"] == pytest.approx(0.4, abs=1e-9)
        assert state["peak"] > 180, state  # joint 1 peaks near 186 °/s at t1 = 0.4 s
        problems = _check_page(page, lab, browser, 1)
        assert not problems, "\n".join(problems)
    except BaseException:
        _evidence(course, tmp_path)
        raise


def test_saved_lesson_shows_its_figures_when_reopened(course, page, tmp_path):
    lab, browser = course
    name = "notebooks/06_continuous_ptp.ipynb"
    saved = lab.root / name
    try:
        labdriver.open_notebook(page, lab, name)
        labdriver.run_all(page)
        time.sleep(1.0)
        page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^File$")).click()
        page.locator('.lm-Menu-item[data-command="docmanager:save"]').click()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                nb = json.loads(saved.read_text())
            except json.JSONDecodeError:  # caught while the server writes the file: read it again
                nb = {"metadata": {}}
            if "widgets" in nb["metadata"]:
                break
            time.sleep(0.3)
        state = nb["metadata"]["widgets"]["application/vnd.jupyter.widget-state+json"]["state"]
        pngs = sum("image/png" in o.get("data", {}) for c in nb["cells"] for o in c.get("outputs", []))
        views = [o["data"]["application/vnd.jupyter.widget-view+json"]["model_id"]
                 for c in nb["cells"] for o in c.get("outputs", [])
                 if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
        assert pngs >= 2, f"only {pngs} static figures saved as images"
        assert views and all(v in state for v in views), "the panel's widget state was not saved"
        assert any(m["model_name"] == "FigureModel" for m in state.values())

        # Reopen the saved file in a fresh page with a fresh kernel that has run nothing: every
        # figure must come from the file (images, and the panel's saved widget state).
        for session in lab.api("GET", "/api/sessions") or []:
            lab.api("DELETE", f"/api/sessions/{session['id']}")
        labdriver.open_notebook(page, lab, name)
        page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Cell").first.wait_for()
        page.wait_for_function("""() => document.querySelectorAll(
            '.jp-NotebookPanel:not(.lm-mod-hidden) .bqplot path.line').length >= 2""")
        prompts = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-CodeCell .jp-InputArea-prompt")
        assert "[*]" not in " ".join(prompts.all_text_contents()), "a cell ran on reopening"
        images = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-OutputArea-output img")
        assert images.count() == pngs
        page.wait_for_function("""() => [...document.querySelectorAll('.jp-NotebookPanel:not(.lm-mod-hidden) .jp-OutputArea-output img')]
            .every(i => i.complete && i.naturalWidth > 0)""")
        panel = _panel(page, "via point 1")
        assert "via points 40° and 20°" in panel.text_content()
        revive = panel.locator(".morolab-revive")
        page.wait_for_function("el => el.offsetParent !== null", arg=revive.element_handle())
        assert "Run the cells above and this cell again" in revive.text_content()
        problems = _check_page(page, lab, browser, 3, live=False)
        assert not problems, "\n".join(problems)
    except BaseException:
        _evidence(course, tmp_path)
        raise


def test_lesson_9_panel_keeps_every_run_and_answers_from_them(course, page, tmp_path):
    """Lesson 9's panel runs each setting once, while idle, and a click then only draws: the
    panel's latency is the drawing's (benchmarks/bench_panels.py measures it)."""
    lab, browser = course
    try:
        labdriver.open_notebook(page, lab, "notebooks/09_beyond_the_paper.ipynb")
        labdriver.run_all(page)
        label = page.locator(".widget-label", has_text=re.compile("^control$"))
        panel = page.locator(".morolab-panel").filter(has=label)
        status = panel.locator(".morolab-status .widget-html-content")
        kept, deadline = 0, time.monotonic() + 120
        while time.monotonic() < deadline:
            kept = labdriver.kernel_json(page, "len(panel.runs)")
            if kept == 8:
                break
            time.sleep(2)
        assert kept == 8, f"only {kept} of the panel's 8 settings were run while it was idle"
        panel.locator(".widget-toggle-buttons button", has_text=re.compile("^open$")).click()
        page.wait_for_function("el => el.textContent.includes('open loop, line of Fig. 10')",
                               arg=status.element_handle())
        assert "running" not in status.text_content()
        assert "run once and kept" in panel.text_content()
        problems = _check_page(page, lab, browser, 2)
        assert not problems, "\n".join(problems)
    except BaseException:
        _evidence(course, tmp_path)
        raise
