"""Interactive panels for the lessons: controls that re-plan, and a figure drawn in the browser.

Each panel holds its controls (ipywidgets), a status line, one or two bqplot figures whose marks
it updates, and the latest plan, so a lesson cell shows it and a test cell can move a control
and check the result::

    panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    panel                      # shows the controls and the figure
    panel.t1.value = 0.4       # re-plans at once; panel.schedule is the new plan

The figures are bqplot figures: the kernel sends the new numbers and the browser draws them, so
a panel follows a slider while it is dragged. Every slider sends its value while it moves;
the browser keeps one update in flight and sends only the latest value when the kernel is
ready again, so a slow re-plan drops the stale values instead of queueing them. Each value is
rounded to its slider's step before planning. When the planner refuses the controls' values,
the status line says why and the figure's title says that it still shows the last plan.
"""

from __future__ import annotations

import html
import time

import numpy as np

from .errors import MorolabError, SmallMoveWarning
from .motor import PAPER, as_servos
from .planner import BOUNDARY_MARGIN, continuous_ptp, linear, ptp, schedule, t1_max, via_velocities
from .robots import robot as get_robot
from .sim import SimBackend
from .stepping import linear_stepping

__all__ = ["TravelTimeExplorer", "ViaPointExplorer", "LineExplorer"]

#: matplotlib's first colours, so that a panel's joints look like the lessons' static figures
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
BAND = "#d62728"
#: Below this width (px) a figure's plot area is too narrow to read; panels never ask for less.
MIN_FIGURE_WIDTH = 320


def _w():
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


def _slider(kind: str, label: str, unit: str, *, value, min, max, step, fmt: str | None = None, tip: str = ""):
    """A slider with its whole label visible, its unit in the label and a readable readout."""
    w = _w()
    cls = w.IntSlider if kind == "int" else w.FloatSlider
    extra = {} if fmt is None else {"readout_format": fmt}
    return cls(value=value, min=min, max=max, step=step, description=f"{label} [{unit}]" if unit else label,
               continuous_update=True, tooltip=tip or label, style={"description_width": "11em"},
               layout=w.Layout(width="min(100%, 560px)"), **extra)


def _scales() -> dict:
    """A figure's x and y scales; every mark of the figure is made with them."""
    import bqplot as bq

    return {"x": bq.LinearScale(), "y": bq.LinearScale()}


def _figure(scales: dict, x_label: str, y_label: str, marks, *, height: int = 330, title: str = ""):
    """A bqplot figure that fills its cell's width (never narrower than MIN_FIGURE_WIDTH), with
    room above the plot for a title (where a refused plan is announced)."""
    import bqplot as bq

    axes = [bq.Axis(scale=scales["x"], label=x_label, grid_lines="dashed", label_offset="36px"),
            bq.Axis(scale=scales["y"], label=y_label, side="left", grid_lines="dashed",
                    label_offset="46px", tick_format=".3~g")]
    return bq.Figure(marks=marks, axes=axes, title=title, animation_duration=0, padding_y=0.05,
                     fig_margin={"top": 30, "bottom": 48, "left": 66, "right": 14},
                     layout=_w().Layout(width="100%", min_width=f"{MIN_FIGURE_WIDTH}px", height=f"{height}px"))


def _lines(scales: dict, n: int = 1, **kwargs):
    import bqplot as bq

    return bq.Lines(x=np.zeros(2), y=np.zeros((n, 2)) if n > 1 else np.zeros(2), scales=scales, **kwargs)


def _scatter(scales: dict, color: str, marker: str = "circle", size: int = 24, fill: bool = True):
    import bqplot as bq

    return bq.Scatter(x=np.zeros(0), y=np.zeros(0), colors=[color], marker=marker, default_size=size,
                      fill=fill, stroke=color, scales=scales)


def _set(mark, x, y, **traits):
    """New data for a mark in one message (x and y together, never a frame with one of them)."""
    with mark.hold_sync():
        mark.x, mark.y = x, y
        for name, value in traits.items():
            setattr(mark, name, value)


def _legend(entries) -> str:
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


class _Panel:
    """Shared plumbing: the status line, the whole panel as one box, display."""

    #: The figures (bqplot) and the HTML legend, set by each panel
    figures: list
    legend = None

    def _init_status(self):
        self.message = _w().HTML()
        self.error: str | None = None

    @property
    def widget(self):
        """The whole panel as one ipywidgets box: controls, status line, legend, figures."""
        w = _w()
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


class TravelTimeExplorer(_Panel):
    """Lesson 4: how travel time, start and stop speed and the slot count shape a synchronised
    move under the velocity floor (paper eq 16 and Fig. 5).

    Controls: ``t1`` (s, at most t1,max), ``rest_speed`` (°/s at start and stop, v_min minus the
    planner's ``boundary_margin``; 25 °/s is Fig. 5's), ``slots`` (k) and ``profile``. The figure
    shows each joint's planned velocity, the commanded velocity per slot (steps), the sampled
    values (dots; open triangles where the floor raised them), and shades the speeds below
    v_min, where the PWM would fall into the dead band.

    >>> panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    >>> round(panel.t1.max, 4), panel.slots.value, panel.rest_speed.value
    (0.6524, 10, 25.0)
    >>> panel.t1.value = 0.4
    >>> round(panel.trajectory.duration, 3)
    0.4
    >>> panel
    TravelTimeExplorer(t1 = 0.400 s (t1,max = 0.652 s); peak velocity 186, 55, 100 °/s; PWM 8..50; 0 slot(s) raised to v_min)
    """

    def __init__(self, start, goal, *, profile: str = "cubic", servo=PAPER, slots: int = 10):
        w = _w()
        self.start, self.goal, self.servo = np.asarray(start, float), np.asarray(goal, float), servo
        self.t1_max = t1_max(self.start, self.goal, servo=servo)
        self.v_min = min(s.v_min for s in as_servos(servo, self.start.size))
        lo = max(0.005, np.floor(0.2 * self.t1_max / 0.005) * 0.005)
        self.t1 = _slider("float", "travel time t1", "s", value=self.t1_max, min=lo, max=self.t1_max, step=0.005,
                          fmt=".3f", tip="at most t1,max (eq 16)")
        self.rest_speed = _slider("float", "start/stop speed", "°/s", value=round(self.v_min - BOUNDARY_MARGIN, 6),
                                  min=0.0, max=self.v_min, step=0.5, fmt=".2f",
                                  tip="v_min - boundary_margin: 0 is rest to rest, 25 is Fig. 5")
        self.slots = _slider("int", "slots k", "", value=slots, min=1, max=40, step=1, tip="PWM commands per joint")
        self.profile = w.ToggleButtons(options=["cubic", "quintic"], value=profile, description="profile",
                                       style={"description_width": "11em", "button_width": "7em"})
        n = self.start.size
        colors = COLORS[:n]
        sc = _scales()
        # one time axis, 0..t1,max, for every t1: a shorter move is seen to be shorter, and the
        # band below v_min is drawn once
        sc["x"].min, sc["x"].max = 0.0, float(self.t1_max)
        self.band = _lines(sc, 2, colors=[BAND], fill="between", fill_colors=[BAND], fill_opacities=[0.12],
                           stroke_width=0, opacities=[0.0])
        self.band.x, self.band.y = [0.0, float(self.t1_max)], [[-self.v_min] * 2, [self.v_min] * 2]
        self.curves = _lines(sc, n, colors=colors, stroke_width=1.2, opacities=[0.55] * n)
        self.steps = _lines(sc, n, colors=colors, stroke_width=2)
        self.dots = _scatter(sc, colors[0], size=20)  # every joint's in one mark, coloured per point
        self.raised = _scatter(sc, colors[0], "triangle-up", size=48, fill=False)
        marks = [self.band, self.curves, self.steps, self.dots, self.raised]
        self.figure = _figure(sc, "time [s]", "velocity [°/s]", marks)
        self.figures = [self.figure]
        self.legend = w.HTML(_legend(
            [(c, "line", f"joint {j + 1}") for j, c in enumerate(colors)]
            + [("#888", "line", "thin: planned, thick: commanded"), ("#888", "dot", "sampled"),
               ("#888", "triangle", "raised to v_min"), (BAND, "band", f"|v| < v_min = {self.v_min:g} °/s")]))
        self._init_status()
        self.trajectory = self.schedule = None
        for control in self._controls():
            control.observe(lambda change: self.update(), names="value")
        self.update()

    def _controls(self):
        return [self.profile, self.t1, self.rest_speed, self.slots]

    @property
    def boundary_margin(self) -> float:
        """The planner's ``boundary_margin`` (°/s) for the start/stop speed set."""
        return round(self.v_min - snap(self.rest_speed.value, self.rest_speed), 9)

    def update(self):
        """Re-plan from the controls and redraw."""
        t1 = snap(self.t1.value, self.t1)
        try:
            traj = ptp(self.start, self.goal, profile=self.profile.value, servo=self.servo,
                       t1=t1, boundary_margin=self.boundary_margin)
            sched = schedule(traj, int(self.slots.value))
        except MorolabError as err:
            last = self.trajectory
            self._refuse(err, "" if last is None else f"t1 = {last.duration:.3f} s")
            return
        self.trajectory, self.schedule = traj, sched
        state = traj.sample(200)
        t_steps = np.repeat(np.append(sched.t, sched.duration), 2)[1:-1]
        v_steps = np.repeat(sched.velocity, 2, axis=0)
        _set(self.curves, state.t, state.v.T)
        _set(self.steps, t_steps, v_steps.T)
        joint = np.repeat(np.arange(traj.joints)[None, :], len(sched.t), axis=0)  # (slots, joints)
        colors = [COLORS[j % len(COLORS)] for j in joint.T.ravel()]
        _set(self.dots, np.tile(sched.sample_t, traj.joints), sched.planned.T.ravel(), colors=colors)
        up = sched.raised.T.ravel()
        _set(self.raised, np.tile(sched.sample_t, traj.joints)[up], sched.velocity.T.ravel()[up],
             colors=[c for c, u in zip(colors, up) if u] or [COLORS[0]])
        pwm = np.abs(sched.pwm[sched.pwm != 0])
        self._say(
            f"t1 = {traj.duration:.3f} s (t1,max = {self.t1_max:.3f} s); peak velocity "
            f"{', '.join(f'{v:.0f}' for v in traj.peak_velocity())} °/s; PWM {pwm.min()}..{pwm.max()}; "
            f"{int(sched.raised.sum())} slot(s) raised to v_min"
        )


class ViaPointExplorer(_Panel):
    """Lesson 6: one joint through two via points (paper Fig. 7, eq 18-19). Move the via points'
    angles and see where the joint passes through (mean of the slopes) and where it must turn
    (velocity 0, or the rest speed under the floor). The via velocities are
    ``ml.via_velocities`` of the planned points and times.

    >>> panel = ViaPointExplorer()
    >>> panel.kinds, [round(v, 2) for v in panel.via_velocities]
    (['reversal', 'reversal'], [0.0, 0.0])
    >>> panel.via2.value = 60.0
    >>> panel.kinds, [round(v, 2) for v in panel.via_velocities]
    (['pass-through', 'pass-through'], [27.59, 27.59])
    >>> panel.via1.value = 0.0                      # the start angle again: refused, and said so
    >>> panel.error
    'no joint moves at least 1° in segment 1 (point 1 to point 2): from [0.0] to [0.0]. Drop the repeated point or move it further.'
    >>> panel.via1.value, panel.via2.value = 40.0, 69.00000000000003   # float noise from a browser
    >>> panel.error, float(panel.trajectory.waypoints[2, 0])          # planned at 69°, 1° from the goal
    (None, 69.0)
    """

    def __init__(self, start: float = 0.0, via=(40.0, 20.0), goal: float = 70.0, *, rest_at_zero: bool = True):
        w = _w()
        self.start_angle, self.goal_angle = float(start), float(goal)
        self.via1 = _slider("float", "via point 1", "°", value=float(via[0]), min=-90, max=90, step=1, fmt=".0f")
        self.via2 = _slider("float", "via point 2", "°", value=float(via[1]), min=-90, max=90, step=1, fmt=".0f")
        self.floor = w.Checkbox(value=not rest_at_zero, indent=False,
                                description="rest at v_min - margin (25 °/s) instead of 0 (Fig. 7)",
                                layout=w.Layout(width="auto"))
        sq, sv = _scales(), _scales()
        self.q_line = _lines(sq, colors=[COLORS[0]], stroke_width=2)
        self.q_dots = _scatter(sq, "#888", size=36)
        self.v_line = _lines(sv, colors=[COLORS[1]], stroke_width=2)
        self.pass_dots = _scatter(sv, "#2ca02c", size=64)
        self.turn_dots = _scatter(sv, "#d62728", "square", size=64)
        self.figures = [_figure(sq, "time [s]", "position [°]", [self.q_line, self.q_dots], height=300),
                        _figure(sv, "time [s]", "velocity [°/s]", [self.v_line, self.pass_dots, self.turn_dots],
                                height=300)]
        self.legend = w.HTML(_legend([(COLORS[0], "line", "position"), ("#888", "dot", "points"),
                                      (COLORS[1], "line", "velocity"), ("#2ca02c", "dot", "pass-through point"),
                                      ("#d62728", "square", "reversal")]))
        self._init_status()
        self.trajectory = None
        self.via_velocities: list[float] = []
        self.kinds: list[str] = []
        for control in self._controls():
            control.observe(lambda change: self.update(), names="value")
        self.update()

    def _controls(self):
        return [self.via1, self.via2, self.floor]

    def update(self):
        """Re-plan from the controls and redraw."""
        vias = [snap(self.via1.value, self.via1), snap(self.via2.value, self.via2)]
        points = np.array([self.start_angle, *vias, self.goal_angle])[:, None]
        margin = BOUNDARY_MARGIN if self.floor.value else PAPER.v_min
        try:
            traj = continuous_ptp(points, boundary_margin=margin)
        except MorolabError as err:
            last = self.trajectory
            self._refuse(err, "" if last is None else
                         "via points " + ", ".join(f"{q:g}°" for q in last.waypoints[1:-1, 0]))
            return
        self.trajectory = traj
        state = traj.sample(300)
        v_via = via_velocities(traj.waypoints, traj.breaks)[1:-1, 0]  # eq 18-19, the package's one
        through = v_via != 0
        # under the floor a pass-through point is crossed at (at least) the rest speed the plan uses
        v_drawn = np.array([traj.segments[i].v1[0] for i in range(len(v_via))]) + 0.0
        self.via_velocities = v_drawn.tolist()
        self.kinds = ["pass-through" if x else "reversal" for x in through]
        t_via = traj.breaks[1:-1]
        _set(self.q_line, state.t, state.q[:, 0])
        _set(self.q_dots, traj.breaks, traj.waypoints[:, 0])
        _set(self.v_line, state.t, state.v[:, 0])
        _set(self.pass_dots, t_via[through], v_drawn[through])
        _set(self.turn_dots, t_via[~through], v_drawn[~through])
        self._say(f"via points {vias[0]:g}° and {vias[1]:g}°: {', '.join(self.kinds)}; segment times "
                  f"{', '.join(f'{x:.3f}' for x in traj.durations)} s")


class LineExplorer(_Panel):
    """Lesson 7: a linear move on the RRR SCARA at a chosen resolution, played on the simulator
    both ways: synchronised segments (paper Fig. 10) and min-velocity stepping (Fig. 13). The
    figure draws how far the TCP is from the line against how far along the line it is.

    Every resolution on the slider is worked out once and kept: the first visit of a value
    costs a simulation (about 0.1 s), later ones only the drawing. With ``precompute=True``, in
    a running kernel, the others are worked out one at a time whenever the kernel is idle and
    the slider has rested for a second, nearest first (about 6 s for all 57 on an idle machine),
    so that dragging the slider soon finds them all ready.

    >>> panel = LineExplorer()
    >>> panel.path.n
    24
    >>> sorted(panel.results)
    ['stepping', 'synchronised']
    """

    def __init__(self, start=(161.37, -113.63, 0.0), goal=(161.37, 10.13, 0.0), *, robot="rrr-scara",
                 seed: int = 0, precompute: bool = True):
        w = _w()
        self.robot = get_robot(robot)
        self.start, self.goal, self.seed = np.asarray(start, float), np.asarray(goal, float), seed
        self.resolution = _slider("float", "resolution", "mm", value=5.0, min=2.0, max=30.0, step=0.5, fmt=".1f",
                                  tip="distance between the line's points (eq 22)")
        sc = _scales()
        self.lines = {m: _lines(sc, colors=[c], stroke_width=2)
                      for m, c in (("synchronised", COLORS[0]), ("stepping", COLORS[1]))}
        self.points = _scatter(sc, "#888", size=20)
        self.figure = _figure(sc, "along the line [mm]", "off the line [mm]", [*self.lines.values(), self.points], height=320)
        self.figures = [self.figure]
        self.legend = w.HTML(_legend([(COLORS[0], "line", "synchronised segments (Fig. 10)"),
                                      (COLORS[1], "line", "min-velocity stepping (Fig. 13)"),
                                      ("#888", "dot", "the line's points")]))
        self._init_status()
        self.path = None
        self.results: dict[str, dict] = {}
        self._cache: dict[float, tuple] = {}
        self._moved = 0.0  # time.monotonic() of the slider's last move
        self.resolution.observe(lambda change: self.update(), names="value")
        self.update()
        if precompute:
            self._precompute_when_idle()

    def _controls(self):
        return [self.resolution]

    def _pos(self):
        return np.array([u == "mm" for u in self.robot.pose_units])

    def _work(self, resolution: float):
        """Plan and simulate one resolution: (trajectory, {mode: (along, off, metrics)})."""
        import warnings

        if resolution in self._cache:
            return self._cache[resolution]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SmallMoveWarning)
            traj = linear(self.start, self.goal, robot=self.robot, resolution=resolution)
            sync = SimBackend(self.robot, seed=self.seed).run(schedule(traj, 10))
            from dataclasses import replace

            sync = replace(sync, line=np.array([self.start, self.goal]))
            step = linear_stepping(SimBackend(self.robot, seed=self.seed), self.start, self.goal,
                                   resolution=resolution)
        pos = self._pos()
        a, b = self.start[pos], self.goal[pos]
        d = b - a
        out = {}
        for mode, rec in (("synchronised", sync), ("stepping", step)):
            p = rec.tcp[:, pos]
            s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)  # as metrics() measures the distance
            off = np.linalg.norm(p - (a + s[:, None] * d), axis=1)
            keep = np.unique(np.append(np.linspace(0, len(p) - 1, 600).astype(int), np.argmax(off)))
            out[mode] = (s[keep] * np.linalg.norm(d), off[keep], rec.metrics())
        along_points = (traj.poses[:, pos] - a) @ d / np.linalg.norm(d)
        result = (traj, along_points, out)
        self._cache[resolution] = result
        return result

    def _precompute_when_idle(self, delay: float = 0.05, rest: float = 1.0):
        """Work out the next resolution not yet kept (nearest the slider's first), then come back
        when the kernel's event loop is free again. Outside a running loop it does nothing."""
        import asyncio

        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return
        values = np.arange(self.resolution.min, self.resolution.max + 1e-9, self.resolution.step)

        refused: set[float] = set()

        def step():
            if time.monotonic() - self._moved < rest:  # the student is moving it: keep out of the way
                loop.call_later(rest, step)
                return
            here = snap(self.resolution.value, self.resolution)
            todo = [v for v in (snap(float(x), self.resolution) for x in values)
                    if v not in self._cache and v not in refused]
            if not todo:
                return
            nearest = min(todo, key=lambda v: abs(v - here))
            try:
                self._work(nearest)
            except MorolabError:
                refused.add(nearest)  # the slider will say why when it gets there
            loop.call_later(delay, step)

        loop.call_later(delay, step)

    def update(self):
        """Re-plan (or take the kept result) for the slider's resolution and redraw."""
        self._moved = time.monotonic()
        res = snap(self.resolution.value, self.resolution)
        try:
            traj, along_points, out = self._work(res)
        except MorolabError as err:
            self._refuse(err, "" if self.path is None else f"resolution {self.path.spacing:.3g} mm")
            return
        self.path = traj.path
        self.results = {mode: m for mode, (_, _, m) in out.items()}
        for mode, (along, off, _) in out.items():
            _set(self.lines[mode], along, off)
        _set(self.points, along_points, np.zeros(len(along_points)))
        s, p = self.results["synchronised"], self.results["stepping"]
        self._say(
            f"resolution {res:g} mm: n = {traj.path.n} points; synchronised: off the line by up to "
            f"{s['max_line_deviation_mm']:.1f} mm; stepping: {p['max_line_deviation_mm']:.1f} mm with "
            f"{p['stops']} stop-and-go events"
        )
