"""What every lesson panel shares: the look (colours, the smallest figure width), the controls
(sliders whose whole label shows), bqplot figures and marks, an HTML legend, and :class:`Panel`,
the plumbing of the status line and the display.

The figures are bqplot figures: the kernel sends the new numbers and the browser draws them, so
a panel follows a slider while it is dragged. Every slider sends its value while it moves;
the browser keeps one update in flight and sends only the latest value when the kernel is
ready again, so a slow re-plan drops the stale values instead of queueing them. Each value is
rounded to its slider's step before planning (:func:`snap`). When the planner refuses the
controls' values, the status line says why and the figure's title says that it still shows the
last plan.
"""

from __future__ import annotations

import html
import time

import numpy as np

__all__ = ["COLORS", "BAND", "MIN_FIGURE_WIDTH", "Panel", "ArmPlayer", "snap", "slider", "figure", "lines", "scatter",
           "set_marks", "thin", "per_joint_points", "legend_html", "scales", "ipw", "equal_spans", "nice_ticks",
           "round_span", "when_idle", "REVIVE", "PANEL_CSS"]

#: matplotlib's first colours, so that a panel's joints look like the lessons' static figures
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
BAND = "#d62728"
#: Below this width (px) a figure's plot area is too narrow to read; panels never ask for less.
MIN_FIGURE_WIDTH = 320
#: What a panel says when its figures are shown but its kernel is gone (a reopened notebook, a
#: restarted kernel): the controls then move, and nothing re-plans.
REVIVE = ("This panel is not connected to a running kernel (the notebook was reopened, or its kernel "
          "restarted): it shows its last figures, but its controls do nothing. Run the cells above and this "
          "cell again (Shift+Enter) to bring it back.")
#: The panels' own style: axis titles in the theme's text colour (bqplot's dark theme makes them
#: orange, the colour of joint 2), and the note above shown only where ipywidgets marks a widget
#: as cut off from its kernel.
PANEL_CSS = """
.morolab-panel { --bq-content-font-color: var(--jp-content-font-color1); }
.morolab-revive { display: none; }
.jupyter-widgets-disconnected.morolab-revive, .jupyter-widgets-disconnected .morolab-revive { display: block; }
.morolab-revive .morolab-revive-text { border-left: 4px solid var(--jp-warn-color0, #f57c00);
  padding: 2px 8px; font-weight: bold; color: var(--jp-content-font-color1); }
.morolab-controls .widget-slider, .morolab-controls .widget-toggle-buttons { margin-right: 1.5em; }
"""


def ipw():
    """The ipywidgets module, imported when a panel is made."""
    import ipywidgets

    return ipywidgets


def snap(value: float, slider) -> float:
    """``value`` rounded to ``slider``'s step (counted from its minimum) and kept in its range:
    what the browser meant to send, without its float noise (69.00000000000003 is 69). Where the
    range is not a whole number of steps (0.13 to t1,max = 0.6524), its maximum is one more value:
    the nearer of the last step and the maximum wins, so 0.650 stays 0.650 and the slider's end
    is t1,max.

    >>> import ipywidgets
    >>> snap(69.00000000000003, ipywidgets.FloatSlider(min=-90, max=90, step=1))
    69.0
    >>> t1 = ipywidgets.FloatSlider(min=0.13, max=0.6524, step=0.005)
    >>> snap(0.6524, t1), snap(0.650, t1), snap(0.6512, t1), snap(0.6513, t1)
    (0.6524, 0.65, 0.65, 0.6524)
    """
    lo, hi, step = float(slider.min), float(slider.max), float(slider.step or 0)
    v = min(max(float(value), lo), hi)
    if step <= 0:
        return v
    decimals = max(0, -int(np.floor(np.log10(step))) + 3)
    k = min(round((v - lo) / step), int(np.floor((hi - lo) / step + 1e-9)))
    on_grid = round(lo + k * step, decimals)
    return hi if abs(hi - v) < abs(on_grid - v) else on_grid


def slider(kind: str, label: str, unit: str, *, value, min, max, step, fmt: str | None = None, tip: str = ""):
    """A slider with its whole label visible, its unit in the label and a readable readout."""
    w = ipw()
    cls = w.IntSlider if kind == "int" else w.FloatSlider
    extra = {} if fmt is None else {"readout_format": fmt}
    return cls(value=value, min=min, max=max, step=step, description=f"{label} [{unit}]" if unit else label,
               continuous_update=True, tooltip=tip or label, style={"description_width": "11em"},
               layout=w.Layout(width="min(100%, 440px)"), **extra)


def scales() -> dict:
    """A figure's x and y scales; every mark of the figure is made with them."""
    import bqplot as bq

    return {"x": bq.LinearScale(), "y": bq.LinearScale()}


def figure(scales: dict, x_label: str, y_label: str, marks, *, height: int = 330, title: str = "",
           ticks: int | None = None, **traits):
    """A bqplot figure that fills its cell's width (never narrower than MIN_FIGURE_WIDTH), with
    room above the plot for a title (where a refused plan is announced); ``ticks`` sets how many
    ticks each axis has (for a small square plot); ``traits`` go to the bqplot Figure."""
    import bqplot as bq

    few = {} if ticks is None else {"num_ticks": ticks}
    axes = [bq.Axis(scale=scales["x"], label=x_label, grid_lines="dashed", label_offset="36px", **few),
            bq.Axis(scale=scales["y"], label=y_label, side="left", grid_lines="dashed",
                    label_offset="46px", tick_format=".3~g", **few)]
    return bq.Figure(marks=marks, axes=axes, title=title, animation_duration=0, padding_y=0.05,
                     fig_margin={"top": 30, "bottom": 48, "left": 66, "right": 14},
                     layout=ipw().Layout(width="100%", min_width=f"{MIN_FIGURE_WIDTH}px", height=f"{height}px"),
                     **traits)


def lines(scales: dict, n: int = 1, **kwargs):
    import bqplot as bq

    return bq.Lines(x=np.zeros(2), y=np.zeros((n, 2)) if n > 1 else np.zeros(2), scales=scales, **kwargs)


def scatter(scales: dict, color: str | None, marker: str = "circle", size: int = 24, fill: bool = True):
    """A scatter mark in one colour, or (``color`` None) in a colour per point: its ``colors``
    then list one per point, and an unfilled marker's outline takes its point's colour too."""
    import bqplot as bq

    return bq.Scatter(x=np.zeros(0), y=np.zeros(0), colors=[color or COLORS[0]], marker=marker, default_size=size,
                      fill=fill, stroke=color, scales=scales)


def per_joint_points(t: np.ndarray, values: np.ndarray, colors, keep: np.ndarray | None = None) -> dict:
    """The x, y and colours of one scatter mark holding every joint's points: ``values`` (rows
    of time ``t``, one column per joint), joint after joint, each point in its joint's colour;
    ``keep`` (the same shape as ``values``) picks some of them. One mark, one message.

    >>> points = per_joint_points([0.1, 0.2], [[1, 5], [2, 6]], ["blue", "orange"], keep=[[True, False], [True, True]])
    >>> points["x"].tolist(), points["y"].tolist(), points["colors"]
    ([0.1, 0.2, 0.2], [1.0, 2.0, 6.0], ['blue', 'blue', 'orange'])
    """
    values = np.asarray(values, float)
    keep = np.ones(values.shape, bool) if keep is None else np.asarray(keep, bool)
    joint = np.broadcast_to(np.arange(values.shape[1]), values.shape).T[keep.T]
    return {"x": np.broadcast_to(np.asarray(t, float)[:, None], values.shape).T[keep.T], "y": values.T[keep.T],
            "colors": [colors[j] for j in joint] or [colors[0]]}


#: The most points a panel draws of one recorded curve: a recording holds a sample a millisecond
#: (2,000-4,000 for the lessons' moves), far more than a 300-pixel figure shows, and the browser
#: redraws every point of every mark each time a scale moves.
DRAWN_POINTS = 600


def thin(*columns, most: int = DRAWN_POINTS) -> np.ndarray:
    """The indices of at most about ``most`` samples of a recorded curve (one or more columns of
    the same length) that draw it as all of them do: in each run of consecutive samples, the
    first, and the lowest and highest of every column (so a stop, a peak or a corner of the path
    stays), and the last sample of all.

    >>> speed = np.r_[np.ones(500), 0.0, np.ones(499)]   # one sample at rest in a thousand
    >>> keep = thin(speed, most=60)
    >>> len(keep) <= 60, float(speed[keep].min()), int(keep[-1])
    (True, 0.0, 999)
    """
    columns = [np.asarray(c, float) for c in columns]
    n = len(columns[0])
    if n <= most:
        return np.arange(n)
    size = -(-n // max(1, (most - 1) // (1 + 2 * len(columns))))  # samples in a run
    starts = np.arange(0, n, size)
    runs = len(starts)
    keep = [starts, [n - 1]]
    for column in columns:
        padded = np.concatenate([column, np.full(runs * size - n, column[-1])]).reshape(-1, size)
        keep += [starts + np.nanargmin(padded, axis=1), starts + np.nanargmax(padded, axis=1)]
    return np.unique(np.minimum(np.concatenate(keep), n - 1))


def set_marks(mark, x, y, **traits):
    """New data for a mark in one message (x and y together, never a frame with one of them)."""
    with mark.hold_sync():
        mark.x, mark.y = x, y
        for name, value in traits.items():
            setattr(mark, name, value)


def legend_html(entries) -> str:
    """An HTML legend: (colour, symbol, text) per entry; symbol one of line, dash, dot, square,
    triangle, band."""
    shapes = {
        "line": "display:inline-block;width:18px;height:0;border-top:2px solid {c};vertical-align:middle",
        "dash": "display:inline-block;width:18px;height:0;border-top:2px dashed {c};vertical-align:middle",
        "dot": "display:inline-block;width:8px;height:8px;border-radius:50%;background:{c}",
        "square": "display:inline-block;width:8px;height:8px;background:{c}",
        "triangle": "display:inline-block;width:0;height:0;border-left:5px solid transparent;"
                    "border-right:5px solid transparent;border-bottom:9px solid {c}",
        "band": "display:inline-block;width:18px;height:10px;background:{c};opacity:0.25",
    }
    items = [f"<span style='margin-right:1.2em;white-space:nowrap'><span style='{shapes[s].format(c=c)}'></span> "
             f"{html.escape(text)}</span>" for c, s, text in entries]
    return f"<div style='font-size:90%;line-height:1.8'>{''.join(items)}</div>"


class Panel:
    """Shared plumbing: the status line, the whole panel as one box, display."""

    #: The figures (bqplot) and the HTML legend, set by each panel
    figures: list
    legend = None

    def _init_status(self):
        self.message = ipw().HTML()
        self.message.add_class("morolab-status")
        self.error: str | None = None

    #: Extra widgets shown below the figures (an ArmPlayer, say), set by a panel; and the figures
    #: drawn side by side in the panel's row (all of them, unless a panel says otherwise)
    below: list = []
    row: list | None = None

    @property
    def widget(self):
        """The whole panel as one ipywidgets box: a note shown only when the kernel is gone, the
        controls (side by side where there is room), status line, legend, figures."""
        w = ipw()
        row = self.figures if self.row is None else self.row
        plots = w.Box(row, layout=w.Layout(display="flex", flex_flow="row wrap", width="100%"))
        for fig in row:
            fig.layout.flex = f"1 1 {MIN_FIGURE_WIDTH}px"
        revive = w.HTML(f"<style>{PANEL_CSS}</style><div class='morolab-revive-text' role='note'>"
                        f"{html.escape(REVIVE)}</div>")
        revive.add_class("morolab-revive")
        controls = w.Box(list(self._controls()), layout=w.Layout(display="flex", flex_flow="row wrap", width="100%"))
        controls.add_class("morolab-controls")
        parts = [revive, controls, self.message] + ([self.legend] if self.legend is not None else [])
        box = w.VBox([*parts, plots, *self.below], layout=w.Layout(width="100%"))
        box.add_class("morolab-panel")
        return box

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)

    def __repr__(self) -> str:
        state = f"refused: {self.error}" if self.error else self.message_text
        return f"{type(self).__name__}({state})"

    @property
    def message_text(self) -> str:
        """The status line as plain text."""
        import re

        return html.unescape(re.sub(r"<[^>]+>", "", self.message.value))

    def _say(self, text: str):
        self.error = None
        self.message.value = f"<span role='status'>{html.escape(text)}</span>"
        for fig in self.figures:
            fig.title = ""

    def _refuse(self, err: Exception, shown: str):
        """The planner refused the controls' values: say why, and say which plan is still drawn."""
        self.error = str(err)
        self.message.value = (
            "<span role='alert' style='color:var(--jp-error-color1, #d32f2f);font-weight:bold'>"
            f"Not re-planned: {html.escape(str(err))}</span>")
        for fig in self.figures:
            fig.title = f"still showing the last plan ({shown})" if shown else "no plan"


def equal_spans(fig, points: np.ndarray, *, pad: float = 1.0, step: float | None = None) -> bool:
    """The figure's x and y scales spanning the same distance around ``points`` (x, y), so that
    a straight line looks straight and a millimetre is as long either way. With ``step`` (mm) the
    middle and the half span are whole steps (the half span wide enough for every point), so that
    moves that differ a little share the same scales and the browser need not redraw every mark
    for them. Returns whether a scale changed (a scale set to what it was sends no message).

    >>> from morolab.widgets.panels import figure, lines, scales
    >>> sc = scales()
    >>> fig = figure(sc, "x", "y", [lines(sc)])
    >>> equal_spans(fig, np.array([[0.0, 0.0], [97.0, 12.0]]), step=10.0), (sc["x"].min, sc["x"].max)
    (True, (-10.0, 110.0))
    >>> equal_spans(fig, np.array([[1.0, 0.0], [98.0, 13.0]]), step=10.0)
    False
    """
    low, high = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    half = 0.55 * float((high - low).max()) + pad
    middle = (low + high) / 2
    if step is not None:
        middle = np.round(middle / step) * step
        half = float(np.ceil((max(half, *(np.maximum(high - middle, middle - low) + pad))) / step) * step)
    sx, sy = fig.marks[0].scales["x"], fig.marks[0].scales["y"]
    before = (sx.min, sx.max, sy.min, sy.max)
    with sx.hold_sync(), sy.hold_sync():
        sx.min, sx.max = float(middle[0] - half), float(middle[0] + half)
        sy.min, sy.max = float(middle[1] - half), float(middle[1] + half)
    return (sx.min, sx.max, sy.min, sy.max) != before


def _nice_step(lo: float, hi: float, most: int) -> float:
    """The round step (1, 2, 2.5 or 5 times a power of ten) that cuts [lo, hi] into at most ``most`` parts."""
    span = max(float(hi) - float(lo), 1e-9)
    power = 10.0 ** np.floor(np.log10(span / most))
    return next(m * power for m in (1, 2, 2.5, 5, 10, 20) if span / (m * power) <= most)


def nice_ticks(lo: float, hi: float, most: int = 5) -> np.ndarray:
    """At most ``most`` round tick values (steps of 1, 2, 2.5 or 5 times a power of ten) in
    [lo, hi].

    >>> nice_ticks(-21.3, 186.0).tolist()
    [0.0, 50.0, 100.0, 150.0]
    """
    step = _nice_step(lo, hi, most)
    return np.arange(np.ceil(lo / step) * step, hi + 1e-9, step) + 0.0  # + 0.0: no -0.0


def round_span(scale, values, most: int = 4, keep: float = 0.5) -> None:
    """Set ``scale`` to round bounds enclosing ``values``: each end rounded outwards to a multiple
    of a round step for its own size (109 to 150, -27.6 to -30, 186 to 200). Bounds that already
    enclose the values are kept while the values fill at least ``keep`` of them, so the axis
    grows at once and shrinks only when the data would look lost in it.

    Why: bqplot redraws every mark of a figure when a scale's domain changes (40-60 ms in a
    loaded browser), and a scale left to follow its marks changes with each mark's message.
    Here the axis changes in one message, before the marks', and only now and then (cubic,
    quintic, trapezoid, S-curve and spline of lesson 4's move all fit -30..150 °/s).

    >>> import bqplot
    >>> y = bqplot.LinearScale()
    >>> round_span(y, [-27.59, 130.4]); (y.min, y.max)                # the quintic
    (-30.0, 150.0)
    >>> round_span(y, [-27.59, 88.0]); (y.min, y.max)                 # the S-curve: the same axis
    (-30.0, 150.0)
    >>> round_span(y, [-27.59, 186.3]); (y.min, y.max)                # grows at once
    (-30.0, 200.0)
    >>> round_span(y, [-27.59, 60.0]); (y.min, y.max)                 # and shrinks when half empty
    (-30.0, 60.0)
    >>> round_span(y, [-2.5e-10, 36.7]); (y.min, y.max)               # float noise below zero is zero
    (0.0, 40.0)
    """
    values = np.asarray(values, float)
    lo, hi = min(float(np.nanmin(values)), 0.0), max(float(np.nanmax(values)), 0.0)
    tiny = 1e-6 * max(-lo, hi)  # float noise around zero (-2.5e-10 °/s) is zero
    lo, hi = (0.0 if -lo < tiny else lo), (0.0 if hi < tiny else hi)
    if scale.min is not None and scale.max is not None and scale.min <= lo and hi <= scale.max \
            and hi - lo >= keep * (scale.max - scale.min):
        return

    def outwards(x: float) -> float:
        if x == 0:
            return 0.0
        step = _nice_step(0.0, abs(x), most)
        return float(np.copysign(np.ceil(abs(x) / step - 1e-9) * step, x))

    with scale.hold_sync():
        scale.min, scale.max = outwards(lo), outwards(hi)


class ArmPlayer:
    """A planar robot in its drawing plane, moving: each arm (one per motion, in its own colour)
    with its tool's trace so far, a play button and a time slider that picks the frame. The
    frames are worked out in :meth:`load`; playing only redraws.

    >>> import morolab as ml
    >>> player = ArmPlayer(ml.robot("rrr-scara"), {"plan": COLORS[0]})
    >>> player.load({"plan": ([0.0, 1.0], [[0, 0, 0], [90, 0, 0]])})
    >>> player.frame.value = player.frame.max                  # the last frame: joint 1 at 90°
    >>> round(float(player.arms["plan"].x[-1]), 1), round(float(player.arms["plan"].y[-1]), 1), player.clock.value
    (47.0, -163.4, 't = 1.00 s')
    """

    #: Frames per motion: enough to look continuous at 20 frames a second, few enough to work
    #: out while a slider is dragged.
    FRAMES = 40

    def __init__(self, robot, colors: dict, *, height: int = 300, title: str = "the arm, from above"):
        w = ipw()
        self.robot = robot
        sc = scales()
        self.target = lines(sc, colors=["#888"], stroke_width=1.2, line_style="dashed")
        self.traces = {label: lines(sc, colors=[c], stroke_width=1.5) for label, c in colors.items()}
        self.arms = {label: lines(sc, colors=[c], stroke_width=3, marker="circle", marker_size=20)
                     for label, c in colors.items()}
        x_label, y_label = robot.axis_labels()[:2]
        self.figure = figure(sc, x_label, y_label, [self.target, *self.traces.values(), *self.arms.values()],
                             height=height, title=title, min_aspect_ratio=1, max_aspect_ratio=1)
        self.play = w.Play(value=0, min=0, max=self.FRAMES - 1, step=1, interval=50, description="play")
        self.frame = w.IntSlider(value=0, min=0, max=self.FRAMES - 1, readout=False, description="time",
                                 layout=w.Layout(width="min(100%, 320px)"))
        self.clock = w.HTML(layout=w.Layout(min_width="7em"))
        w.jslink((self.play, "value"), (self.frame, "value"))
        self.controls = w.HBox([self.play, self.frame, self.clock])
        #: The figure and its controls side by side, for a panel that shows the arm on a row of its own
        self.box = w.HBox([self.figure, self.controls], layout=w.Layout(align_items="center", width="100%"))
        self.t = np.zeros(1)
        self._links: dict[str, np.ndarray] = {}
        self._tcp: dict[str, np.ndarray] = {}
        self.frame.observe(lambda change: self.draw(change["new"]), names="value")

    def load(self, motions: dict, *, target=None) -> None:
        """New motions, ``{label: (t, q)}`` (seconds, joint angles per row), on one clock of
        FRAMES frames from 0 to the longest; ``target`` (points, x y) is drawn dashed."""
        end = max(float(np.asarray(t, float)[-1]) for t, _ in motions.values())
        self.t = np.linspace(0.0, end, self.FRAMES)
        for label, (t, q) in motions.items():
            t, q = np.asarray(t, float), np.asarray(q, float)
            at = np.column_stack([np.interp(self.t, t, q[:, j]) for j in range(q.shape[1])])
            frames = [np.column_stack(self.robot.project(self.robot.links(row)[0], row)[:2]) for row in at]
            self._links[label] = np.stack(frames)          # (frame, point, xy)
            self._tcp[label] = self._links[label][:, -1, :]
        points = np.vstack([f.reshape(-1, 2) for f in self._links.values()])
        if target is not None:
            target = np.asarray(target, float)
            set_marks(self.target, target[:, 0], target[:, 1])
            points = np.vstack([points, target[:, :2]])
        if equal_spans(self.figure, points, pad=10.0, step=10.0):  # the same scales: nothing sent
            for axis in self.figure.axes:  # a few round ticks: the plot is small and square
                axis.tick_values = nice_ticks(axis.scale.min, axis.scale.max)
        self.draw(int(self.frame.value))

    def draw(self, i: int) -> None:
        """Show frame ``i``: each arm there, and its tool's trace up to it."""
        i = int(min(max(i, 0), self.FRAMES - 1))
        for label, frames in self._links.items():
            set_marks(self.arms[label], frames[i, :, 0], frames[i, :, 1])
            trace = self._tcp[label][: i + 1]
            set_marks(self.traces[label], trace[:, 0], trace[:, 1])
        self.clock.value = f"t = {self.t[i]:.2f} s"


def when_idle(job, *, last_move, delay: float = 0.05, rest: float = 1.0) -> bool:
    """Do ``job()`` (one small piece of work; it returns False when none is left) whenever the
    kernel's event loop is free and the student has not moved a control for ``rest`` seconds
    (``last_move()``: the time.monotonic() of the last move), until it is done. Returns False,
    doing nothing, outside a running event loop (a script, a test, nbval)."""
    import asyncio

    try:
        loop = asyncio.get_running_loop()
    except RuntimeError:
        return False

    def step():
        if time.monotonic() - last_move() < rest:  # the student is moving it: keep out of the way
            loop.call_later(rest, step)
        elif job():
            loop.call_later(delay, step)

    loop.call_later(delay, step)
    return True
