"""Lesson 9's panel: the same move with the closed loop switched on or off, on a robot the lesson
gives (beyond the paper)."""

from __future__ import annotations

import html
import time

import numpy as np

from ..backend import Backend
from ..control import ClosedLoop
from ..controller import Controller, OpenLoop
from ..errors import InvalidInputError, MorolabError
from ..planner import ptp
from ..stepping import Stepping
from ..urls import open_backend
from .panels import COLORS, Panel, equal_spans, figure, ipw, legend_html, lines, scales, scatter, set_marks, thin, when_idle

__all__ = ["ControlPanel", "PANEL_MOVES"]

#: What the panel offers: name -> (kind, start pose, goal pose) on the rrr-scara.
PANEL_MOVES = {
    "PTP (209, 0) -> (150, -100)": ("ptp", (209, 0, 0), (150, -100, 0)),
    "PTP (209, 0) -> (180, 60)": ("ptp", (209, 0, 0), (180, 60, 0)),
    "line of Fig. 10": ("line", (161.37, -113.63, 0), (161.37, 10.13, 0)),
    "line (100, 100) -> (190, 20)": ("line", (100, 100, 0), (190, 20, 0)),
}
#: The robot the moves are for.
PANEL_ROBOT = "rrr-scara"
#: Why the panel shows each setting's first run, and not a new one per click.
KEPT = ("Each setting is run once and kept. Run again, a closed-loop move ends a few tenths of a millimetre "
        "elsewhere: its estimator draws random guesses and goes on learning the motors from run to run.")


class ControlPanel(Panel):
    """Switch the closed loop on and off on one move and compare path, speed and metrics.

    ``backend`` is the robot the moves run on: a Backend (the lesson's ``ml.SimBackend``) or a
    URL for :func:`~morolab.open_backend` (``"sim:rrr-scara?seed=0"``); it must be an
    rrr-scara, which :data:`PANEL_MOVES` are for. ``control`` is "open" (the paper's ways: a PTP
    plan's PWM schedule, :class:`~morolab.OpenLoop`; a line by min-velocity stepping,
    :class:`~morolab.Stepping`) or "closed" (``controller``, default :class:`~morolab.ClosedLoop`);
    ``move`` one of :data:`PANEL_MOVES`. Changing a control shows that setting's run: the TCP's
    path and speed. Each setting is run once and kept (``panel.runs``): a closed loop's estimator
    draws random guesses and goes on learning the motors, so a second run of the same move would
    end a few tenths of a millimetre elsewhere, and the panel says so rather than show a figure
    that changes from click to click. In a running kernel the settings not yet seen are run one
    at a time while the panel is idle, so a click later costs only the drawing; a click on one
    not yet run says it is running first. ``panel.recording`` and ``panel.metrics`` hold the run
    shown.

    >>> panel = ControlPanel("sim:rrr-scara?seed=0", control="open", move="PTP (209, 0) -> (150, -100)")
    >>> panel.metrics["final_tcp_error_mm"] > 1
    True
    >>> panel.control.value = "closed"
    >>> panel.metrics["final_tcp_error_mm"] < 1, panel.recording.trace is not None
    (True, True)
    """

    def __init__(self, backend, *, control: str = "closed", move: str = "line of Fig. 10", controller=None):
        if control not in ("open", "closed"):
            raise InvalidInputError(f"control must be 'open' or 'closed', got {control!r}.")
        if move not in PANEL_MOVES:
            raise InvalidInputError(f"unknown move {move!r}: choose one of {', '.join(map(repr, PANEL_MOVES))}.")
        if controller is not None and not isinstance(controller, Controller):
            raise InvalidInputError(f"controller must be a controller (ml.ClosedLoop(), ml.OnBoardLoop()), "
                                    f"got {controller!r}.")
        self.backend = _backend(backend)
        self.controllers = {"closed": controller if controller is not None else ClosedLoop(),
                            "open ptp": OpenLoop(slots=10), "open line": Stepping()}
        w = ipw()
        self.control = w.ToggleButtons(options=["open", "closed"], value=control, description="control")
        self.move = w.Dropdown(options=list(PANEL_MOVES), value=move, description="move",
                               layout=w.Layout(width="360px"))
        self.table = w.HTML()
        self.note = w.HTML(f"<i style='font-size:90%'>{html.escape(KEPT)}</i>")
        self._init_figures()
        self._init_status()
        self.recording = None
        self.metrics: dict = {}
        self.runs: dict[tuple[str, str], tuple] = {}
        self._moved = 0.0  # time.monotonic() of the last click
        for widget in (self.control, self.move):
            widget.observe(lambda _: self.update(), names="value")
        self.update()
        self._run_the_others_when_idle()

    @property
    def controller(self) -> Controller:
        """The closed loop the panel switches on."""
        return self.controllers["closed"]

    def _init_figures(self) -> None:
        sp, sv = scales(), scales()
        self.target = lines(sp, colors=["#888"], stroke_width=1.5, line_style="dashed")
        self.path = lines(sp, colors=[COLORS[0]], stroke_width=2)
        self.goal = scatter(sp, COLORS[3], size=64)
        self.speed = lines(sv, colors=[COLORS[0]], stroke_width=1.5)
        self.figures = [figure(sp, "x [mm]", "y [mm]", [self.target, self.path, self.goal], height=300,
                               min_aspect_ratio=1, max_aspect_ratio=1),
                        figure(sv, "t [s]", "TCP speed [mm/s]", [self.speed], height=300)]
        self.legend = ipw().HTML(legend_html([("#888", "dash", "start to goal (the line)"),
                                              (COLORS[0], "line", "the TCP"), (COLORS[3], "dot", "goal")]))

    def _controls(self):
        return [ipw().HBox([self.control, self.move]), ipw().VBox([self.table, self.note])]

    def _run(self, control: str, move: str) -> tuple:
        """The run of one setting, (recording, metrics), made once and kept."""
        key = (control, move)
        if key not in self.runs:
            kind, start, goal = PANEL_MOVES[move]
            controller = self.controllers["closed" if control == "closed" else f"open {kind}"]
            if kind == "ptp":
                rec = controller.run(self.backend, ptp(start, goal, robot=self.backend.robot))
            else:
                rec = controller.linear(self.backend, start, goal)
            self.runs[key] = (rec, rec.metrics())
        return self.runs[key]

    def _run_the_others_when_idle(self) -> None:
        def job() -> bool:
            todo = [(c, m) for c in self.control.options for m in PANEL_MOVES if (c, m) not in self.runs]
            if todo:
                try:
                    self._run(*todo[0])
                except MorolabError:
                    self.runs[todo[0]] = None  # said when the student asks for it
            return len(todo) > 1

        when_idle(job, last_move=lambda: self._moved)

    def update(self) -> None:
        """Show the chosen move with the chosen control (running it first if it was not yet run)."""
        self._moved = time.monotonic()
        key = (self.control.value, self.move.value)
        if self.runs.get(key, ()) is None:
            del self.runs[key]
        if key not in self.runs:
            self._say(f"running the {key[0]} loop on {key[1]} (about a second; the panel keeps every run)")
        try:
            self.recording, self.metrics = self._run(*key)
        except MorolabError as err:
            self._refuse(err, "" if self.recording is None else self.recording.mode)
            return
        kind, start, goal = PANEL_MOVES[self.move.value]
        self._draw(start, goal)

    def _draw(self, start, goal) -> None:
        rec, m = self.recording, self.metrics
        set_marks(self.target, [start[0], goal[0]], [start[1], goal[1]])
        drawn = thin(rec.tcp[:, 0], rec.tcp[:, 1])
        set_marks(self.path, rec.tcp[drawn, 0], rec.tcp[drawn, 1])
        set_marks(self.goal, [goal[0]], [goal[1]])
        equal_spans(self.figures[0], np.vstack([rec.tcp[:, :2], [start[:2], goal[:2]]]), step=10.0)
        speed = np.linalg.norm(np.gradient(rec.tcp[:, :2], rec.t, axis=0), axis=1)
        drawn = thin(speed)
        set_marks(self.speed, rec.t[drawn], speed[drawn])
        rows = [("time", f"{m['duration_s']:.2f} s"), ("final TCP error", f"{m['final_tcp_error_mm']:.2f} mm")]
        if "max_line_deviation_mm" in m:
            rows.append(("off the line", f"{m['max_line_deviation_mm']:.2f} mm"))
        rows += [("stops", str(m["stops"])), ("peak jerk", f"{m['peak_jerk']:.3g} mm/s³"),
                 ("RMS jerk", f"{m['rms_jerk']:.3g} mm/s³")]
        head = "".join(f"<th style='padding:0 1em 0 0;font-weight:normal'>{a}</th>" for a, _ in rows)
        cells = "".join(f"<td style='padding:0 1em 0 0'><b>{b}</b></td>" for _, b in rows)
        self.table.value = f"<table><tr>{head}</tr><tr>{cells}</tr></table>"  # one row: the figures stay in view
        self._say(f"{self.control.value} loop, {self.move.value}: final {m['final_tcp_error_mm']:.2f} mm, "
                  f"{m['stops']} stops, {m['duration_s']:.2f} s ({rec.mode})")


def _backend(backend) -> Backend:
    """The panel's robot: a Backend, or one opened from a URL; an rrr-scara."""
    if isinstance(backend, str):
        backend = open_backend(backend, robot=PANEL_ROBOT)
    if not isinstance(backend, Backend):
        raise InvalidInputError(f"ControlPanel needs a Backend (ml.SimBackend('rrr-scara')) or a backend URL "
                                f"('sim:rrr-scara?seed=0'), got {backend!r}.")
    if backend.robot is None or backend.robot.name != PANEL_ROBOT:
        raise InvalidInputError(f"the panel's moves are for the {PANEL_ROBOT}: give a backend of that robot, "
                                f"not {backend!r}.")
    return backend

