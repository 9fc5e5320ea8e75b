"""Lesson 6's panel: one joint through two via points at times the student sets (paper Fig. 7,
eq 18-19), and the arm moving with it."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, MorolabError
from ..motor import PAPER
from ..planner import BOUNDARY_MARGIN, continuous_ptp, via_velocities
from ..robots import robot as get_robot
from .panels import (COLORS, ArmPlayer, Panel, figure, ipw, legend_html, lines, scales, scatter, set_marks, slider,
                     snap)

__all__ = ["ViaPointExplorer"]


class ViaPointExplorer(Panel):
    """Lesson 6: one joint (joint 1 of the RRR SCARA) from its start through two via points to
    its goal, each point at a time the student sets (paper Fig. 7, eq 18-19). Where the joint
    keeps its direction it passes through at eq 18's mean of the slopes on either side; where it
    turns back, at 0 (or at the rest speed under the floor, with the checkbox). Each segment's
    time must stay within its t1,max (eq 16); the planner refuses it otherwise, and the status
    line says why. Below the figures, the arm moves through the plan with its tool's trace.

    >>> panel = ViaPointExplorer()
    >>> panel.kinds, [round(v, 2) for v in panel.via_velocities]
    (['reversal', 'reversal'], [0.0, 0.0])
    >>> panel.via2.value = 60.0                                    # via point 1 now passes through
    >>> panel.kinds, [round(v, 2) for v in panel.via_velocities]   # (40/1.0 + 20/0.6) / 2, ...
    (['pass-through', 'pass-through'], [36.67, 38.89])
    >>> panel.time2.value = 1.5                                    # slopes of 40 and 40 °/s
    >>> round(panel.via_velocities[0], 2)
    40.0
    >>> panel.time3.value = 3.0                                    # 40° in 1.5 s: below v_min
    >>> panel.error.split(":")[0]
    't1 = 1.5 s for segment 3 is longer than its t1,max = 1.45 s'
    >>> panel.time3.value = 2.5
    >>> panel.via1.value = 0.0                                     # the start angle again: refused
    >>> panel.error.split(":")[0]
    'no joint moves at least 1° in segment 1 (point 1 to point 2)'
    """

    def __init__(self, start: float = 0.0, via=(40.0, 20.0), goal: float = 100.0, *, times=(1.0, 1.6, 2.5),
                 rest_at_zero: bool = True, robot="rrr-scara"):
        w = ipw()
        self.start_angle, self.goal_angle = float(start), float(goal)
        self.robot = get_robot(robot)
        self.via1 = slider("float", "via point 1", "°", value=float(via[0]), min=-90, max=90, step=1, fmt=".0f")
        self.via2 = slider("float", "via point 2", "°", value=float(via[1]), min=-90, max=90, step=1, fmt=".0f")
        self.time1 = slider("float", "via point 1 at", "s", value=float(times[0]), min=0.1, max=4.0, step=0.05,
                            fmt=".2f", tip="the time the joint passes via point 1")
        self.time2 = slider("float", "via point 2 at", "s", value=float(times[1]), min=0.2, max=4.5, step=0.05,
                            fmt=".2f", tip="the time the joint passes via point 2")
        self.time3 = slider("float", "goal at", "s", value=float(times[2]), min=0.3, max=5.0, step=0.05,
                            fmt=".2f", tip="the time the joint arrives at its goal")
        self.floor = w.Checkbox(value=not rest_at_zero, indent=False,
                                description="rest at v_min - margin (25 °/s) instead of 0 (Fig. 7)",
                                layout=w.Layout(width="auto"))
        sq, sv = scales(), scales()
        self.q_line = lines(sq, colors=[COLORS[0]], stroke_width=2)
        self.q_dots = scatter(sq, "#888", size=36)
        self.v_line = lines(sv, colors=[COLORS[1]], stroke_width=2)
        self.pass_dots = scatter(sv, "#2ca02c", size=64)
        self.turn_dots = scatter(sv, "#d62728", "square", size=64)
        self.arm = ArmPlayer(self.robot, {"joint 1": COLORS[0]}, height=300,
                             title="the arm, from above (joint 1 moves)")
        self.figures = [figure(sq, "time [s]", "position [°]", [self.q_line, self.q_dots], height=260),
                        figure(sv, "time [s]", "velocity [°/s]", [self.v_line, self.pass_dots, self.turn_dots],
                               height=260), self.arm.figure]
        self.arm.figure.layout.width = "min(100%, 480px)"
        self.row, self.below = self.figures[:2], [self.arm.box]  # the arm on a row of its own, beside its controls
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
        return [self.via1, self.time1, self.via2, self.time2, self.time3, self.floor]

    def _times(self) -> np.ndarray:
        """The points' times (s), the start at 0; refused unless each comes after the one before."""
        times = np.array([0.0, *(snap(s.value, s) for s in (self.time1, self.time2, self.time3))])
        names = ("the start", "via point 1", "via point 2", "the goal")
        for i in range(1, 4):
            if times[i] <= times[i - 1]:
                raise InvalidInputError(f"{names[i]} at {times[i]:g} s does not come after {names[i - 1]} at "
                                        f"{times[i - 1]:g} s: each point's time must come after the one before.")
        return times

    def update(self):
        """Re-plan from the controls and redraw."""
        vias = [snap(self.via1.value, self.via1), snap(self.via2.value, self.via2)]
        points = np.array([self.start_angle, *vias, self.goal_angle])[:, None]
        margin = BOUNDARY_MARGIN if self.floor.value else PAPER.v_min
        try:
            traj = continuous_ptp(points, t1=np.diff(self._times()), boundary_margin=margin)
        except MorolabError as err:
            last = self.trajectory
            self._refuse(err, "" if last is None else
                         "via points " + ", ".join(f"{q:g}°" for q in last.waypoints[1:-1, 0]))
            return
        self.trajectory = traj
        state = traj.sample(300)
        v_via = via_velocities(traj.waypoints, traj.breaks)[1:-1, 0]  # eq 18-19, the package's one
        through = v_via != 0
        # under the floor a reversal is crossed at the rest speed the plan uses
        v_drawn = np.array([traj.segments[i].v1[0] for i in range(len(v_via))]) + 0.0
        self.via_velocities = v_drawn.tolist()
        self.kinds = ["pass-through" if x else "reversal" for x in through]
        t_via = traj.breaks[1:-1]
        set_marks(self.q_line, state.t, state.q[:, 0])
        set_marks(self.q_dots, traj.breaks, traj.waypoints[:, 0])
        set_marks(self.v_line, state.t, state.v[:, 0])
        set_marks(self.pass_dots, t_via[through], v_drawn[through])
        set_marks(self.turn_dots, t_via[~through], v_drawn[~through])
        others = np.zeros((len(state.t), self.robot.joints - 1))
        self.arm.load({"joint 1": (state.t, np.column_stack([state.q[:, 0], others]))})
        speeds = ", ".join(f"{v:.1f}" for v in v_drawn)
        self._say(f"via points {vias[0]:g}° and {vias[1]:g}°: {', '.join(self.kinds)} at {speeds} °/s; "
                  f"segment times {', '.join(f'{x:.2f}' for x in traj.durations)} s")
