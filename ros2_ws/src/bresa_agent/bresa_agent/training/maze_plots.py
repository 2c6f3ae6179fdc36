"""Fig. 9 of the paper for a maze episode: the risk over time, and the peg's path over the maze with a
stiffness ellipse at each decision and the recovery actions in red."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Ellipse, Polygon  # noqa: E402

from bresa_agent import atomic
from bresa_agent.training.run_records import read_actions, read_trajectory, recorded_episodes, seed_dirs  # noqa: E402
from bresa_core.stiffness import translational_stiffness  # noqa: E402

TICK_S = 0.001
"""One trajectory row per 1 kHz control tick."""


def _draw_maze(ax, layout) -> None:
    for wall in layout.walls():
        c, (a, b), yaw = np.asarray(wall.center), wall.half_size, wall.yaw
        u, v = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
        corners = [c + sa * a * u + sb * b * v for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        ax.add_patch(Polygon(corners, closed=True, color="tab:blue", alpha=0.35, lw=0))
    ax.plot(*layout.centerline.T, color="0.75", lw=0.8, ls="--", zorder=0)
    ax.add_patch(Circle(layout.start, 0.006, color="tab:green", zorder=4))
    ax.add_patch(Circle(layout.goal, layout.goal_radius, color="gold", alpha=0.6, zorder=0))
    low, high = layout.bounds()
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _stiffness_ellipse(
    x: float, y: float, dx: float, dy: float, k1: float, k2: float, recovery: bool, scale: float = 1.2e-5
) -> Ellipse:
    """The x-y block of K_t as an ellipse whose axes are the principal stiffnesses (``scale`` m per N/m)."""
    values, vectors = np.linalg.eigh(translational_stiffness(np.array([dx, dy]), k1, k2)[:2, :2])
    angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
    return Ellipse(
        (x, y),
        2 * scale * values[1],
        2 * scale * values[0],
        angle=angle,
        fill=False,
        lw=0.7,
        color="red" if recovery else "tab:purple",
        alpha=0.8,
    )


def plot_maze_episode(trajectory_csv: Path, layout, out: Path, title: str) -> Path:
    """Fig. 9 for one recorded episode: risk over time (top), path with stiffness ellipses (bottom); with
    the random pushes of a model test (``episode_K_pushes.csv`` beside it), where and when they came."""
    t = read_trajectory(trajectory_csv)
    actions_csv = Path(trajectory_csv).with_name(Path(trajectory_csv).stem + "_actions.csv")
    actions = read_actions(actions_csv) if actions_csv.is_file() else {}
    pushes_csv = Path(trajectory_csv).with_name(Path(trajectory_csv).stem + "_pushes.csv")
    pushes = np.loadtxt(pushes_csv, delimiter=",", skiprows=1, ndmin=2) if pushes_csv.is_file() else np.zeros((0, 4))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 9), gridspec_kw={"height_ratios": [1, 2.6]})
    if len(t):
        time = np.arange(1, len(t) + 1) * TICK_S
        top.plot(time, t[:, 2], lw=0.8, color="tab:blue", label="Q_risk(s_hat, a_hat)")
        rec = t[:, 3] > 0
        top.fill_between(time, 0, 1, where=rec, color="red", alpha=0.15, lw=0, label="recovery action")
        for i, (start, _, _, duration) in enumerate(pushes):  # one tick per row, so row k is at (k + 1) ms
            top.axvspan(start, start + duration, color="tab:orange", alpha=0.3, lw=0, label="push" if i == 0 else None)
    top.set_xlabel("time (s)")
    top.set_ylabel("risk")
    top.set_ylim(0, 1)
    top.grid(alpha=0.3)
    if len(t):
        top.legend(loc="upper right", fontsize=8)
    _draw_maze(bottom, layout)
    if len(t):
        sc = bottom.scatter(t[:, 0], t[:, 1], c=t[:, 2], cmap="viridis", vmin=0, vmax=1, s=1.5, zorder=2)
        rec = t[:, 3] > 0
        bottom.scatter(t[rec, 0], t[rec, 1], color="red", s=2.5, zorder=3)
        for start, fx, fy, _ in pushes:  # an arrow from where the peg was, 1 mm per N
            k = min(max(int(round(start / TICK_S)) - 1, 0), len(t) - 1)
            bottom.annotate(
                "",
                xy=(t[k, 0] + 1e-3 * fx, t[k, 1] + 1e-3 * fy),
                xytext=(t[k, 0], t[k, 1]),
                zorder=4,
                arrowprops=dict(arrowstyle="->", color="tab:orange", lw=1.2),
            )
        fig.colorbar(sc, ax=bottom, label="Q_risk", shrink=0.7)
    if actions:
        for x, y, dx, dy, k1, k2, r in zip(
            actions["x"], actions["y"], actions["dx"], actions["dy"], actions["K1"], actions["K2"], actions["recovery"]
        ):
            bottom.add_patch(_stiffness_ellipse(x, y, dx, dy, k1, k2, r > 0))
    bottom.set_title(
        "peg path; ellipses: stiffness K1, K2 per decision (red: recovery)"
        + ("; arrows: pushes, 1 mm per N" if len(pushes) else ""),
        fontsize=9,
    )
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def plot_maze_trajectories(run_dir: Path, layout, title: str) -> list[Path]:
    """Fig. 9 for the first and last recorded episodes of the first seed."""
    dirs = seed_dirs(run_dir)
    files = recorded_episodes(dirs[0]) if dirs else []
    picks = [files[0], files[-1]] if len(files) > 1 else files
    return [
        plot_maze_episode(f, layout, Path(run_dir) / f"maze_{dirs[0].name}_{f.stem}.png", f"{title}, {f.stem}")
        for f in picks
    ]
