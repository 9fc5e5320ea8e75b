"""Plots of morolab's results. Computing never plots: these are called by the ``.plot()``
methods and return the matplotlib Figure, so a lesson can keep it and update it in place."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_trajectory", "plot_schedule", "plot_servo", "plot_line"]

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
