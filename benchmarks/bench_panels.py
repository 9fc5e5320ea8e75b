"""How fast the lessons' live panels follow their controls, in a real browser.

Serves the lessons from a private JupyterLab, opens each panel's lesson in Debian's chromium,
runs all cells, then moves every control of the panel the way a student does (arrow keys on a
slider's handle, a click on a toggle or checkbox, a choice from a drop-down) and times, in the
page, from the key press (pointer press, or choice) to the last redraw of the panel's figure: the
last paint of an ipympl canvas,
or the last change to the panel's figure (a bqplot figure's SVG) or status line, counted once per
animation frame. A move counts as finished when the panel has been quiet for 0.7 s. Then it drags each slider's handle across a third of its track for two seconds
and counts the frames drawn while the mouse moves.

A drag's "first frame" is timed from the first mouse move; a slider that sends its value only on
release (continuous_update=False) draws nothing while it moves.

Prints, per control: median and 95th percentile of the latency (ms) over the moves, and over the
"new" moves alone, those to a value the run had not set before (a slider's first half, moving
away from its start; each option's first choice): a panel that keeps what it worked out (lesson
4's plans, lesson 9's runs) answers a move back to a setting from what it kept. Then the drag's
frames per second and the time from releasing the mouse to the last frame. Run, not asserted:

    .venv/bin/python benchmarks/bench_panels.py [--moves 24] [--lessons 4,6,7,9] [--settle 12] [--root DIR]

``--root`` serves another copy of the course (a folder holding notebooks/); with PYTHONPATH
pointing at another copy of the package, the kernels import that one (how the "before" figures
in the README were taken).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import labdriver  # noqa: E402

#: lesson file, a label that finds the panel, and the panel's controls: (name, kind, label
#: pattern or options; a toggle with no options given is clicked through all of its buttons)
PANELS = {
    4: ("04_synchronisation.ipynb", r"^travel time", [
        ("t1", "slider", r"^(t1|travel time)"), ("slots", "slider", r"^slots"),
        ("margin", "slider", r"^(margin|start/stop)"), ("profile", "toggle", "")]),
    6: ("06_continuous_ptp.ipynb", r"^via point 1 \[", [
        ("via 1", "slider", r"^via point 1 \["), ("via 1 at", "slider", r"^via point 1 at"),
        ("via 2", "slider", r"^via point 2 \["), ("via 2 at", "slider", r"^via point 2 at"),
        ("goal at", "slider", r"^goal at"), ("rest speed", "checkbox", r"^rest")]),
    7: ("07_linear_movement.ipynb", r"^resolution", [("resolution", "slider", r"^resolution")]),
    9: ("09_beyond_the_paper.ipynb", r"^control$", [("control", "toggle", "open|closed"), ("move", "select", "")]),
}
QUIET_S = 0.7
MOVE_TIMEOUT_S = 8.0

#: Installed before the page loads: timestamps of inputs and of figure redraws in the panel
#: under test (the element marked data-bench).
HOOKS = """
window.__redraws = [];
window.__t0 = null;
let frame = 0, lastFrame = -1;
const tick = () => { frame++; requestAnimationFrame(tick); };
requestAnimationFrame(tick);
const record = () => { if (frame !== lastFrame) { lastFrame = frame; window.__redraws.push(performance.now()); } };
const inPanel = el => el && el.closest && el.closest('[data-bench]');
const isControl = el => el.closest(
    '.widget-slider, .widget-toggle-buttons, .widget-checkbox, .widget-readout, .widget-dropdown');
const proto = CanvasRenderingContext2D.prototype, draw = proto.drawImage, put = proto.putImageData;
proto.drawImage = function (...a) {
    if (inPanel(this.canvas) && this.canvas.closest('.jupyter-matplotlib')) record();
    return draw.apply(this, a);
};
proto.putImageData = function (...a) {
    if (inPanel(this.canvas) && this.canvas.closest('.jupyter-matplotlib')) record();
    return put.apply(this, a);
};
new MutationObserver(muts => {
    for (const m of muts) {
        const el = m.target.nodeType === 1 ? m.target : m.target.parentElement;
        if (inPanel(el) && !isControl(el)) { record(); return; }
    }
}).observe(document, {subtree: true, childList: true, attributes: true, characterData: true});
for (const type of ['keydown', 'pointerdown'])
    document.addEventListener(type, () => { window.__t0 = performance.now(); }, true);
document.addEventListener('change', (e) => {   // a choice from a drop-down (no key, no pointer)
    if (e.target && e.target.tagName === 'SELECT') window.__t0 = performance.now();
}, true);
"""


def _wait_quiet(page, since: float | None = None) -> list[float]:
    """Wait until the figure has redrawn and then stayed quiet for QUIET_S; return the redraw
    times (ms, page clock)."""
    deadline = time.monotonic() + MOVE_TIMEOUT_S
    while time.monotonic() < deadline:
        time.sleep(0.05)
        state = page.evaluate("() => [window.__redraws, performance.now()]")
        redraws, now = state
        if redraws and now - redraws[-1] > QUIET_S * 1000:
            return redraws
    return page.evaluate("() => window.__redraws")


def _move(page, action) -> float | None:
    page.evaluate("() => { window.__redraws = []; window.__t0 = null; }")
    action()
    redraws = _wait_quiet(page)
    t0 = page.evaluate("() => window.__t0")
    if not redraws or t0 is None:
        return None
    return redraws[-1] - t0


def _percentile(values, p):
    values = sorted(values)
    k = (len(values) - 1) * p / 100
    lo, hi = int(k), min(int(k) + 1, len(values) - 1)
    return values[lo] + (values[hi] - values[lo]) * (k - lo)


def _panel(page, pattern):
    outputs = page.locator(".jp-OutputArea-output")
    return outputs.filter(has=page.locator(".widget-label", has_text=re.compile(pattern))).first


def bench_lesson(page, lab, lesson: int, moves: int, settle: float) -> list[tuple]:
    notebook, finder, controls = PANELS[lesson]
    labdriver.open_notebook(page, lab, f"notebooks/{notebook}")
    labdriver.run_all(page)
    panel = _panel(page, finder)
    panel.scroll_into_view_if_needed()
    panel.evaluate("el => el.setAttribute('data-bench', '1')")
    time.sleep(settle)  # a student reads before touching the panel (lesson 7 prepares its values)
    rows = []
    for name, kind, pattern in controls:
        times, fresh, missed = [], [], 0

        def record(latency, new: bool):
            nonlocal missed
            if latency is None:
                missed += 1
            else:
                times.append(latency)
                fresh.append(latency) if new else None

        if kind == "slider":
            slider = panel.locator(".widget-slider").filter(has=page.locator(".widget-label", has_text=re.compile(pattern)))
            handle = slider.locator(".noUi-handle")
            value = float(handle.get_attribute("aria-valuenow"))
            lo, hi = float(handle.get_attribute("aria-valuemin")), float(handle.get_attribute("aria-valuemax"))
            first_key = "ArrowLeft" if value - lo > hi - value else "ArrowRight"  # towards the room
            other = "ArrowRight" if first_key == "ArrowLeft" else "ArrowLeft"
            handle.focus()
            for i in range(moves):
                key = first_key if i < moves // 2 else other
                record(_move(page, lambda: page.keyboard.press(key)), i < moves // 2)  # away, then back
            drag = _drag(page, slider, handle)
            _restore(page, slider, value)  # the next control starts from the panel's defaults
        elif kind == "select":
            select = panel.locator("select")
            options = select.locator("option").all_text_contents()
            for i in range(moves):
                option = options[(i + 1) % len(options)]
                record(_move(page, lambda: select.select_option(label=option)), i < len(options) - 1)
            drag = None
        else:
            if kind == "toggle":
                buttons = panel.locator(".widget-toggle-buttons button")
                options = pattern.split("|") if pattern else [b.strip() for b in buttons.all_text_contents()]
                if not pattern:  # every option in turn, starting with the one after the first (chosen)
                    options = options[1:] + options[:1]
                targets = [buttons.filter(has_text=re.compile(f"^{re.escape(opt)}$")) for opt in options]
            else:
                targets = [panel.locator(".widget-checkbox input")]
            for i in range(moves):
                target = targets[i % len(targets)]
                record(_move(page, lambda: target.click()), i < len(targets))
            drag = None
        rows.append((lesson, name, times, fresh, missed, drag))
    return rows


def _restore(page, slider, value: float) -> None:
    """Type the slider's first value back into its readout, and wait until the panel is quiet."""
    readout = slider.locator(".widget-readout")
    readout.click()
    readout.fill(f"{value:g}")
    readout.press("Enter")
    _wait_quiet(page)


def _drag(page, slider, handle, seconds: float = 2.0, steps: int = 40):
    """Drag the handle a third of the track (towards the far end) over ``seconds``; frames/s
    while moving, ms from the first move to the first frame, and from release to the last."""
    track = slider.locator(".noUi-base").bounding_box()
    box = handle.bounding_box()
    x0, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    span = track["width"] / 3 * (-1 if x0 > track["x"] + track["width"] / 2 else 1)
    page.evaluate("() => { window.__redraws = []; }")
    page.mouse.move(x0, y)
    page.mouse.down()
    start = page.evaluate("() => performance.now()")
    for i in range(1, steps + 1):
        frac = i / steps
        page.mouse.move(x0 + span * frac, y)
        time.sleep(seconds / steps)
    end = page.evaluate("() => performance.now()")
    page.mouse.up()
    redraws = _wait_quiet(page)
    during = [t for t in redraws if start <= t <= end]
    fps = len(during) / ((end - start) / 1000)
    first = max(0.0, redraws[0] - start) if redraws else None  # 0: drawn as the mouse pressed
    tail = max(0.0, redraws[-1] - end) if redraws else None  # 0: up to date when released
    return fps, first, tail


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--moves", type=int, default=24, help="moves per control (default 24)")
    parser.add_argument("--lessons", default="4,6,7,9", help="lessons to measure (default 4,6,7,9)")
    parser.add_argument("--root", type=Path, default=labdriver.ROOT, help="the course folder to serve")
    parser.add_argument("--settle", type=float, default=12.0,
                        help="seconds between Run All and the first move (default 12)")
    parser.add_argument("--scale", type=float, default=1.0, help="device pixel ratio (2 for a high-DPI screen)")
    args = parser.parse_args(argv)
    lack = labdriver.missing()
    if lack:
        sys.exit(labdriver.missing_message(lack))
    lessons = [int(x) for x in args.lessons.split(",")]
    load = os.getloadavg()
    print(f"bench_panels: {args.moves} moves per control, {os.cpu_count()} CPUs, load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the start, device scale {args.scale:g}, "
          f"{args.settle:g} s after Run All")
    scratch = Path(tempfile.mkdtemp(prefix="morolab-bench-"))
    try:
        root = scratch / "root"
        shutil.copytree(args.root / "notebooks", root / "notebooks")
        rows = []
        with labdriver.Lab(root, scratch) as lab:
            viewport = dict(labdriver.VIEWPORT)
            with labdriver.Browser(viewport) as b:
                if args.scale != 1.0:
                    b.page.close()
                    b.page = b.browser.new_page(viewport=viewport, device_scale_factor=args.scale)
                    b.page.set_default_timeout(labdriver.UI_TIMEOUT_MS)
                b.page.add_init_script(HOOKS)
                for lesson in lessons:
                    rows += bench_lesson(b.page, lab, lesson, args.moves, args.settle)
        print(f"{'lesson':>6} {'control':<11} {'moves':>5} {'median ms':>9} {'p95 ms':>7} "
              f"{'new':>4} {'new med':>7} {'new p95':>7} "
              f"{'drag fps':>8} {'drag 1st ms':>11} {'release->last ms':>16}")
        for lesson, name, times, fresh, missed, drag in rows:
            med = f"{statistics.median(times):9.0f}" if times else f"{'-':>9}"
            p95 = f"{_percentile(times, 95):7.0f}" if times else f"{'-':>7}"
            new = (f"{len(fresh):>4} {statistics.median(fresh):7.0f} {_percentile(fresh, 95):7.0f}" if fresh
                   else f"{0:>4} {'-':>7} {'-':>7}")
            if drag:
                fps, first, tail = drag
                d = f"{fps:8.1f} {first if first is not None else float('nan'):11.0f} {tail if tail is not None else float('nan'):16.0f}"
            else:
                d = f"{'-':>8} {'-':>11} {'-':>16}"
            note = f"  ({missed} without a redraw)" if missed else ""
            print(f"{lesson:>6} {name:<11} {len(times):>5} {med} {p95} {new} {d}{note}")
        load = os.getloadavg()
        print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
