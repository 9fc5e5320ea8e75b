"""Plots of morolab's results. Computing never plots: these are called by the ``.plot()``
methods and return the matplotlib Figure, so a lesson can keep it and update it in place."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_trajectory", "plot_schedule", "plot_servo", "plot_line", "plot_robot", "plot_tcp_path", "plot_recording",
           "plot_move_batch", "plot_batch_metrics"]

_PANELS = {
    "q": ("q", "position [°]"),
    "v": ("v", "velocity [°/s]"),
    "a": ("a", "acceleration [°/s²]"),
    "j": ("jerk", "jerk [°/s³]"),
}


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _axes(ax, rows: int = 1, **kwargs):
    if ax is not None:
        return ax.figure, ax
    fig, axes = _pyplot().subplots(rows, 1, squeeze=False, **kwargs)
    return fig, axes[0, 0] if rows == 1 else axes[:, 0]


def plot_trajectory(trajectory, quantities: str = "qvaj", *, points: int = 400):
    """Position, velocity, acceleration and jerk of each joint against time."""
    from ._checks import as_choice

    for letter in quantities:
        as_choice(letter, "each letter of quantities", tuple(_PANELS))
    plt = _pyplot()
    fig, axes = plt.subplots(len(quantities), 1, sharex=True, squeeze=False, figsize=(7, 1.9 * len(quantities) + 0.6))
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
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{trajectory.profile} trajectory, {trajectory.duration:.3g} s")
    fig.tight_layout()
    return fig


def plot_schedule(schedule, trajectory=None, *, joints=None):
    """Commanded velocity (steps) and PWM per joint, with the region below v_min shaded."""
    plt = _pyplot()
    fig, (ax_v, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.4))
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
    for ax in (ax_v, ax_p):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    return fig


def plot_servo(servo, ax=None, *, pwm_range: int = 60):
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
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig


def plot_line(path, ax=None):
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
    return fig


def _robot_axes(robot, ax):
    plt = _pyplot()
    if ax is not None:
        return ax.figure, ax
    if robot.view == "3d":
        fig = plt.figure(figsize=(5.5, 5))
        return fig, fig.add_subplot(projection="3d")
    fig, ax = plt.subplots(figsize=(5.5, 5))
    return fig, ax


def _view_coords(robot, pts: np.ndarray, q=None):
    """Project 3-D points (mm) onto the robot's drawing plane (the robot says how)."""
    return robot.project(pts, q)


def _view_labels(robot):
    return robot.axis_labels()


def plot_robot(robot, q, ax=None):
    """The robot's links at joint angles ``q``: top view for the SCARAs, side view for the
    palletiser and the 2D delta, 3-D for the 3D delta."""
    q = robot.as_joints(q).reshape(robot.joints)
    fig, ax = _robot_axes(robot, ax)
    for k, line in enumerate(robot.links(q)):
        coords = _view_coords(robot, line, q)
        ax.plot(*coords, "-o", color="tab:blue" if k == 0 else "tab:gray", lw=2.5 if k == 0 else 1.5, ms=4)
    tcp = robot.fk(q)
    if robot.view == "3d":
        ax.scatter(*tcp, color="tab:red", s=30, label="TCP")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]")
        ax.invert_zaxis()  # the library's z grows downward from the top of the delta
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(_view_labels(robot)[0])
        ax.set_ylabel(_view_labels(robot)[1])
        ax.grid(alpha=0.3)
    angles = ", ".join(f"{v:.4g}" for v in q)
    ax.set_title(f"{robot.title} at ({angles})°")
    return fig


def plot_tcp_path(trajectory, *, points: int = 400, ax=None):
    """The planned TCP path of a move planned for a robot, with its waypoints."""
    robot = trajectory.robot
    if robot is None:
        from .errors import InvalidInputError

        raise InvalidInputError("plot_path needs a trajectory planned for a robot (robot=...).")
    t = np.linspace(0.0, trajectory.duration, points)
    path = trajectory.tcp(t)
    fig, ax = _robot_axes(robot, ax)
    plot_robot(robot, trajectory.waypoints[0], ax=ax)
    through = robot.fk(trajectory.waypoints)
    if robot.view == "3d":
        ax.plot(path[:, 0], path[:, 1], path[:, 2], color="tab:orange", label="planned TCP path")
        ax.scatter(through[:, 0], through[:, 1], through[:, 2], color="k", s=12, label="waypoints")
    else:
        ax.plot(*_view_coords(robot, path), color="tab:orange", label="planned TCP path")
        ax.plot(*_view_coords(robot, through), "k.", label="waypoints")
    if trajectory.path is not None:
        ends = robot.fk(trajectory.waypoints[[0, -1]]) if trajectory.poses is None else np.asarray(trajectory.poses)[[0, -1]]
        if robot.view == "3d":
            ax.plot(ends[:, 0], ends[:, 1], ends[:, 2], ":", color="0.3", label="the line")
        else:
            ax.plot(*_view_coords(robot, ends), ":", color="0.3", label="the line")
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{robot.title}: {trajectory.profile}, {trajectory.duration:.3g} s")
    return fig


def plot_recording(recording, *, target=None):
    """What a backend recorded: joint angles (true and read out) and PWM against time, and the TCP
    path against the target path (a linear move's line, or ``target``: a planned Trajectory)."""
    plt = _pyplot()
    has_path = recording.robot is not None and recording.tcp is not None
    fig = plt.figure(figsize=(11 if has_path else 7, 5.5))
    grid = fig.add_gridspec(2, 2 if has_path else 1, width_ratios=[1.3, 1] if has_path else None)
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
    ax_q.legend(loc="best", fontsize="small")
    for ax in (ax_q, ax_p):
        ax.grid(alpha=0.3)
    ax_q.set_title(f"{recording.mode}, {recording.duration:.3g} s", fontsize="medium")
    if has_path:
        robot = recording.robot
        ax = fig.add_subplot(grid[:, 1], projection="3d" if robot.view == "3d" else None)
        pick = (0, 1) if robot.view == "top" else (0, 2)
        cols = [0, 1, 2] if robot.view == "3d" else list(pick)
        ax.plot(*(recording.tcp[:, c] for c in cols), color="tab:blue", label="TCP (simulated)")
        if recording.line is not None:
            ax.plot(*(recording.line[:, c] for c in cols), ":", color="0.3", label="target line")
        if target is not None:
            planned = target.tcp(np.linspace(0, target.duration, 300))
            ax.plot(*(planned[:, c] for c in cols), "--", color="tab:orange", label="planned")
        if recording.goal is not None:
            g = robot.fk(recording.goal)
            ax.plot(*([g[c]] for c in cols), "x", color="tab:red", ms=9, label="goal")
        if robot.view != "3d":
            ax.set_aspect("equal", adjustable="datalim")
            labels = {"top": ("x [mm]", "y [mm]")}.get(robot.view, ("x [mm]", "z [mm]"))  # TCP columns, not the arm plane
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
            ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        ax.set_title("TCP path")
    fig.tight_layout()
    return fig


def animate(robot, motion, *, fps: int = 20, trail: bool = True):
    """An animation of ``robot`` following ``motion``: a Trajectory planned for it, or a
    Recording of a run. Returns a matplotlib FuncAnimation; in a notebook show it with
    ``IPython.display.HTML(anim.to_jshtml())``."""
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
    import matplotlib.pyplot as plt

    with plt.ioff():  # the animation is shown as HTML, not as a live figure too
        fig, ax = _robot_axes(robot, None)
    tcp = robot.fk(q, check=False)
    links = [robot.links(row) for row in q]
    all_pts = np.vstack([np.vstack(frame) for frame in links])
    drawn = []
    for k, line in enumerate(links[0]):
        coords = _view_coords(robot, line, q[0])
        (artist,) = ax.plot(*coords, "-o", color="tab:blue" if k == 0 else "tab:gray", lw=2.5 if k == 0 else 1.5, ms=4)
        drawn.append(artist)
    (path,) = ax.plot([], [], color="tab:orange", lw=1) if robot.view != "3d" else ax.plot([], [], [], color="tab:orange", lw=1)
    if robot.view != "3d":
        x, y = _view_coords(robot, all_pts, q[0])
        pad = 10.0
        ax.set_xlim(np.nanmin(x) - pad, np.nanmax(x) + pad)
        ax.set_ylim(np.nanmin(y) - pad, np.nanmax(y) + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(_view_labels(robot)[0])
        ax.set_ylabel(_view_labels(robot)[1])
        ax.grid(alpha=0.3)
    title = ax.set_title("")

    def frame(i):
        for artist, line in zip(drawn, links[i]):
            coords = _view_coords(robot, line, q[i])
            if robot.view == "3d":
                artist.set_data(coords[0], coords[1])
                artist.set_3d_properties(coords[2])
            else:
                artist.set_data(*coords)
        if trail:
            if robot.view == "3d":
                path.set_data(tcp[: i + 1, 0], tcp[: i + 1, 1])
                path.set_3d_properties(tcp[: i + 1, 2])
            else:
                path.set_data(*_view_coords(robot, tcp[: i + 1]))
        title.set_text(f"{robot.title}, t = {t[i]:.2f} s")
        return [*drawn, path, title]

    anim = FuncAnimation(fig, frame, frames=len(t), interval=1000 / fps, blit=False)
    anim.figure = fig  # a public handle: plt.close(anim.figure) when done
    return anim


def plot_move_batch(batch, *, bins: int = 40):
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
    ax_v.legend(loc="best", fontsize="small")
    fig.suptitle(f"{int(ok.sum())} of {len(batch)} {batch.profile} moves planned")
    fig.tight_layout()
    return fig


_BATCH_UNITS = {"duration_s": "s", "final_joint_error_deg": "°", "max_final_joint_error_deg": "°",
                "final_tcp_error_mm": "mm", "stops": "stops", "peak_jerk": "mm/s³", "rms_jerk": "mm/s³"}


def plot_batch_metrics(batch, metric: str = "final_tcp_error_mm", *, bins: int = 40, ax=None):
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
    if columns.shape[1] > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
