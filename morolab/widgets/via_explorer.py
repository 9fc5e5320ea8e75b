"""Lesson 6's panel: one joint through two via points (paper Fig. 7, eq 18-19)."""

from __future__ import annotations

import numpy as np

from ..errors import MorolabError
from ..motor import PAPER
from ..planner import BOUNDARY_MARGIN, continuous_ptp, via_velocities
from .panels import COLORS, Panel, figure, ipw, legend_html, lines, scales, scatter, set_marks, slider, snap

__all__ = ["ViaPointExplorer"]


class ViaPointExplorer(Panel):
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
        w = ipw()
        self.start_angle, self.goal_angle = float(start), float(goal)
        self.via1 = slider("float", "via point 1", "°", value=float(via[0]), min=-90, max=90, step=1, fmt=".0f")
        self.via2 = slider("float", "via point 2", "°", value=float(via[1]), min=-90, max=90, step=1, fmt=".0f")
        self.floor = w.Checkbox(value=not rest_at_zero, indent=False,
                                description="rest at v_min - margin (25 °/s) instead of 0 (Fig. 7)",
                                layout=w.Layout(width="auto"))
        sq, sv = scales(), scales()
        self.q_line = lines(sq, colors=[COLORS[0]], stroke_width=2)
        self.q_dots = scatter(sq, "#888", size=36)
        self.v_line = lines(sv, colors=[COLORS[1]], stroke_width=2)
        self.pass_dots = scatter(sv, "#2ca02c", size=64)
        self.turn_dots = scatter(sv, "#d62728", "square", size=64)
        self.figures = [figure(sq, "time [s]", "position [°]", [self.q_line, self.q_dots], height=300),
                        figure(sv, "time [s]", "velocity [°/s]", [self.v_line, self.pass_dots, self.turn_dots],
                                height=300)]
        self.legend = w.HTML(legend_html([(COLORS[0], "line", "position"), ("#888", "dot", "points"),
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
        set_marks(self.q_line, state.t, state.q[:, 0])
        set_marks(self.q_dots, traj.breaks, traj.waypoints[:, 0])
        set_marks(self.v_line, state.t, state.v[:, 0])
        set_marks(self.pass_dots, t_via[through], v_drawn[through])
        set_marks(self.turn_dots, t_via[~through], v_drawn[~through])
        self._say(f"via points {vias[0]:g}° and {vias[1]:g}°: {', '.join(self.kinds)}; segment times "
                  f"{', '.join(f'{x:.3f}' for x in traj.durations)} s")
