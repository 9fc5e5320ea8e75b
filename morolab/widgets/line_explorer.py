"""Lesson 7's panel: a linear move at a chosen resolution, synchronised segments against
min-velocity stepping on the simulator (paper Fig. 10 and Fig. 13)."""

from __future__ import annotations

import time

import numpy as np

from ..errors import MorolabError, SmallMoveWarning
from ..planner import linear, schedule
from ..robots import robot as get_robot
from ..sim import SimBackend
from ..stepping import linear_stepping
from .panels import (COLORS, ArmPlayer, Panel, figure, ipw, legend_html, lines, scales, scatter, set_marks, slider,
                     snap, when_idle)

__all__ = ["LineExplorer"]


class LineExplorer(Panel):
    """Lesson 7: a linear move on the RRR SCARA at a chosen resolution, played on the simulator
    both ways: synchronised segments (paper Fig. 10) and min-velocity stepping (Fig. 13). One
    figure draws how far the TCP is from the line against how far along the line it is; beside it
    both arms move along the line (play), each with its tool's trace.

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
        w = ipw()
        self.robot = get_robot(robot)
        self.start, self.goal, self.seed = np.asarray(start, float), np.asarray(goal, float), seed
        self.resolution = slider("float", "resolution", "mm", value=5.0, min=2.0, max=30.0, step=0.5, fmt=".1f",
                                  tip="distance between the line's points (eq 22)")
        sc = scales()
        self.lines = {m: lines(sc, colors=[c], stroke_width=2)
                      for m, c in (("synchronised", COLORS[0]), ("stepping", COLORS[1]))}
        self.points = scatter(sc, "#888", size=20)
        self.figure = figure(sc, "along the line [mm]", "off the line [mm]", [*self.lines.values(), self.points],
                             height=300)
        self.arm = ArmPlayer(self.robot, {"synchronised": COLORS[0], "stepping": COLORS[1]}, height=300)
        self.figures = [self.figure, self.arm.figure]
        self.below = [self.arm.controls]
        self.legend = w.HTML(legend_html([(COLORS[0], "line", "synchronised segments (Fig. 10)"),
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
            out[mode] = (s[keep] * np.linalg.norm(d), off[keep], rec.metrics(), (rec.t[keep], rec.q[keep]))
        along_points = (traj.poses[:, pos] - a) @ d / np.linalg.norm(d)
        result = (traj, along_points, out)
        self._cache[resolution] = result
        return result

    def _precompute_when_idle(self):
        """Work out the resolutions not yet kept, nearest the slider's first, one at a time
        whenever the kernel is idle (:func:`~morolab.widgets.panels.when_idle`)."""
        values = [snap(float(x), self.resolution)
                  for x in np.arange(self.resolution.min, self.resolution.max + 1e-9, self.resolution.step)]
        refused: set[float] = set()

        def job() -> bool:
            here = snap(self.resolution.value, self.resolution)
            todo = [v for v in values if v not in self._cache and v not in refused]
            if not todo:
                return False
            nearest = min(todo, key=lambda v: abs(v - here))
            try:
                self._work(nearest)
            except MorolabError:
                refused.add(nearest)  # the slider will say why when it gets there
            return True

        when_idle(job, last_move=lambda: self._moved)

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
        self.results = {mode: m for mode, (_, _, m, _) in out.items()}
        for mode, (along, off, _, _) in out.items():
            set_marks(self.lines[mode], along, off)
        set_marks(self.points, along_points, np.zeros(len(along_points)))
        pos = self._pos()
        self.arm.load({mode: motion for mode, (_, _, _, motion) in out.items()},
                      target=np.array([self.start[pos], self.goal[pos]]))
        s, p = self.results["synchronised"], self.results["stepping"]
        self._say(
            f"resolution {res:g} mm: n = {traj.path.n} points; synchronised: off the line by up to "
            f"{s['max_line_deviation_mm']:.1f} mm; stepping: {p['max_line_deviation_mm']:.1f} mm with "
            f"{p['stops']} stop-and-go events"
        )
