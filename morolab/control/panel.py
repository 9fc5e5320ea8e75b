"""A lesson panel: the same move with the closed loop switched on or off (plain ipywidgets)."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError
from ..planner import ptp, schedule
from ..stepping import linear_stepping

__all__ = ["ControlPanel", "PANEL_MOVES"]

#: What the panel offers: name -> (kind, start pose, goal pose) on the rrr-scara.
PANEL_MOVES = {
    "PTP (209, 0) -> (150, -100)": ("ptp", (209, 0, 0), (150, -100, 0)),
    "PTP (209, 0) -> (180, 60)": ("ptp", (209, 0, 0), (180, 60, 0)),
    "line of Fig. 10": ("line", (161.37, -113.63, 0), (161.37, 10.13, 0)),
    "line (100, 100) -> (190, 20)": ("line", (100, 100, 0), (190, 20, 0)),
}


class ControlPanel:
    """Switch the controller on and off on one move and compare path, speed and metrics.

    ``control`` is "open" (a PTP plan's PWM schedule as the paper plays it; for a line, the
    paper's min-velocity stepping) or "closed" (:class:`~morolab.ClosedLoop`); ``move`` one of
    :data:`PANEL_MOVES`. The panel runs on its own simulated rrr-scara (motor ``seed``); changing
    a control re-runs the move and redraws. ``panel.recording`` and ``panel.metrics`` hold the
    latest run.

    >>> panel = ControlPanel(control="open", move="PTP (209, 0) -> (150, -100)")
    >>> panel.metrics["final_tcp_error_mm"] > 1
    True
    >>> panel.control.value = "closed"
    >>> panel.metrics["final_tcp_error_mm"] < 1
    True
    """

    def __init__(self, *, control: str = "closed", move: str = "line of Fig. 10", seed: int = 0, controller=None):
        import ipywidgets as w
        import matplotlib.pyplot as plt

        from ..sim import SimBackend
        from .tracker import ClosedLoop

        if control not in ("open", "closed"):
            raise InvalidInputError(f"control must be 'open' or 'closed', got {control!r}.")
        if move not in PANEL_MOVES:
            raise InvalidInputError(f"unknown move {move!r}: choose one of {', '.join(map(repr, PANEL_MOVES))}.")
        self.backend = SimBackend("rrr-scara", seed=seed)
        self.controller = controller if controller is not None else ClosedLoop()
        self.control = w.ToggleButtons(options=["open", "closed"], value=control, description="control")
        self.move = w.Dropdown(options=list(PANEL_MOVES), value=move, description="move", layout=w.Layout(width="360px"))
        self.table = w.HTML()
        self.output = w.Output()
        with plt.ioff():
            self.figure, self.axes = plt.subplots(2, 1, figsize=(7, 6.4))
        plt.close(self.figure)  # shown through the Output only
        self.recording = None
        self.metrics: dict = {}
        self.control.observe(lambda _: self.update(), names="value")
        self.move.observe(lambda _: self.update(), names="value")
        self.update()

    def update(self) -> None:
        """Run the chosen move with the chosen control and redraw."""
        kind, start, goal = PANEL_MOVES[self.move.value]
        robot = self.backend.robot
        closed = self.control.value == "closed"
        if kind == "ptp":
            plan = ptp(start, goal, robot=robot)
            rec = self.controller.run(self.backend, plan) if closed else self.backend.run(schedule(plan, 10))
        else:
            rec = self.controller.linear(self.backend, start, goal) if closed else linear_stepping(self.backend, start, goal)
        self.recording, self.metrics = rec, rec.metrics()
        self._draw(kind, start, goal)

    def _draw(self, kind, start, goal) -> None:
        rec, m = self.recording, self.metrics
        path, speed = self.axes
        for ax in self.axes:
            ax.clear()
        path.plot([start[0], goal[0]], [start[1], goal[1]], ":", color="0.4", label="straight line" if kind == "line" else "start-goal")
        path.plot(rec.tcp[:, 0], rec.tcp[:, 1], label=rec.mode)
        path.plot(goal[0], goal[1], "k+", ms=12)
        path.set_xlabel("x [mm]")
        path.set_ylabel("y [mm]")
        path.set_aspect("equal", adjustable="datalim")
        path.legend(fontsize=8)
        tcp_speed = np.linalg.norm(np.gradient(rec.tcp[:, :2], rec.t, axis=0), axis=1)
        speed.plot(rec.t, tcp_speed)
        speed.set_xlabel("t [s]")
        speed.set_ylabel("TCP speed [mm/s]")
        speed.set_title(f"{m['stops']} stops, RMS jerk {m['rms_jerk']:.3g} mm/s³", fontsize=9)
        self.figure.tight_layout()
        rows = [("time", f"{m['duration_s']:.2f} s"), ("final TCP error", f"{m['final_tcp_error_mm']:.2f} mm")]
        if "max_line_deviation_mm" in m:
            rows.append(("off the line", f"{m['max_line_deviation_mm']:.2f} mm"))
        rows += [("stops", str(m["stops"])), ("peak jerk", f"{m['peak_jerk']:.3g} mm/s³")]
        self.table.value = "<table>" + "".join(f"<tr><td>{a}</td><td><b>{b}</b></td></tr>" for a, b in rows) + "</table>"
        try:
            from IPython import get_ipython
        except ImportError:  # pragma: no cover
            return
        if get_ipython() is not None:
            from IPython.display import display

            self.output.clear_output(wait=True)
            with self.output:
                display(self.figure)

    @property
    def widget(self):
        """The whole panel as one ipywidgets box."""
        import ipywidgets as w

        return w.VBox([w.HBox([self.control, self.move]), self.table, self.output])

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)

    def __repr__(self) -> str:
        m = self.metrics
        return (f"ControlPanel({self.control.value} loop, {self.move.value}: final {m['final_tcp_error_mm']:.2f} mm, "
                f"{m['stops']} stops, {m['duration_s']:.2f} s)")
