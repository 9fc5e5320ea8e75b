"""Lesson 4 in a real browser: JupyterLab in Debian's chromium, driven by Playwright.

The headless notebook tests (nbval) prove the lesson's code runs; they cannot see whether the
widget front ends load. This test serves a copy of notebooks/04_synchronisation.ipynb from a
private JupyterLab, runs all cells in chromium, moves the TravelTimeExplorer's t1 slider by
typing in its readout box and checks that the plotted velocity profile changed, both on the
ipympl canvas and in the kernel (a scratch cell prints ``panel.t1.value`` and
``panel.trajectory.duration``).

It needs /usr/bin/chromium (Debian's ``chromium`` package) and the ``playwright`` Python
package (no ``playwright install``: the Debian browser is used). Without them it skips, naming
what is missing; with CI=true it never skips.
"""

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "04_synchronisation.ipynb"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
#: Where Jupyter, IPython and matplotlib keep state; each points into the test's tmp_path.
STATE_DIRS = [
    "JUPYTER_CONFIG_DIR", "JUPYTER_DATA_DIR", "JUPYTER_RUNTIME_DIR", "JUPYTERLAB_SETTINGS_DIR",
    "JUPYTERLAB_WORKSPACES_DIR", "IPYTHONDIR", "MPLCONFIGDIR",
]
#: The front ends the lesson needs; they live in the venv's share/jupyter/labextensions.
LABEXTENSIONS = ["@jupyter-widgets/jupyterlab-manager", "jupyter-matplotlib"]

T1_NEW = 0.4  # s; t1,max of the lesson's move (0, 0, 0) -> (53, 18, 30) is 0.6524 s
SERVER_START_S = 30
UI_TIMEOUT_MS = 20_000


def _require(missing: list[str]):
    if missing:
        message = (f"needs {' and '.join(missing)}: install Debian's chromium package "
                   f"(apt-get install chromium) and pip install playwright (no 'playwright install')")
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)


def _browser_missing() -> list[str]:
    missing = []
    if not os.access(CHROMIUM, os.X_OK):
        missing.append(CHROMIUM)
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("the playwright Python package")
    return missing


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _server_env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)  # conftest sets Agg for the in-process tests; not for the kernel
    for name in STATE_DIRS:
        path = tmp_path / "state" / name.lower()
        path.mkdir(parents=True)
        env[name] = str(path)
    # No news / update toast over the notebook.
    settings = Path(env["JUPYTERLAB_SETTINGS_DIR"]) / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(
        json.dumps({"fetchNews": "false", "checkForUpdates": False}))
    return env


def _check_labextensions_found(env: dict):
    """JUPYTER_DATA_DIR is isolated, but the venv's share/jupyter stays on the data path
    (jupyter_core adds sys.prefix/share/jupyter, first in a venv): the widget and ipympl front
    ends must still be found there."""
    probe = ("import json, os; from jupyter_core.paths import jupyter_path; "
             "print(json.dumps([p for p in jupyter_path('labextensions') if os.path.isdir(p)]))")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                         timeout=30, check=True).stdout
    paths = json.loads(out)
    for ext in LABEXTENSIONS:
        found = [p for p in paths if (Path(p) / ext / "package.json").is_file()]
        assert found, f"front-end extension {ext} not on the labextensions path {paths}"


@pytest.fixture
def lab(tmp_path, request):
    """A private JupyterLab on 127.0.0.1 serving a copy of lesson 4: (base_url, token, log)."""
    _require(_browser_missing())
    root = tmp_path / "root"
    root.mkdir()
    shutil.copy(NOTEBOOK, root / NOTEBOOK.name)
    env = _server_env(tmp_path)
    _check_labextensions_found(env)
    port, token = _free_port(), secrets.token_hex(24)
    log_path = tmp_path / "jupyterlab.log"
    log = open(log_path, "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}",
         f"--ServerApp.token={token}", "--ServerApp.ip=127.0.0.1", f"--ServerApp.root_dir={root}",
         "--allow-root", "--ServerApp.port_retries=0", "--LabApp.news_url=None"],
        cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        start_new_session=True,  # its own process group: the kernel dies with it
    )

    def stop():
        for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
        log.close()

    request.addfinalizer(stop)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + SERVER_START_S
    while True:
        try:
            with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            pytest.fail(f"JupyterLab did not come up (exit {proc.poll()}):\n{log_path.read_text()[-3000:]}")
        time.sleep(0.2)
    return base, token, log_path


#: A signature of the ipympl canvas: its size, how many pixels carry ink (not white, not
#: transparent), a hash of every pixel; with stash=true it keeps a copy, with diff=true it counts
#: the pixels that differ from the copy.
CANVAS_JS = """(c, opts) => {
    const w = c.width, h = c.height;
    if (!w || !h) return {w, h, ink: 0, hash: 0, diff: null};
    const d = c.getContext('2d').getImageData(0, 0, w, h).data;
    let ink = 0, hash = 2166136261;
    for (let i = 0; i < d.length; i += 4) {
        if (d[i + 3] > 0 && (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200)) ink++;
        hash = Math.imul(hash ^ (d[i] | d[i + 1] << 8 | d[i + 2] << 16), 16777619) >>> 0;
    }
    let diff = null;
    const old = window.__morolabCanvas;
    if (opts.diff && old && old.length === d.length) {
        diff = 0;
        for (let i = 0; i < d.length; i += 4)
            if (d[i] !== old[i] || d[i + 1] !== old[i + 1] || d[i + 2] !== old[i + 2]) diff++;
    }
    if (opts.stash) window.__morolabCanvas = new Uint8ClampedArray(d);
    return {w, h, ink, hash, diff};
}"""


def _settled_canvas(canvas, *, stash=False, diff=False, unlike=None, timeout=15.0, min_ink=2000):
    """Wait until the canvas has ink, looks the same twice 0.3 s apart and (if given) differs
    from the signature `unlike`; returns the signature."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        sig = canvas.evaluate(CANVAS_JS, {"stash": False, "diff": False})
        if (last is not None and sig["ink"] >= min_ink and sig["hash"] == last["hash"]
                and (unlike is None or sig["hash"] != unlike["hash"])):
            return canvas.evaluate(CANVAS_JS, {"stash": stash, "diff": diff})
        last = sig
        time.sleep(0.3)
    raise AssertionError(f"canvas did not settle{' into a new picture' if unlike else ''} "
                         f"within {timeout} s: last {last}, before {unlike}")


def _run_scratch_cell(page, code: str) -> str:
    """Append a code cell at the end of the notebook, run it, return its output text."""
    cells = page.locator(".jp-Notebook .jp-Cell")
    n = cells.count()
    cells.nth(n - 1).locator(".jp-InputArea-prompt").click()
    page.locator('.jp-NotebookPanel-toolbar [data-command="notebook:insert-cell-below"]').click()
    new = cells.nth(n)
    new.wait_for()
    editor = new.locator(".cm-content")
    editor.click()
    page.keyboard.insert_text(code)  # no key events: no bracket auto-closing, no shortcuts
    page.keyboard.press("Shift+Enter")
    output = new.locator(".jp-OutputArea-output")
    output.filter(has_text=re.compile("END|Error")).first.wait_for()
    return "\n".join(output.all_inner_texts())


def test_travel_time_panel_redraws_in_chromium(lab, tmp_path):
    from playwright.sync_api import sync_playwright

    base, token, log_path = lab
    console = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=30_000)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.set_default_timeout(UI_TIMEOUT_MS)
        page.on("console", lambda m: console.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None)
        page.on("pageerror", lambda e: console.append(f"pageerror: {e}"))
        try:
            _drive(page, base, token)
        except BaseException:
            shot = tmp_path / "failure.png"
            try:
                page.screenshot(path=str(shot), full_page=True)
                (tmp_path / "failure.html").write_text(page.content())
            except Exception as err:  # the browser may be gone
                shot = f"(no screenshot: {err})"
            print(f"screenshot: {shot}\nbrowser console:\n" + "\n".join(console[-30:]))
            print(f"server log ({log_path}):\n" + log_path.read_text()[-3000:])
            raise
        finally:
            browser.close()


def _drive(page, base, token):
    page.goto(f"{base}/lab/tree/{NOTEBOOK.name}?reset&token={token}")
    config = json.loads(page.locator("#jupyter-config-data").text_content())
    served = {ext["name"] for ext in config["federated_extensions"]}
    assert set(LABEXTENSIONS) <= served, f"server offers front ends {served}, not all of {LABEXTENSIONS}"

    # The kernel must exist and be idle before Run All, or the "Select Kernel" dialog pops up.
    kernel_status = page.locator('.jp-StatusBar-TextItem[title^="Change kernel"]')
    page.wait_for_function(
        "el => el && el.textContent.trim().endsWith('| Idle') && !el.textContent.startsWith('No Kernel')",
        arg=kernel_status.element_handle(), timeout=UI_TIMEOUT_MS)

    page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^Run$")).click()
    page.locator('.lm-Menu-item[data-command="runmenu:run-all"]').click()

    # Run All is done when every code cell shows an execution count (none "[*]" or "[ ]") and
    # the lesson's self-tests printed their "ok".
    outputs = page.locator(".jp-OutputArea-output")
    outputs.filter(has_text="ok: the panel follows its sliders").wait_for()
    page.wait_for_function("""() => {
        const prompts = [...document.querySelectorAll('.jp-Notebook .jp-CodeCell .jp-InputArea-prompt')];
        return prompts.length > 0 && prompts.every(p => /\\[\\d+\\]/.test(p.textContent));
    }""")

    # The panel: the output with the "t1 [s]" slider and an ipympl canvas. A broken front end
    # shows instead the plain-text "VBox(...)" repr (no widget manager), or an error widget where
    # the figure should be: "Failed to load model class 'MPLCanvasModel'...", which ipywidgets 8
    # in JupyterLab 4 may render as an icon reading "Click to show javascript error." and keep
    # the message for the click (seen when ipympl's front end does not load).
    panel = outputs.filter(has=page.locator(".widget-label", has_text="t1 [s]")).filter(
        has=page.locator(".jupyter-matplotlib-canvas-div canvas"))
    broken = (page.get_by_text("Failed to load model class")
              .or_(page.locator(".jupyter-widgets-error-widget"))
              .or_(outputs.filter(has_text="VBox(")))
    panel.or_(broken).first.wait_for()
    assert broken.count() == 0, f"widget front end broken: {broken.all_inner_texts()}"
    for label in ("t1 [s]", "margin [°/s]", "slots k"):
        assert panel.locator(".widget-slider .widget-label", has_text=label).count() == 1, label
    t1 = panel.locator(".widget-slider").filter(has=page.locator(".widget-label", has_text="t1 [s]"))
    handle, readout = t1.locator(".noUi-handle"), t1.locator(".widget-readout")
    message = panel.locator(".widget-html")  # written by the kernel after each re-plan
    canvas = panel.locator(".jupyter-matplotlib-canvas-div canvas").first

    # After Run All the lesson's self-test put t1 back at t1,max.
    panel.scroll_into_view_if_needed()
    page.wait_for_function("el => el.textContent.includes('t1 = 0.652 s')", arg=message.element_handle())
    t1_before = float(readout.inner_text())  # shown as .3f; aria-valuenow is rounded further
    assert t1_before == pytest.approx(0.652, abs=1e-9), t1_before
    kernel_before = _kernel_state(page)
    assert kernel_before["t1"] == pytest.approx(t1_before, abs=1e-3), kernel_before
    assert kernel_before["duration"] == pytest.approx(kernel_before["t1"], abs=1e-9), kernel_before
    panel.scroll_into_view_if_needed()
    before = _settled_canvas(canvas, stash=True)

    # Move t1 the way a student can: type into the readout box and press Enter.
    readout.click()
    readout.fill(f"{T1_NEW}")
    readout.press("Enter")

    page.wait_for_function(f"el => el.textContent.includes('t1 = {T1_NEW:.3f} s')", arg=message.element_handle())
    assert float(readout.inner_text()) == pytest.approx(T1_NEW, abs=1e-9)
    assert float(handle.get_attribute("aria-valuenow")) == pytest.approx(T1_NEW, abs=0.05)
    after = _settled_canvas(canvas, diff=True, unlike=before)
    assert (after["w"], after["h"]) == (before["w"], before["h"]), (before, after)
    print(f"canvas before {before}, after {after}")
    assert after["diff"] > 500, f"only {after['diff']} pixels changed: {before} -> {after}"

    # The kernel agrees: the slider's value and the plan's duration moved.
    kernel_after = _kernel_state(page)
    assert kernel_after["t1"] == pytest.approx(T1_NEW, abs=1e-9)
    assert kernel_after["duration"] == pytest.approx(T1_NEW, abs=1e-9)
    assert kernel_after["peak"] > kernel_before["peak"] + 20, (kernel_before, kernel_after)

    assert broken.count() == 0, f"widget front end broken: {broken.all_inner_texts()}"


def _kernel_state(page) -> dict:
    code = ('import json as _json; print("MOROLAB-STATE " + _json.dumps({"t1": panel.t1.value, '
            '"duration": panel.trajectory.duration, "peak": float(panel.curves[0].get_ydata().max())}) '
            '+ " END")')
    text = _run_scratch_cell(page, code)
    assert "MOROLAB-STATE" in text, text
    return json.loads(text.split("MOROLAB-STATE", 1)[1].rsplit("END", 1)[0])
