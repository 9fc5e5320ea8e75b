"""Interactive panels for the lessons: sliders that re-plan and redraw a figure in place.

Each panel holds its controls (ipywidgets), one matplotlib figure whose lines it updates, and
the latest plan, so a lesson cell shows it and a test cell can move a slider and check the
result::

    panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    panel                      # shows the sliders and the figure
    panel.t1.value = 0.4       # the figure redraws; panel.schedule is the new plan

Use ``%matplotlib widget`` (ipympl) in the notebook for live figures; under any other backend
the figure is still updated, and shown again below the controls.
"""

from __future__ import annotations

import numpy as np

from .errors import MorolabError
from .motor import PAPER, as_servos
from .planner import BOUNDARY_MARGIN, continuous_ptp, ptp, schedule, t1_max

__all__ = ["TravelTimeExplorer", "ViaPointExplorer", "LineExplorer"]


def _widgets():
    import ipywidgets

    return ipywidgets


def _in_kernel() -> bool:
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with ipywidgets
        return False
    return get_ipython() is not None


class _Panel:
    """Shared plumbing: a figure that lives in the panel, a message line, display."""

    def _setup_figure(self, fig):
        import matplotlib.pyplot as plt

        self.figure = fig
        self._output = None
        w = _widgets()
        canvas = fig.canvas
        if isinstance(canvas, w.DOMWidget):  # ipympl: the canvas is itself a widget
            self._view = canvas
        else:
            self._output = w.Output()
            self._view = self._output
            plt.close(fig)  # shown through the Output only, never twice
        self.message = w.HTML()

    def _redraw(self):
        self.figure.canvas.draw_idle()
        if self._output is not None and _in_kernel():
            from IPython.display import display

            self._output.clear_output(wait=True)
            with self._output:
                display(self.figure)

    @property
    def widget(self):
        """The whole panel as one ipywidgets box."""
        return _widgets().VBox([*self._controls(), self.message, self._view])

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)

    def _say(self, text: str, error: bool = False):
        color = "#b00" if error else "#333"
        self.message.value = f"<span style='color:{color}'>{text}</span>"


class TravelTimeExplorer(_Panel):
    """Lesson 4: how travel time, the boundary margin and the slot count shape a synchronised
    move under the velocity floor (paper eq 16 and Fig. 5).

    Sliders: ``t1`` (s, bounded by t1,max), ``margin`` (°/s below v_min at start and stop),
    ``slots`` (k). The figure shows each joint's planned velocity, the commanded velocity per slot
    (steps), the sampled values (dots; triangles where the floor raised them), and shades the
    speeds below v_min, where the PWM would fall into the dead band.

    >>> panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    >>> round(panel.t1.max, 4), panel.slots.value
    (0.6524, 10)
    >>> panel.t1.value = 0.4
    >>> round(panel.trajectory.duration, 3)
    0.4
    """

    def __init__(self, start, goal, *, profile: str = "cubic", servo=PAPER, slots: int = 10):
        import matplotlib.pyplot as plt

        w = _widgets()
        self.start, self.goal, self.servo = np.asarray(start, float), np.asarray(goal, float), servo
        self.t1_max = t1_max(self.start, self.goal, servo=servo)
        v_min = min(s.v_min for s in as_servos(servo, self.start.size))
        self.t1 = w.FloatSlider(
            value=self.t1_max, min=round(0.2 * self.t1_max, 4), max=self.t1_max, step=self.t1_max / 200,
            description="t1 [s]", readout_format=".3f", continuous_update=False,
        )
        self.margin = w.FloatSlider(value=BOUNDARY_MARGIN, min=0.0, max=v_min, step=0.01, description="margin [°/s]")
        self.slots = w.IntSlider(value=slots, min=1, max=40, description="slots k")
        self.profile = w.ToggleButtons(options=["cubic", "quintic"], value=profile, description="profile")
        with plt.ioff():  # the panel shows its figure; ipympl must not show it a second time
            fig, self.ax = plt.subplots(figsize=(7.5, 4.2))
        self.ax.axhspan(-v_min, v_min, color="tab:red", alpha=0.08, label=f"|v| < v_min = {v_min:g} °/s")
        self.ax.axhline(0, color="0.6", lw=0.6)
        self.curves, self.steps, self.dots, self.raised = [], [], [], []
        for j in range(self.start.size):
            c = f"C{j}"
            (curve,) = self.ax.plot([], [], color=c, lw=1, alpha=0.7)
            (step,) = self.ax.plot([], [], color=c, drawstyle="steps-post", label=f"joint {j + 1}")
            (dot,) = self.ax.plot([], [], "o", color=c, ms=4)
            (up,) = self.ax.plot([], [], "^", color=c, ms=7, mfc="none")
            self.curves.append(curve)
            self.steps.append(step)
            self.dots.append(dot)
            self.raised.append(up)
        self.ax.set_xlabel("time [s]")
        self.ax.set_ylabel("velocity [°/s]")
        self.ax.grid(alpha=0.3)
        self.ax.legend(loc="upper right", fontsize="small")
        fig.tight_layout()
        self._setup_figure(fig)
        self.trajectory = self.schedule = None
        for control in self._controls():
            control.observe(lambda change: self.update(), names="value")
        self.update()

    def _controls(self):
        return [self.profile, self.t1, self.margin, self.slots]

    def update(self):
        """Re-plan from the controls and redraw."""
        try:
            traj = ptp(self.start, self.goal, profile=self.profile.value, servo=self.servo,
                       t1=self.t1.value, boundary_margin=self.margin.value)
            sched = schedule(traj, self.slots.value)
        except MorolabError as err:
            self._say(str(err), error=True)
            return
        self.trajectory, self.schedule = traj, sched
        state = traj.sample(300)
        t_steps = np.append(sched.t, sched.duration)
        for j in range(traj.joints):
            self.curves[j].set_data(state.t, state.v[:, j])
            self.steps[j].set_data(t_steps, np.append(sched.velocity[:, j], 0.0))
            self.dots[j].set_data(sched.sample_t, sched.planned[:, j])
            up = sched.raised[:, j]
            self.raised[j].set_data(sched.sample_t[up], sched.velocity[up, j])
        self.ax.relim()
        self.ax.autoscale_view()
        pwm = np.abs(sched.pwm[sched.pwm != 0])
        self._say(
            f"t1 = {traj.duration:.3f} s (t1,max = {self.t1_max:.3f} s); peak velocity "
            f"{', '.join(f'{v:.0f}' for v in traj.peak_velocity())} °/s; PWM {pwm.min()}..{pwm.max()}; "
            f"{int(sched.raised.sum())} slot(s) raised to v_min"
        )
        self._redraw()


class ViaPointExplorer(_Panel):
    """Lesson 6: one joint through two via points (paper Fig. 7, eq 18-19). Move the via points'
    angles and see where the joint passes through (mean of the slopes) and where it must turn
    (velocity 0, or the rest speed under the floor).

    >>> panel = ViaPointExplorer()
    >>> [round(v, 2) for v in panel.via_velocities]
    [0.0, 0.0]
    >>> panel.via2.value = 60.0
    >>> panel.via_velocities[0] > 0
    True
    """

    def __init__(self, start: float = 0.0, via=(40.0, 20.0), goal: float = 70.0, *, rest_at_zero: bool = True):
        import matplotlib.pyplot as plt

        w = _widgets()
        self.start_angle, self.goal_angle = float(start), float(goal)
        self.via1 = w.FloatSlider(value=via[0], min=-90, max=90, step=1, description="via 1 [°]")
        self.via2 = w.FloatSlider(value=via[1], min=-90, max=90, step=1, description="via 2 [°]")
        self.floor = w.Checkbox(value=not rest_at_zero, description="rest at v_min - margin (else 0, as Fig. 7)")
        with plt.ioff():
            fig, (self.ax_q, self.ax_v) = plt.subplots(1, 2, figsize=(9, 3.6))
        (self.q_line,) = self.ax_q.plot([], [], color="C0")
        (self.q_dots,) = self.ax_q.plot([], [], "o", color="k", ms=5)
        (self.v_line,) = self.ax_v.plot([], [], color="C1")
        (self.pass_dots,) = self.ax_v.plot([], [], "o", color="tab:green", ms=7, label="pass through")
        (self.turn_dots,) = self.ax_v.plot([], [], "s", color="tab:red", ms=7, label="reversal")
        self.ax_q.set_xlabel("time [s]")
        self.ax_q.set_ylabel("position [°]")
        self.ax_v.set_xlabel("time [s]")
        self.ax_v.set_ylabel("velocity [°/s]")
        self.ax_v.legend(loc="best", fontsize="small")
        for ax in (self.ax_q, self.ax_v):
            ax.grid(alpha=0.3)
        fig.tight_layout()
        self._setup_figure(fig)
        self.trajectory = None
        self.via_velocities: list[float] = []
        for control in self._controls():
            control.observe(lambda change: self.update(), names="value")
        self.update()

    def _controls(self):
        return [self.via1, self.via2, self.floor]

    def update(self):
        points = [[self.start_angle], [self.via1.value], [self.via2.value], [self.goal_angle]]
        margin = BOUNDARY_MARGIN if self.floor.value else PAPER.v_min
        try:
            traj = continuous_ptp(points, boundary_margin=margin)
        except MorolabError as err:
            self._say(str(err), error=True)
            return
        self.trajectory = traj
        state = traj.sample(400)
        self.q_line.set_data(state.t, state.q[:, 0])
        self.q_dots.set_data(traj.breaks, traj.waypoints[:, 0])
        self.v_line.set_data(state.t, state.v[:, 0])
        t_via = traj.breaks[1:-1]
        v_via = np.array([traj.segments[i].v1[0] for i in range(len(traj.segments) - 1)]) + 0.0
        d = np.sign(np.diff(traj.waypoints[:, 0]))
        through = d[:-1] == d[1:]
        self.via_velocities = v_via.tolist()
        self.pass_dots.set_data(t_via[through], v_via[through])
        self.turn_dots.set_data(t_via[~through], v_via[~through])
        for ax in (self.ax_q, self.ax_v):
            ax.relim()
            ax.autoscale_view()
        kinds = ", ".join("pass-through" if x else "reversal" for x in through)
        self._say(f"segment times {', '.join(f'{x:.3f}' for x in traj.durations)} s; via points: {kinds}")
        self._redraw()


class LineExplorer(_Panel):
    """Lesson 7: a linear move on the RRR SCARA at a chosen resolution, played on the simulator
    both ways: synchronised segments (paper Fig. 10) and min-velocity stepping (Fig. 13).

    >>> panel = LineExplorer()
    >>> panel.path.n
    24
    >>> sorted(panel.results)
    ['stepping', 'synchronised']
    """

    def __init__(self, start=(161.37, -113.63, 0.0), goal=(161.37, 10.13, 0.0), *, robot="rrr-scara", seed: int = 0):
        import matplotlib.pyplot as plt

        from .robots import robot as get_robot

        w = _widgets()
        self.robot = get_robot(robot)
        self.start, self.goal, self.seed = np.asarray(start, float), np.asarray(goal, float), seed
        self.resolution = w.FloatSlider(value=5.0, min=2.0, max=30.0, step=0.5, description="resolution [mm]",
                                        continuous_update=False)
        with plt.ioff():
            fig, self.axes = plt.subplots(1, 2, figsize=(9, 4.2), sharex=True, sharey=True)
        self.paths = {}
        for ax, mode in zip(self.axes, ("synchronised", "stepping")):
            ax.plot(*np.array([self.start, self.goal])[:, :2].T, ":", color="0.3", label="the line")
            (self.paths[mode],) = ax.plot([], [], color="tab:blue", label="TCP (simulated)")
            ax.set_title(mode)
            ax.set_xlabel("x [mm]")
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
        (self.points,) = self.axes[0].plot([], [], ".", color="k", ms=4, label="line points")
        self.axes[0].set_ylabel("y [mm]")
        self.axes[0].legend(loc="best", fontsize="small")
        fig.tight_layout()
        self._setup_figure(fig)
        self.path = None
        self.results: dict[str, dict] = {}
        self.resolution.observe(lambda change: self.update(), names="value")
        self.update()

    def _controls(self):
        return [self.resolution]

    def update(self):
        import warnings

        from .stepping import linear_stepping
        from .errors import SmallMoveWarning
        from .planner import linear
        from .sim import SimBackend

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SmallMoveWarning)
                traj = linear(self.start, self.goal, robot=self.robot, resolution=self.resolution.value)
            sync = SimBackend(self.robot, seed=self.seed).run(schedule(traj, 10))
            from dataclasses import replace

            sync = replace(sync, line=np.array([self.start, self.goal]))
            step = linear_stepping(SimBackend(self.robot, seed=self.seed), self.start, self.goal,
                                   resolution=self.resolution.value)
        except MorolabError as err:
            self._say(str(err), error=True)
            return
        self.path = traj.path
        self.points.set_data(traj.poses[:, 0], traj.poses[:, 1])
        self.results = {}
        for mode, rec in (("synchronised", sync), ("stepping", step)):
            self.paths[mode].set_data(rec.tcp[:, 0], rec.tcp[:, 1])
            self.results[mode] = rec.metrics()
        for ax in self.axes:
            ax.relim()
            ax.autoscale_view()
        s, p = self.results["synchronised"], self.results["stepping"]
        self._say(
            f"n = {traj.path.n} points; synchronised: off the line by up to {s['max_line_deviation_mm']:.1f} mm; "
            f"stepping: {p['max_line_deviation_mm']:.1f} mm with {p['stops']} stop-and-go events"
        )
        self._redraw()
