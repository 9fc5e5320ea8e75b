"""Lesson 4's panel: how travel time, start and stop speed and the slot count shape a
synchronised move under the velocity floor (paper eq 16 and Fig. 5)."""

from __future__ import annotations

import numpy as np

from ..errors import MorolabError
from ..motor import PAPER, as_servos
from ..planner import BOUNDARY_MARGIN, ptp, schedule, t1_max
from ..profiles import PROFILES
from .panels import (BAND, COLORS, Panel, figure, ipw, legend_html, lines, per_joint_points, round_span, scales,
                     scatter, set_marks, slider, snap)

__all__ = ["TravelTimeExplorer"]

#: Plans a panel keeps, by the controls' values: a student comparing profiles goes back and forth.
PLANS_KEPT = 64


class TravelTimeExplorer(Panel):
    """Lesson 4: how travel time, start and stop speed and the slot count shape a synchronised
    move under the velocity floor (paper eq 16 and Fig. 5).

    Controls: ``t1`` (s, at most t1,max), ``rest_speed`` (°/s at start and stop, v_min minus the
    planner's ``boundary_margin``; 25 °/s is Fig. 5's), ``slots`` (k) and ``profile``. The figure
    shows each joint's planned velocity, the commanded velocity per slot (steps), the sampled
    values (dots; open triangles where the floor raised them, both in the joint's colour), and
    shades the speeds below v_min, where the PWM would fall into the dead band. The travel time
    planned is the one the slider shows (0.650 s is 0.650 s; only the slider's very end is t1,max).

    >>> panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    >>> round(panel.t1.max, 4), panel.slots.value, panel.rest_speed.value
    (0.6524, 10, 25.0)
    >>> panel.t1.value = 0.650                                         # the last step before t1,max
    >>> f"{panel.t1.value:.3f}", panel.message_text.split(";")[0]      # the readout and the status agree
    ('0.650', 't1 = 0.650 s (t1,max = 0.652 s)')
    >>> panel.t1.value = 0.4
    >>> round(panel.trajectory.duration, 3)
    0.4
    >>> panel
    TravelTimeExplorer(t1 = 0.400 s (t1,max = 0.652 s); peak velocity 186, 55, 100 °/s; PWM 8..50; 0 slot(s) raised to v_min)
    """

    def __init__(self, start, goal, *, profile: str = "cubic", servo=PAPER, slots: int = 10):
        w = ipw()
        self.start, self.goal, self.servo = np.asarray(start, float), np.asarray(goal, float), servo
        self.t1_max = t1_max(self.start, self.goal, servo=servo)
        self.v_min = min(s.v_min for s in as_servos(servo, self.start.size))
        lo = max(0.005, np.floor(0.2 * self.t1_max / 0.005) * 0.005)
        self.t1 = slider("float", "travel time t1", "s", value=self.t1_max, min=lo, max=self.t1_max, step=0.005,
                          fmt=".3f", tip="at most t1,max (eq 16)")
        self.rest_speed = slider("float", "start/stop speed", "°/s", value=round(self.v_min - BOUNDARY_MARGIN, 6),
                                  min=0.0, max=self.v_min, step=0.5, fmt=".2f",
                                  tip="v_min - boundary_margin: 0 is rest to rest, 25 is Fig. 5")
        self.slots = slider("int", "slots k", "", value=slots, min=1, max=40, step=1, tip="PWM commands per joint")
        self.profile = w.ToggleButtons(options=list(PROFILES), value=profile, description="profile",
                                       style={"description_width": "11em", "button_width": "7em"})
        n = self.start.size
        colors = self._colors = COLORS[:n]
        sc = scales()
        # one time axis, 0..t1,max, for every t1: a shorter move is seen to be shorter, and the
        # band below v_min is drawn once
        sc["x"].min, sc["x"].max = 0.0, float(self.t1_max)
        self.band = lines(sc, 2, colors=[BAND], fill="between", fill_colors=[BAND], fill_opacities=[0.12],
                           stroke_width=0, opacities=[0.0])
        self.band.x, self.band.y = [0.0, float(self.t1_max)], [[-self.v_min] * 2, [self.v_min] * 2]
        self.curves = lines(sc, n, colors=colors, stroke_width=1.2, opacities=[0.55] * n)
        self.steps = lines(sc, n, colors=colors, stroke_width=2)
        # every joint's sampled values in one mark, each point in its joint's colour (one message
        # per re-plan, not one per joint); the same for the raised commands
        self.dots = scatter(sc, None, size=20)
        self.raised = scatter(sc, None, "triangle-up", size=48, fill=False)
        marks = [self.band, self.curves, self.steps, self.dots, self.raised]
        self.figure = figure(sc, "time [s]", "velocity [°/s]", marks, height=270)
        self.figures = [self.figure]
        self.legend = w.HTML(legend_html(
            [(c, "line", f"joint {j + 1}") for j, c in enumerate(colors)]
            + [("#888", "line", "thin: planned, thick: commanded"), ("#888", "dot", "sampled"),
               ("#888", "triangle", "raised to v_min"), (BAND, "band", f"|v| < v_min = {self.v_min:g} °/s")]))
        self._init_status()
        self.trajectory = self.schedule = None
        self._plans: dict[tuple, tuple] = {}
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
        key = (self.profile.value, snap(self.t1.value, self.t1), self.boundary_margin, int(self.slots.value))
        try:
            traj, sched, marks, status = self._drawing(key)
        except MorolabError as err:
            last = self.trajectory
            self._refuse(err, "" if last is None else f"t1 = {last.duration:.3f} s")
            return
        self.trajectory, self.schedule = traj, sched
        # the velocity axis first, in round steps: it then stays put for most moves of a control
        # (every profile of the default move shares it), and the marks below redraw only themselves
        round_span(self.figure.axes[1].scale, marks.pop("span"))
        for name, (x, y, traits) in marks.items():
            set_marks(getattr(self, name), x, y, **traits)
        self._say(status)

    def _drawing(self, key):
        """The plan of the controls' values ``key`` (profile, t1, boundary margin, slots), its
        schedule, what each mark draws and the status line; kept for the last PLANS_KEPT keys, so
        that going back to a setting (cubic, quintic, cubic again) sends the numbers at once."""
        if key in self._plans:
            traj, sched, marks, status = self._plans[key]
            return traj, sched, dict(marks), status
        profile, t1, margin, slots = key
        traj = ptp(self.start, self.goal, profile=profile, servo=self.servo, t1=t1, boundary_margin=margin)
        sched = schedule(traj, slots)
        state = traj.sample(200)
        t_steps = np.repeat(np.append(sched.t, sched.duration), 2)[1:-1]
        v_steps = np.repeat(sched.velocity, 2, axis=0)
        marks = {"span": [state.v.min(), state.v.max(), v_steps.min(), v_steps.max(), -self.v_min, self.v_min],
                 "curves": (state.t, state.v.T, {}), "steps": (t_steps, v_steps.T, {})}
        for name, values, keep in (("dots", sched.planned, None), ("raised", sched.velocity, sched.raised)):
            points = per_joint_points(sched.sample_t, values, self._colors, keep)
            marks[name] = (points.pop("x"), points.pop("y"), points)
        pwm = np.abs(sched.pwm[sched.pwm != 0])
        status = (f"t1 = {traj.duration:.3f} s (t1,max = {self.t1_max:.3f} s); peak velocity "
                  f"{', '.join(f'{v:.0f}' for v in traj.peak_velocity())} °/s; PWM {pwm.min()}..{pwm.max()}; "
                  f"{int(sched.raised.sum())} slot(s) raised to v_min")
        if len(self._plans) >= PLANS_KEPT:
            self._plans.pop(next(iter(self._plans)))  # the oldest
        self._plans[key] = (traj, sched, marks, status)
        return traj, sched, dict(marks), status
