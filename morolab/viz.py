"""Plots of morolab's results. Computing never plots: these are called by the ``.plot()``
methods and return a :class:`Plot`, a handle holding the matplotlib figure, its axes and the
lines drawn on each, so a lesson can keep it and change it. In a notebook a Plot shows as its
figure.

Every figure fits a notebook column of 800-1000 px at 100 dpi: at most 8 inches wide; wider
comparisons are grids of two columns.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Plot", "Animation", "plot_trajectory", "plot_schedule", "plot_servo", "plot_line", "plot_robot",
           "plot_tcp_path", "plot_recording", "plot_trace", "plot_belief", "plot_board_program", "animate",
           "robot_view", "plot_move_batch", "plot_batch_metrics", "plot_class_scores", "plot_profile_comparison",
           "plot_profile_shapes"]

#: The widest figure (inches) a lesson draws: 800 px at matplotlib's 100 dpi.
MAX_WIDTH = 8.0

_PANELS = {
    "q": ("q", "position [°]"),
    "v": ("v", "velocity [°/s]"),
    "a": ("a", "acceleration [°/s²]"),
    "j": ("jerk", "jerk [°/s³]"),
}


class Plot:
    """What the plotting functions return: ``figure`` (a matplotlib Figure), ``axes`` (its
    axes, in the figure's order) and ``lines`` (per axes, the lines drawn on it). Other
    attributes are the figure's (``plot.savefig(...)``); in a notebook it shows as the figure.

    >>> import morolab as ml
    >>> plot = ml.ptp([0, 0, 0], [53, 18, 30]).plot("qv")
    >>> plot
    Plot('cubic trajectory, 0.652 s', 2 axes, 6 lines)
    >>> [len(lines) for lines in plot.lines], plot.axes[1].get_ylabel()
    ([3, 3], 'velocity [°/s]')
    """

    def __init__(self, figure):
        self.figure = figure

    @property
    def axes(self) -> np.ndarray:
        return np.array(self.figure.axes, dtype=object)

    @property
    def lines(self) -> list[list]:
        return [list(ax.get_lines()) for ax in self.figure.axes]

    @property
    def title(self) -> str:
        titles = [ax.get_title() for ax in self.figure.axes if ax.get_title()]
        sup = self.figure.get_suptitle() if hasattr(self.figure, "get_suptitle") else ""
        return sup or (titles[0] if titles else "")

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.figure, name)

    def __repr__(self) -> str:
        n_lines = sum(len(lines) for lines in self.lines)
        return f"Plot({self.title!r}, {len(self.figure.axes)} axes, {n_lines} lines)"

    def _ipython_display_(self):
        import matplotlib.pyplot as plt
        from IPython.display import display

        fig = self.figure
        if plt.isinteractive() and fig in [m.canvas.figure for m in _gcf_managers()]:
            return  # pyplot's notebook backend shows it at the end of the cell, once
        display(fig.canvas if _is_widget(fig.canvas) else fig)


def _gcf_managers():
    from matplotlib._pylab_helpers import Gcf

    return Gcf.get_all_fig_managers()


def _is_widget(canvas) -> bool:
    """Whether the canvas is a Jupyter widget (ipympl's), which shows as itself: told by its
    classes' names, so that viz never imports the widget toolkit."""
    return any(cls.__name__ == "DOMWidget" for cls in type(canvas).__mro__)


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _axes(ax, rows: int = 1, **kwargs):
    if ax is not None:
        return ax.figure, ax
    fig, axes = _pyplot().subplots(rows, 1, squeeze=False, **kwargs)
    return fig, axes[0, 0] if rows == 1 else axes[:, 0]


def _finish(*axes, legend: bool = True, loc: str = "best"):
    """The grid and the legend every 2-D axes of morolab's figures gets."""
    for ax in axes:
        ax.grid(alpha=0.3)
        if legend and ax.get_legend_handles_labels()[0]:
            ax.legend(loc=loc, fontsize="small")


def robot_view(robot) -> str:
    """How ``robot`` is drawn, as the robot says: "top" (x-y), "side" (its vertical plane) or
    "3d"; the robot itself projects points onto that plane (:meth:`~morolab.Robot.project`) and
    names its axes (:meth:`~morolab.Robot.axis_labels`), so no plot here names a robot.

    >>> import morolab as ml
    >>> [robot_view(ml.robot(name)) for name in ml.ROBOTS]
    ['top', 'top', 'side', 'side', '3d']
    """
    return robot.view


def plot_trajectory(trajectory, quantities: str = "qvaj", *, points: int = 400) -> Plot:
    """Position, velocity, acceleration and jerk of each joint against time."""
    from ._checks import as_choice

    for letter in quantities:
        as_choice(letter, "each letter of quantities", tuple(_PANELS))
    plt = _pyplot()
    fig, axes = plt.subplots(len(quantities), 1, sharex=True, squeeze=False,
                             figsize=(7, 1.7 * len(quantities) + 0.7))
    axes = axes[:, 0]
    state = trajectory.sample(points)
    for ax, letter in zip(axes, quantities):
        field, label = _PANELS[letter]
        values = getattr(state, field)
        for j in range(values.shape[1]):
            ax.plot(state.t, values[:, j], label=f"joint {j + 1}")
        for b in trajectory.breaks[1:-1]:
            ax.axvline(b, color="0.6", lw=0.8, ls=":")
        ax.set_ylabel(label)
        _finish(ax, legend=ax is axes[0])
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{trajectory.profile} trajectory, {trajectory.duration:.3g} s")
    fig.tight_layout()
    return Plot(fig)


def plot_schedule(schedule, trajectory=None, *, joints=None) -> Plot:
    """Commanded velocity (steps) and PWM per joint, with the region below v_min shaded."""
    plt = _pyplot()
    fig, (ax_v, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.2))
    chosen = range(schedule.joints) if joints is None else [j - 1 for j in joints]
    t_steps = np.append(schedule.t, schedule.duration)
    v_min = max(s.v_min for s in schedule.servos)
    pwm_min = max(s.pwm_min for s in schedule.servos)
    ax_v.axhspan(-v_min, v_min, color="tab:red", alpha=0.08, label="below v_min")
    ax_p.axhspan(-pwm_min + 0.5, pwm_min - 0.5, color="tab:red", alpha=0.08, label="dead band")
    if trajectory is not None:
        state = trajectory.sample(400)
    for j in chosen:
        color = f"C{j % 10}"
        if trajectory is not None:
            ax_v.plot(state.t, state.v[:, j], color=color, lw=1, alpha=0.6)
        ax_v.step(t_steps, np.append(schedule.velocity[:, j], 0.0), where="post", color=color, label=f"joint {j + 1}")
        ax_v.plot(schedule.sample_t, schedule.planned[:, j], "o", color=color, ms=4)
        up = schedule.raised[:, j]
        if up.any():
            ax_v.plot(schedule.sample_t[up], schedule.velocity[up, j], "^", color=color, ms=6, mfc="none")
        ax_p.step(t_steps, np.append(schedule.pwm[:, j], 0), where="post", color=color, label=f"joint {j + 1}")
    ax_v.set_ylabel("velocity [°/s]")
    ax_p.set_ylabel("PWM")
    ax_p.set_xlabel("time [s]")
    ax_v.set_title(f"{len(schedule.t)} slots, sampled at slot {schedule.sampling}s; ^ = raised to v_min")
    _finish(ax_v, ax_p)
    fig.tight_layout()
    return Plot(fig)


def plot_servo(servo, ax=None, *, pwm_range: int = 60) -> Plot:
    """Velocity against PWM: the calibration lines, the dead band and v_min."""
    fig, ax = _axes(ax, figsize=(6, 4))
    pwm = np.arange(-pwm_range, pwm_range + 1)
    ax.plot(pwm[pwm > 0], servo.forward.velocity(pwm[pwm > 0]), ":", color="0.5", label="fitted lines")
    ax.plot(pwm[pwm < 0], servo.reverse.velocity(pwm[pwm < 0]), ":", color="0.5")
    ax.plot(pwm, servo.to_velocity(pwm), ".", ms=3, label=f"model '{servo.name}'")
    ax.axvspan(-servo.pwm_min + 0.5, servo.pwm_min - 0.5, color="tab:red", alpha=0.1, label="dead band")
    ax.axhline(servo.v_min, color="tab:green", lw=0.8, label=f"v_min = {servo.v_min:.4g} °/s")
    ax.axhline(-servo.v_min, color="tab:green", lw=0.8)
    ax.set_xlabel("PWM")
    ax.set_ylabel("velocity [°/s]")
    _finish(ax)
    return Plot(fig)


def plot_line(path, ax=None) -> Plot:
    """A line and its intermediate points in 3-D (2-D paths get z = 0)."""
    plt = _pyplot()
    if ax is None:
        fig = plt.figure(figsize=(5, 4.5))
        ax = fig.add_subplot(projection="3d")
    fig = ax.figure
    pts = path.points if path.points.shape[1] == 3 else np.column_stack([path.points, np.zeros(len(path.points))])
    ax.plot(pts[[0, -1], 0], pts[[0, -1], 1], pts[[0, -1], 2], ":", color="0.4")
    ax.scatter(pts[1:-1, 0], pts[1:-1, 1], pts[1:-1, 2], color="tab:blue", label="intermediate points")
    ax.scatter(*pts[0], color="tab:green", s=40, label="start")
    ax.scatter(*pts[-1], color="tab:red", s=40, label="goal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title(f"n = {path.n}, {path.spacing:.3g} mm apart")
    ax.legend(loc="best", fontsize="small")
    return Plot(fig)


def _robot_axes(robot, ax, size=(5.5, 5)):
    plt = _pyplot()
    if ax is not None:
        return ax.figure, ax
    if robot_view(robot) == "3d":
        fig = plt.figure(figsize=size)
        return fig, fig.add_subplot(projection="3d")
    fig, ax = plt.subplots(figsize=size)
    return fig, ax


def _view_coords(robot, pts: np.ndarray, q=None):
    """Project 3-D points (mm) onto the robot's drawing plane (the robot says how)."""
    return robot.project(pts, q)


def _label_view(robot, ax, *, aspect: str = "datalim"):
    """Axis labels, equal scales and grid for a robot's drawing plane (or its 3-D box)."""
    view = robot_view(robot)
    labels = robot.axis_labels()
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    if view == "3d":
        ax.set_zlabel(labels[2])
        ax.invert_zaxis()  # the library's z grows downward from the top of the delta
    else:
        ax.set_aspect("equal", adjustable=aspect)
        ax.grid(alpha=0.3)


def _draw_links(robot, ax, q):
    artists = []
    for k, line in enumerate(robot.links(q)):
        (artist,) = ax.plot(*_view_coords(robot, line, q), "-o", color="tab:blue" if k == 0 else "tab:gray",
                            lw=2.5 if k == 0 else 1.5, ms=4)
        artists.append(artist)
    return artists


def plot_robot(robot, q, ax=None) -> Plot:
    """The robot's links at joint angles ``q``: top view for the SCARAs, side view for the
    palletiser (its arm's plane) and the 2D delta, 3-D for the 3D delta."""
    q = robot.as_joints(q).reshape(robot.joints)
    fig, ax = _robot_axes(robot, ax)
    _draw_links(robot, ax, q)
    if robot_view(robot) == "3d":
        ax.scatter(*robot.fk(q), color="tab:red", s=30, label="TCP")
    _label_view(robot, ax)
    angles = ", ".join(f"{v:.4g}" for v in q)
    ax.set_title(f"{robot.title} at ({angles})°")
    return Plot(fig)


def _path(ax, robot, pts, *args, **kwargs):
    """Plot 3-D points in the robot's view (projected on its plane, or in 3-D)."""
    return ax.plot(*_view_coords(robot, np.atleast_2d(pts)), *args, **kwargs)


def plot_tcp_path(trajectory, *, points: int = 400, ax=None) -> Plot:
    """The planned TCP path of a move planned for a robot, with its waypoints."""
    robot = trajectory.robot
    if robot is None:
        from .errors import InvalidInputError

        raise InvalidInputError("plot_path needs a trajectory planned for a robot (robot=...).")
    t = np.linspace(0.0, trajectory.duration, points)
    fig, ax = _robot_axes(robot, ax)
    plot_robot(robot, trajectory.waypoints[0], ax=ax)
    _path(ax, robot, trajectory.tcp(t), color="tab:orange", label="planned TCP path")
    _path(ax, robot, robot.fk(trajectory.waypoints), "k.", label="waypoints")
    if trajectory.path is not None:
        ends = robot.fk(trajectory.waypoints[[0, -1]]) if trajectory.poses is None else np.asarray(trajectory.poses)[[0, -1]]
        _path(ax, robot, ends, ":", color="0.3", label="the line")
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{robot.title}: {trajectory.profile}, {trajectory.duration:.3g} s")
    return Plot(fig)


def plot_recording(recording, *, target=None) -> Plot:
    """What a backend recorded: joint angles (true and read out) and PWM against time, and the TCP
    path against the target path (a linear move's line, or ``target``: a planned Trajectory).
    With a path the figure is a 2x2 grid: angles and PWM on the left, the path on the right."""
    plt = _pyplot()
    has_path = recording.robot is not None and recording.tcp is not None
    fig = plt.figure(figsize=(MAX_WIDTH if has_path else 7, 5.5))
    grid = fig.add_gridspec(2, 2 if has_path else 1, width_ratios=[1.15, 1] if has_path else None)
    ax_q = fig.add_subplot(grid[0, 0])
    ax_p = fig.add_subplot(grid[1, 0], sharex=ax_q)
    for j in range(recording.joints):
        color = f"C{j % 10}"
        ax_q.plot(recording.t, recording.q[:, j], color=color, label=f"joint {j + 1}")
        ax_q.step(recording.t, recording.readout[:, j], where="post", color=color, lw=0.6, alpha=0.6)
        ax_p.step(recording.t, recording.pwm[:, j], where="post", color=color, label=f"joint {j + 1}")
        if recording.goal is not None:
            ax_q.axhline(recording.goal[j], color=color, ls=":", lw=0.8)
    ax_q.set_ylabel("angle [°] (thin: readout)")
    ax_p.set_ylabel("PWM")
    ax_p.set_xlabel("time [s]")
    _finish(ax_q)
    _finish(ax_p, legend=False)
    ax_q.set_title(f"{recording.mode}, {recording.duration:.3g} s", fontsize="medium")
    if has_path:
        robot = recording.robot
        view = robot_view(robot)
        ax = fig.add_subplot(grid[:, 1], projection="3d" if view == "3d" else None)
        flat = {"top": "top", "3d": "3d"}.get(view, "xz")  # a side view's path (of many headings): x-z

        def coords(p):
            p = np.atleast_2d(p)
            return {"top": (p[:, 0], p[:, 1]), "xz": (p[:, 0], p[:, 2])}.get(flat, (p[:, 0], p[:, 1], p[:, 2]))

        ax.plot(*coords(recording.tcp), color="tab:blue", label="TCP (simulated)")
        if recording.line is not None:
            ax.plot(*coords(recording.line), ":", color="0.3", label="target line")
        if target is not None:
            ax.plot(*coords(target.tcp(np.linspace(0, target.duration, 300))), "--", color="tab:orange", label="planned")
        if recording.goal is not None:
            ax.plot(*coords(robot.fk(recording.goal)), "x", color="tab:red", ms=9, label="goal")
        if view != "3d":
            labels = ("x [mm]", "y [mm]") if flat == "top" else ("x [mm]", "z [mm]")  # the TCP's own columns
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
            ax.set_aspect("equal", adjustable="datalim")
            _finish(ax)
        else:
            ax.legend(loc="best", fontsize="small")
        ax.set_title("TCP path")
    fig.tight_layout()
    return Plot(fig)


def plot_trace(trace, joint: int | None = None) -> Plot:
    """A closed loop's view of its run (a Trace): per joint the reference, the estimate and the
    readout above, the PWM in force below; ``joint`` (0-based) draws one joint only."""
    joints = range(trace.q_ref.shape[1]) if joint is None else [joint]
    fig, axes = _pyplot().subplots(2, len(joints), figsize=(min(MAX_WIDTH, 3.5 * len(joints)), 5), squeeze=False,
                                   sharex=True)
    for col, j in enumerate(joints):
        ax = axes[0, col]
        ax.plot(trace.t, trace.q_ref[:, j], label="reference")
        ax.plot(trace.t, trace.q_hat[:, j], label="estimate")
        ax.step(trace.t, trace.readout[:, j], where="post", lw=0.8, label="readout")
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel("q [°]")
        axes[1, col].step(trace.t, trace.pwm[:, j], where="post")
        axes[1, col].set_ylabel("PWM")
        axes[1, col].set_xlabel("t [s]")
    _finish(*axes[0, :1])
    _finish(*axes[0, 1:], *axes[1], legend=False)
    fig.tight_layout()
    return Plot(fig)


def plot_belief(belief, *, axes=None) -> Plot:
    """Histograms of each joint's believed motor parameters: every particle's value
    (``belief.samples(name)`` for each of ``belief.PARAMETERS``) weighted by ``belief.weights``."""
    names = list(belief.PARAMETERS)
    weights = belief.weights
    if axes is None:
        cols = min(3, len(names))  # at most 8 inches wide: a notebook column
        rows = -(-len(names) // cols)
        fig, grid = _pyplot().subplots(rows, cols, figsize=(2.5 * cols, 2.2 * rows), squeeze=False)
        for ax in np.ravel(grid)[len(names):]:
            ax.remove()
        axes = np.ravel(grid)[: len(names)]
    else:
        fig = np.ravel(axes)[0].figure
    for ax, name in zip(np.ravel(axes), names):
        values = belief.samples(name)
        for j in range(values.shape[0]):
            ax.hist(values[j], bins=20, weights=weights[j], alpha=0.5, label=f"joint {j + 1}")
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=7)
    np.ravel(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    return Plot(fig)


def plot_board_program(program, *, axes=None) -> Plot:
    """What the relay tracks on board (a BoardProgram): each joint's planned angle and velocity
    as ``program.at(ms)`` evaluates them, with the segments' ends marked."""
    t = np.linspace(0.0, sum(program.durations_ms), 400)
    q, v = (np.array(x) for x in zip(*(program.at(ms) for ms in t)))
    if axes is None:
        fig, axes = _pyplot().subplots(2, 1, figsize=(7, 4.5), sharex=True)
    else:
        fig = axes[0].figure
    for j in range(program.joints):
        axes[0].plot(t / 1000, q[:, j], label=f"joint {j + 1}")
        axes[1].plot(t / 1000, v[:, j])
    for edge in np.cumsum(program.durations_ms)[:-1] / 1000:
        for ax in axes:
            ax.axvline(edge, color="0.85", lw=0.6, zorder=0)
    axes[0].set_ylabel("q [°]")
    axes[1].set_ylabel("v [°/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return Plot(fig)


#: Text glyphs for the animation player's buttons, in place of an icon font from the web.
_PLAYER_ICONS = {
    "fa fa-minus": "&#x2212;", "fa fa-fast-backward": "&#x23EE;", "fa fa-step-backward": "&#x23F4;&#x23F4;",
    "fa fa-play fa-flip-horizontal": "&#x25C0;", "fa fa-pause": "&#x23F8;", "fa fa-play": "&#x25B6;",
    "fa fa-step-forward": "&#x23F5;&#x23F5;", "fa fa-fast-forward": "&#x23ED;", "fa fa-plus": "+",
}


class Animation:
    """A robot's motion as a self-contained HTML player (frames and controls in the notebook,
    nothing loaded from the web). ``animation`` is the matplotlib FuncAnimation, ``figure`` its
    figure (closed once the frames are drawn), ``html`` the player.

    >>> import morolab as ml
    >>> anim = animate(ml.robot("rrr-scara"), ml.ptp([0, 0, 0], [30, 20, 10]), fps=5)
    >>> "<img" in anim.html, "https://" in anim.html, "fa-play" in anim.html
    (True, False, False)
    """

    def __init__(self, animation, figure):
        import re

        self.animation = animation
        self.figure = figure
        page = animation.to_jshtml()
        _pyplot().close(self.figure)
        page = re.sub(r'<link rel="stylesheet"\s+href="[^"]*font-awesome[^"]*">', "", page)
        for cls, glyph in _PLAYER_ICONS.items():
            page = page.replace(f'<i class="{cls}"></i>', glyph)
        self.html = page

    def _repr_html_(self) -> str:
        return self.html

    def __repr__(self) -> str:
        return f"Animation({self.figure.axes[0].get_title() or 'robot'}, {len(self.html) // 1024} KiB of HTML)"


def animate(robot, motion, *, fps: int = 20, trail: bool = True) -> Animation:
    """An animation of ``robot`` following ``motion``: a Trajectory planned for it, or a
    Recording of a run. Returns an :class:`Animation`, which a notebook shows as a player."""
    from matplotlib.animation import FuncAnimation

    from .errors import InvalidInputError

    if hasattr(motion, "segments") and hasattr(motion, "at"):  # a Trajectory
        t = np.linspace(0.0, motion.duration, max(2, int(motion.duration * fps) + 1))
        q = motion.at(t).q
    elif hasattr(motion, "readout") and hasattr(motion, "q"):  # a Recording
        step = max(1, int(round(1.0 / (fps * float(np.median(np.diff(motion.t)))))))
        t, q = motion.t[::step], motion.q[::step]
    else:
        raise InvalidInputError(f"animate needs a Trajectory or a Recording, got {type(motion).__name__}.")
    if q.shape[1] != robot.joints:
        raise InvalidInputError(f"the motion has {q.shape[1]} joints, the {robot.name} has {robot.joints}.")
    plt = _pyplot()
    view = robot_view(robot)
    with plt.ioff():  # shown as HTML, not as a live figure too
        fig, ax = _robot_axes(robot, None, size=(5, 4.5))
    tcp = robot.fk(q, check=False)
    links = [robot.links(row) for row in q]
    all_pts = np.vstack([np.vstack(frame) for frame in links])
    drawn = _draw_links(robot, ax, q[0])
    (path,) = ax.plot([], [], color="tab:orange", lw=1) if view != "3d" else ax.plot([], [], [], color="tab:orange", lw=1)
    if view != "3d":
        x, y = _view_coords(robot, all_pts, q[0])
        pad = 10.0
        ax.set_xlim(np.nanmin(x) - pad, np.nanmax(x) + pad)
        ax.set_ylim(np.nanmin(y) - pad, np.nanmax(y) + pad)
    _label_view(robot, ax, aspect="box")
    title = ax.set_title("")

    def frame(i):
        for artist, line in zip(drawn, links[i]):
            coords = _view_coords(robot, line, q[i])
            if view == "3d":
                artist.set_data(coords[0], coords[1])
                artist.set_3d_properties(coords[2])
            else:
                artist.set_data(*coords)
        if trail:
            if view == "3d":
                path.set_data(tcp[: i + 1, 0], tcp[: i + 1, 1])
                path.set_3d_properties(tcp[: i + 1, 2])
            else:
                path.set_data(*_view_coords(robot, tcp[: i + 1]))
        title.set_text(f"{robot.title}, t = {t[i]:.2f} s")
        return [*drawn, path, title]

    return Animation(FuncAnimation(fig, frame, frames=len(t), interval=1000 / fps, blit=False), fig)


def plot_move_batch(batch, *, bins: int = 40) -> Plot:
    """Histograms of a batch's travel times and of each joint's peak velocity."""
    plt = _pyplot()
    fig, (ax_t, ax_v) = plt.subplots(1, 2, figsize=(8, 3.2))
    ok = batch.ok
    ax_t.hist(batch.t1[ok], bins=bins, color="tab:blue")
    ax_t.set_xlabel("travel time t1 [s]")
    ax_t.set_ylabel("moves")
    peaks = batch.peak_velocity()[ok]
    for j in range(peaks.shape[1]):
        ax_v.hist(peaks[:, j], bins=bins, histtype="step", label=f"joint {j + 1}")
    ax_v.set_xlabel("peak |v| [°/s]")
    _finish(ax_t, legend=False)
    _finish(ax_v)
    fig.suptitle(f"{int(ok.sum())} of {len(batch)} {batch.profile} moves planned")
    fig.tight_layout()
    return Plot(fig)


_BATCH_UNITS = {"duration_s": "s", "final_joint_error_deg": "°", "max_final_joint_error_deg": "°",
                "final_tcp_error_mm": "mm", "stops": "stops", "peak_jerk": "mm/s³", "rms_jerk": "mm/s³"}


def plot_batch_metrics(batch, metric: str = "final_tcp_error_mm", *, bins: int = 40, ax=None) -> Plot:
    """The spread of one metric over a batch of simulated moves: a histogram, with its median
    (per joint for ``final_joint_error_deg``)."""
    from ._checks import as_choice

    as_choice(metric, "metric", tuple(_BATCH_UNITS))
    values = getattr(batch, metric)
    if values is None:
        from .errors import InvalidInputError

        raise InvalidInputError(f"this batch has no {metric}: it was simulated without a robot (robot=None).")
    fig, ax = _axes(ax, figsize=(6, 3.2))
    columns = values.reshape(len(values), -1)
    for j in range(columns.shape[1]):
        label = f"joint {j + 1}" if columns.shape[1] > 1 else None
        ax.hist(columns[:, j], bins=bins, histtype="step" if columns.shape[1] > 1 else "bar", alpha=0.8, label=label)
        ax.axvline(np.median(columns[:, j]), color=f"C{j}", ls="--", lw=1)
    ax.set_xlabel(f"{metric.replace('_', ' ')} [{_BATCH_UNITS[metric]}]")
    ax.set_ylabel("moves")
    where = f" on the {batch.robot.name}" if batch.robot is not None else ""
    ax.set_title(f"{len(values)} simulated moves{where} (dashed: median)", fontsize=10)
    _finish(ax, legend=columns.shape[1] > 1)
    fig.tight_layout()
    return Plot(fig)


def plot_class_scores(scores, points) -> Plot:
    """Histograms of a class's scores, one per exercise: ``scores`` maps each exercise's key to the
    points every submission earned, ``points`` to the points it is worth. Drawn on a figure of its
    own, outside pyplot (nothing to close), for a report saved to a file.

    >>> plot_class_scores({"cubic": [3.0, 0.0, 1.5], "t1-max": [2.0, 2.0, 0.0]}, {"cubic": 3.0, "t1-max": 2.0})
    Plot('cubic', 2 axes, 0 lines)
    """
    from matplotlib.figure import Figure

    keys = list(scores) or ["none"]
    columns = min(3, len(keys))
    rows = -(-len(keys) // columns)
    fig = Figure(figsize=(min(MAX_WIDTH, 2.7 * columns), 2.4 * rows))
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[len(keys):]:
        ax.set_visible(False)
    for ax, key in zip(axes, keys):
        values = list(scores.get(key, []))
        top = points.get(key, 1.0) or 1.0
        ax.hist(values, bins=min(10, max(1, len(set(values)))), range=(0, top), color="tab:blue", edgecolor="white")
        ax.set_title(key)
        ax.set_xlabel("points")
        ax.set_ylabel("submissions")
    fig.tight_layout()
    return Plot(fig)


def plot_profile_comparison(comparison, *, ax=None) -> Plot:
    """Profiles compared on the same motors: each profile's final TCP errors over every move and
    motor set (a box: quartiles, whiskers at the 5th and 95th percentiles, the worst as a dot),
    with the mean peak speed of its plans on a second axis."""
    fig, ax = _axes(ax, figsize=(8, 3.8))
    errors = [e[np.isfinite(e)] for e in comparison.final_tcp_error_mm.reshape(len(comparison.names), -1)]
    x = np.arange(len(comparison.names))
    ax.boxplot(errors, positions=x, whis=(5, 95), showfliers=False, widths=0.5)
    ax.plot(x, [e.max() if e.size else np.nan for e in errors], "k.", label="worst run")
    ax.set_xticks(x, comparison.names, rotation=15, fontsize="small")
    ax.set_ylabel("final TCP error [mm]")
    ax.set_yscale("log")  # from a tenth of a millimetre to tens of them
    low, high = ax.get_ylim()
    ax.set_ylim(low, high * 6)  # room above the worst runs for the legends
    speed = ax.twinx()
    peaks = np.nanmean(comparison.peak_speed, axis=1)
    speed.plot(x, peaks, "s", color="tab:red", label="peak speed of the plans")
    speed.set_ylim(0, np.nanmax(peaks) * 1.35)
    speed.set_ylabel("mean peak joint speed [°/s]", color="tab:red")
    ax.set_title(f"{len(comparison.moves)} moves x {comparison.motor_sets} motor sets on the {comparison.robot.name}, "
                 f"k = {comparison.slots}", fontsize=10)
    _finish(ax, loc="upper left")
    speed.legend(loc="upper right", fontsize="small")
    fig.tight_layout()
    return Plot(fig)


def plot_profile_shapes(moves: dict, joint: int = 0, *, points: int = 600) -> Plot:
    """One joint's velocity, acceleration and jerk under several plans of the same move (a dict of
    label: Trajectory), each against its own time; the planner's floor v_min shaded."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(MAX_WIDTH, 6.2))
    floor = None
    for k, (label, move) in enumerate(moves.items()):
        state = move.sample(points)
        for ax, values in zip(axes, (state.v, state.a, state.jerk)):
            ax.plot(state.t, values[:, joint], color=f"C{k}", lw=1.4, label=label)
        if move.servos is not None:
            floor = move.servos[joint].v_min
    if floor is not None:
        axes[0].axhspan(-floor, floor, color="0.85", zorder=0, label="below v_min")
    for ax, unit in zip(axes, ("velocity [°/s]", "acceleration [°/s²]", "jerk [°/s³]")):
        ax.set_ylabel(unit)
        _finish(ax, legend=ax is axes[0], loc="upper right")
    axes[2].set_yscale("symlog", linthresh=1e3)  # a cubic's constant jerk beside an S-curve's limit
    axes[2].set_yticks([-1e5, -1e4, -1e3, 0, 1e3, 1e4, 1e5])
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"joint {joint + 1}, one move under each profile", fontsize=10)
    fig.tight_layout()
    return Plot(fig)
