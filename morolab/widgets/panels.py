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

import numpy as np

__all__ = ["COLORS", "BAND", "MIN_FIGURE_WIDTH", "Panel", "snap", "slider", "figure", "lines", "scatter", "set_marks",
           "legend_html", "scales", "ipw"]

#: matplotlib's first colours, so that a panel's joints look like the lessons' static figures
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
BAND = "#d62728"
#: Below this width (px) a figure's plot area is too narrow to read; panels never ask for less.
MIN_FIGURE_WIDTH = 320


def ipw():
    """The ipywidgets module, imported when a panel is made."""
    import ipywidgets

    return ipywidgets


def snap(value: float, slider) -> float:
    """``value`` rounded to ``slider``'s step (counted from its minimum) and kept in its range:
    what the browser meant to send, without its float noise (69.00000000000003 is 69).

    >>> import ipywidgets
    >>> snap(69.00000000000003, ipywidgets.FloatSlider(min=-90, max=90, step=1))
    69.0
    >>> snap(0.6524, ipywidgets.FloatSlider(min=0.13, max=0.6524, step=0.005))   # its max stays
    0.6524
    """
    lo, hi, step = float(slider.min), float(slider.max), float(slider.step or 0)
    v = min(max(float(value), lo), hi)
    if step <= 0:
        return v
    if v >= hi - step / 2:
        return hi  # the top of a range that is not a whole number of steps (t1,max) stays reachable
    decimals = max(0, -int(np.floor(np.log10(step))) + 3)
    return round(lo + round((v - lo) / step) * step, decimals)


def slider(kind: str, label: str, unit: str, *, value, min, max, step, fmt: str | None = None, tip: str = ""):
    """A slider with its whole label visible, its unit in the label and a readable readout."""
    w = ipw()
    cls = w.IntSlider if kind == "int" else w.FloatSlider
    extra = {} if fmt is None else {"readout_format": fmt}
    return cls(value=value, min=min, max=max, step=step, description=f"{label} [{unit}]" if unit else label,
               continuous_update=True, tooltip=tip or label, style={"description_width": "11em"},
               layout=w.Layout(width="min(100%, 560px)"), **extra)


def scales() -> dict:
    """A figure's x and y scales; every mark of the figure is made with them."""
    import bqplot as bq

    return {"x": bq.LinearScale(), "y": bq.LinearScale()}


def figure(scales: dict, x_label: str, y_label: str, marks, *, height: int = 330, title: str = "", **traits):
    """A bqplot figure that fills its cell's width (never narrower than MIN_FIGURE_WIDTH), with
    room above the plot for a title (where a refused plan is announced); ``traits`` go to the
    bqplot Figure."""
    import bqplot as bq

    axes = [bq.Axis(scale=scales["x"], label=x_label, grid_lines="dashed", label_offset="36px"),
            bq.Axis(scale=scales["y"], label=y_label, side="left", grid_lines="dashed",
                    label_offset="46px", tick_format=".3~g")]
    return bq.Figure(marks=marks, axes=axes, title=title, animation_duration=0, padding_y=0.05,
                     fig_margin={"top": 30, "bottom": 48, "left": 66, "right": 14},
                     layout=ipw().Layout(width="100%", min_width=f"{MIN_FIGURE_WIDTH}px", height=f"{height}px"),
                     **traits)


def lines(scales: dict, n: int = 1, **kwargs):
    import bqplot as bq

    return bq.Lines(x=np.zeros(2), y=np.zeros((n, 2)) if n > 1 else np.zeros(2), scales=scales, **kwargs)


def scatter(scales: dict, color: str, marker: str = "circle", size: int = 24, fill: bool = True):
    import bqplot as bq

    return bq.Scatter(x=np.zeros(0), y=np.zeros(0), colors=[color], marker=marker, default_size=size,
                      fill=fill, stroke=color, scales=scales)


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
        self.error: str | None = None

    @property
    def widget(self):
        """The whole panel as one ipywidgets box: controls, status line, legend, figures."""
        w = ipw()
        plots = w.Box(self.figures, layout=w.Layout(display="flex", flex_flow="row wrap", width="100%"))
        for fig in self.figures:
            fig.layout.flex = f"1 1 {MIN_FIGURE_WIDTH}px"
        parts = [*self._controls(), self.message] + ([self.legend] if self.legend is not None else []) + [plots]
        box = w.VBox(parts, layout=w.Layout(width="100%"))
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
