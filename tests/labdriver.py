"""JupyterLab in Debian's chromium, driven by Playwright: the pieces the browser tests and
benchmarks/bench_panels.py share.

A private JupyterLab serves a folder on 127.0.0.1 with its state (settings, kernels' IPython
and matplotlib folders) kept under a scratch folder; a headless chromium opens notebooks in it,
runs them with the Run menu and reads what a student would see.

It needs /usr/bin/chromium (Debian's ``chromium`` package) and the ``playwright`` Python
package (no ``playwright install``: the Debian browser is used); ``missing()`` names what is
not there.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
#: Where Jupyter, IPython and matplotlib keep state; each points into the scratch folder.
STATE_DIRS = [
    "JUPYTER_CONFIG_DIR", "JUPYTER_DATA_DIR", "JUPYTER_RUNTIME_DIR", "JUPYTERLAB_SETTINGS_DIR",
    "JUPYTERLAB_WORKSPACES_DIR", "IPYTHONDIR", "MPLCONFIGDIR",
]
#: The front ends the lessons need; they live in the venv's share/jupyter/labextensions.
LABEXTENSIONS = ["@jupyter-widgets/jupyterlab-manager", "jupyter-matplotlib", "bqplot"]
#: A laptop screen (1366 x 768) with JupyterLab's file browser open: the notebook column is about
#: 930 px wide and its view about 650 px high.
VIEWPORT = {"width": 1366, "height": 768}
SERVER_START_S = 30
UI_TIMEOUT_MS = 30_000


def missing() -> list[str]:
    """What the browser tests need and this machine lacks (empty when all is there)."""
    out = []
    if not os.access(CHROMIUM, os.X_OK):
        out.append(CHROMIUM)
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        out.append("the playwright Python package")
    return out


def missing_message(what: list[str]) -> str:
    return (f"needs {' and '.join(what)}: install Debian's chromium package "
            f"(apt-get install chromium) and pip install playwright (no 'playwright install')")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def server_env(scratch: Path, settings: dict | None = None) -> dict:
    """The environment of a private server: every state folder under ``scratch``, no news
    toast, and the JupyterLab settings ``{plugin id: {key: value}}`` given."""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)  # the tests' Agg is for in-process tests, not for the kernel
    for name in STATE_DIRS:
        path = scratch / "state" / name.lower()
        path.mkdir(parents=True, exist_ok=True)
        env[name] = str(path)
    wanted = {"@jupyterlab/apputils-extension:notification": {"fetchNews": "false", "checkForUpdates": False}}
    wanted.update(settings or {})
    for plugin, values in wanted.items():
        package, name = plugin.split(":")
        folder = Path(env["JUPYTERLAB_SETTINGS_DIR"]) / package
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{name}.jupyterlab-settings").write_text(json.dumps(values))
    return env


def labextension_paths(env: dict) -> list[str]:
    """The labextensions folders the server will search (the venv's share/jupyter stays on the
    path although JUPYTER_DATA_DIR is isolated)."""
    probe = ("import json, os; from jupyter_core.paths import jupyter_path; "
             "print(json.dumps([p for p in jupyter_path('labextensions') if os.path.isdir(p)]))")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                         timeout=30, check=True).stdout
    return json.loads(out)


class Lab:
    """A private JupyterLab serving ``root``; use as a context manager."""

    def __init__(self, root: Path, scratch: Path, settings: dict | None = None):
        self.root, self.scratch = Path(root), Path(scratch)
        self.env = server_env(self.scratch, settings)
        self.port, self.token = free_port(), secrets.token_hex(24)
        self.base = f"http://127.0.0.1:{self.port}"
        self.log_path = self.scratch / "jupyterlab.log"
        self.proc = None

    def __enter__(self):
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={self.port}",
             f"--ServerApp.token={self.token}", "--ServerApp.ip=127.0.0.1",
             f"--ServerApp.root_dir={self.root}", "--allow-root", "--ServerApp.port_retries=0",
             "--LabApp.news_url=None", "--LabApp.expose_app_in_browser=True"],
            cwd=self.root, env=self.env, stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True,  # its own group: kernels die with it
        )
        deadline = time.monotonic() + SERVER_START_S
        while True:
            try:
                with urllib.request.urlopen(f"{self.base}/api/status?token={self.token}", timeout=2) as r:
                    if r.status == 200:
                        return self
            except OSError:
                pass
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__()
                raise RuntimeError(f"JupyterLab did not come up (exit {self.proc.poll()}):\n{self.log_tail()}")
            time.sleep(0.2)

    def __exit__(self, *exc):
        for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
        self._log.close()

    def log_tail(self, chars: int = 3000) -> str:
        return self.log_path.read_text()[-chars:]

    def url(self, notebook: str) -> str:
        return f"{self.base}/lab/tree/{notebook}?reset&token={self.token}"

    def api(self, method: str, path: str) -> dict | None:
        req = urllib.request.Request(f"{self.base}{path}", method=method,
                                     headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(req, timeout=10) as r:
            body = r.read()
        return json.loads(body) if body else None


class Browser:
    """Headless chromium with one page; keeps the page's console errors."""

    def __init__(self, viewport: dict | None = None):
        self.viewport = viewport or VIEWPORT
        self.console: list[str] = []

    def __enter__(self):
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self.browser = self._pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=30_000)
        self.page = self.browser.new_page(viewport=self.viewport)
        self.page.set_default_timeout(UI_TIMEOUT_MS)
        self.page.on("console", lambda m: self.console.append(f"{m.type}: {m.text}")
                     if m.type in ("error", "warning") else None)
        self.page.on("pageerror", lambda e: self.console.append(f"pageerror: {e}"))
        self.requests: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        return self

    def __exit__(self, *exc):
        self.browser.close()
        self._pw.stop()

    def evidence(self, folder: Path, name: str = "failure") -> str:
        """A screenshot and the page's HTML in ``folder``; returns a note naming them."""
        shot = folder / f"{name}.png"
        try:
            self.page.screenshot(path=str(shot), full_page=True)
            (folder / f"{name}.html").write_text(self.page.content())
        except Exception as err:  # the browser may be gone
            return f"(no screenshot: {err})"
        return f"screenshot: {shot}\nbrowser console:\n" + "\n".join(self.console[-30:])


def open_notebook(page, lab: Lab, notebook: str, *, reload: bool = False):
    """Open ``notebook`` (a path under the server's root) as the only open document and wait for
    its kernel to be idle. In a page that has JupyterLab loaded already, the other documents are
    closed unsaved and the notebook opened in place (a reload costs seconds); ``reload=True``
    loads the page afresh."""
    in_place = not reload and page.url.startswith(lab.base) and page.evaluate("() => !!window.jupyterapp")
    if in_place:
        page.evaluate("""async (path) => {
            const app = window.jupyterapp;
            for (const w of [...app.shell.widgets('main')]) w.dispose();
            await app.commands.execute('docmanager:open', {path});
        }""", notebook)
    else:
        page.goto(lab.url(notebook))
    wait_for_kernel(page)


def wait_for_kernel(page):
    """Wait until the open notebook's kernel exists and is idle (before Run All, or the "Select
    Kernel" dialog pops up)."""
    status = page.locator('.jp-StatusBar-TextItem[title^="Change kernel"]')
    page.wait_for_function(
        "el => el && el.textContent.trim().endsWith('| Idle') && !el.textContent.startsWith('No Kernel')",
        arg=status.element_handle(), timeout=UI_TIMEOUT_MS)


def served_extensions(page) -> set[str]:
    config = json.loads(page.locator("#jupyter-config-data").text_content())
    return {ext["name"] for ext in config["federated_extensions"]}


def run_all(page, timeout_ms: int = 120_000):
    """Run > Run All Cells, then wait until every code cell shows an execution count."""
    page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^Run$")).click()
    page.locator('.lm-Menu-item[data-command="runmenu:run-all"]').click()
    page.wait_for_function("""() => {
        const prompts = [...document.querySelectorAll('.jp-NotebookPanel:not(.lm-mod-hidden) .jp-CodeCell .jp-InputArea-prompt')];
        return prompts.length > 0 && prompts.every(p => /\\[\\d+\\]/.test(p.textContent));
    }""", timeout=timeout_ms)


def run_scratch_cell(page, code: str) -> str:
    """Append a code cell at the end of the open notebook, run it, return its output text (the
    code must print END or fail), and delete the cell again."""
    cells = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook .jp-Cell")
    n = cells.count()
    # through JupyterLab's own commands: the last cell may be folded (a lesson's check cell)
    page.evaluate("""async (code) => {
        const app = window.jupyterapp;
        const notebook = app.shell.currentWidget.content;
        notebook.activeCellIndex = notebook.widgets.length - 1;
        await app.commands.execute('notebook:insert-cell-below');
        notebook.activeCell.model.sharedModel.setSource(code);
        await app.commands.execute('notebook:run-cell');
    }""", code)
    new = cells.nth(n)
    new.wait_for()
    output = new.locator(".jp-OutputArea-output")
    output.filter(has_text=re.compile("END|Error")).first.wait_for()
    text = "\n".join(output.all_inner_texts())
    page.evaluate("""async () => {   // the notebook as the student left it: the scratch cell goes again
        const app = window.jupyterapp;
        app.shell.currentWidget.content.activeCellIndex = app.shell.currentWidget.content.widgets.length - 1;
        await app.commands.execute('notebook:delete-cell');
    }""")
    return text


def kernel_json(page, expression: str) -> dict:
    """Evaluate a Python expression in the open notebook's kernel and return it through JSON."""
    code = f'import json as _json; print("MOROLAB-STATE " + _json.dumps({expression}) + " END")'
    text = run_scratch_cell(page, code)
    if "MOROLAB-STATE" not in text:
        raise AssertionError(text)
    return json.loads(text.split("MOROLAB-STATE", 1)[1].rsplit("END", 1)[0])
