"""Plots of a run, like the paper's figures (Fig. 5-7).  Written as PNG files next to the metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.experiments.measure.run_log import RunLog

AXES = ("x", "y", "z")


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (8, 4)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=size, squeeze=False)
    return plt, fig, axes


def _label(ax, xlabel: str, ylabel: str, title: str, grid_which: str = "major") -> None:
    """Axis labels, a light grid, the legend and the title of a one-axes figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which=grid_which)
    ax.legend()
    ax.set_title(title)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_velocity(log: RunLog, path: Path, title: str) -> Path:
    """Estimated vs true target velocity, world frame (paper Fig. 5a, 5c, 6c)."""
    d = log.data
    plt, fig, ax = _figure(3, 1, (8, 6))
    for i, name in enumerate(AXES):
        ax[i, 0].plot(d["t"], d["target_velocity"][:, i], "g-", label=f"v_{name} true")
        ax[i, 0].plot(d["t"], d["v_T_hat"][:, i], "r--", label=f"v_{name} STO")
        ax[i, 0].set_ylabel(f"v_{name} (m/s)")
        ax[i, 0].legend(loc="upper right", fontsize=8)
        ax[i, 0].grid(alpha=0.3)
    ax[2, 0].set_xlabel("t (s)")
    ax[0, 0].set_title(f"{title}: target velocity")
    return _save(plt, fig, path)


def plot_distance(logs: dict[str, RunLog], path: Path, title: str) -> Path:
    """End-effector-target distance for one or more runs (paper Fig. 5b, 6b)."""
    plt, fig, ax = _figure()
    for label, log in logs.items():
        d = log.data
        ax[0, 0].plot(d["t"], np.linalg.norm(d["ee"] - d["target"], axis=1), label=label)
    ax[0, 0].set_yscale("log")
    _label(ax[0, 0], "t (s)", "|O_e - O_T| (m)", f"{title}: end-effector to target distance", grid_which="both")
    return _save(plt, fig, path)


def plot_trajectory(logs: dict[str, RunLog], path: Path, title: str) -> Path:
    """Ground-plane paths of the target and the end effector (paper Fig. 6a)."""
    plt, fig, ax = _figure(size=(7, 5))
    first = next(iter(logs.values())).data
    ax[0, 0].plot(first["target"][:, 0], first["target"][:, 1], "g-", lw=2, label="target")
    for label, log in logs.items():
        ax[0, 0].plot(log.data["ee"][:, 0], log.data["ee"][:, 1], "--", label=f"end effector ({label})")
    ax[0, 0].axis("equal")
    _label(ax[0, 0], "x (m)", "y (m)", f"{title}: paths in the ground plane")
    return _save(plt, fig, path)


def plot_visual_error(log: RunLog, path: Path, title: str) -> Path:
    """Components of e = h_o - h_t in the camera frame (paper Fig. 7c)."""
    d = log.data
    plt, fig, ax = _figure()
    for i, name in enumerate(AXES):
        ax[0, 0].plot(d["t"], d["e"][:, i], label=f"e_{name}")
    _label(ax[0, 0], "t (s)", "e", f"{title}: visual error (camera frame)")
    return _save(plt, fig, path)


def plot_centroids(log: RunLog, path: Path, title: str) -> Path:
    """h_o (red dotted) and h_t (blue solid) on the sphere, over time and in 3-D (paper Fig. 7a/b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = log.data
    fig = plt.figure(figsize=(11, 4.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.plot(*d["h_o"].T, "r:", label="h_o (target)")
    ax3.plot(*d["h_t"].T, "b-", label="h_t (virtual)")
    ax3.set_xlabel("x")
    ax3.set_ylabel("y")
    ax3.set_zlabel("z")
    ax3.legend()
    ax = fig.add_subplot(1, 2, 2)
    for i, name in enumerate(AXES):
        ax.plot(d["t"], d["h_o"][:, i], "r:", lw=1.5)
        ax.plot(d["t"], d["h_t"][:, i], "b-", lw=1)
        ax.annotate(name, (d["t"][-1], d["h_t"][-1, i]), fontsize=9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("h components")
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: centroids h_o (red) and h_t (blue)")
    return _save(plt, fig, path)


def plot_commands(log: RunLog, path: Path, title: str) -> Path:
    """Arm joint-velocity commands, base linear and angular velocity (paper Fig. 7d-f)."""
    d = log.data
    plt, fig, ax = _figure(3, 1, (8, 7))
    for j in range(d["q_arm_dot_cmd"].shape[1]):
        ax[0, 0].plot(d["t"], d["q_arm_dot_cmd"][:, j], label=f"q{j + 1}")
    ax[0, 0].set_ylabel("q_dot^d (rad/s)")
    ax[0, 0].legend(ncol=6, fontsize=8)
    for i, name in enumerate(AXES):
        ax[1, 0].plot(d["t"], d["v_B"][:, i], label=f"v_{name}")
        ax[2, 0].plot(d["t"], d["omega_B"][:, i], label=f"w_{name}")
    ax[1, 0].set_ylabel("base v (m/s, world)")
    ax[2, 0].set_ylabel("base w (rad/s, body)")
    ax[2, 0].set_xlabel("t (s)")
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
        a.legend(ncol=6, fontsize=8)
    ax[0, 0].set_title(f"{title}: commands and base motion")
    return _save(plt, fig, path)


def plot_run(log: RunLog, out_dir: Path, title: str, baseline: RunLog | None = None) -> list[Path]:
    """All figures of one run; with ``baseline`` the distance and path plots compare with woSTO."""
    logs = {"this run": log} if baseline is None else {"with STO": log, "woSTO": baseline}
    return [
        plot_velocity(log, out_dir / "velocity.png", title),
        plot_distance(logs, out_dir / "distance.png", title),
        plot_trajectory(logs, out_dir / "trajectory_xy.png", title),
        plot_visual_error(log, out_dir / "visual_error.png", title),
        plot_centroids(log, out_dir / "centroids.png", title),
        plot_commands(log, out_dir / "commands.png", title),
    ]
