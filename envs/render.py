"""``rgb_array`` frames of fabric scenes with matplotlib (Agg canvas, no pyplot state): 2-D scenes (circles, limits,
floor, the robot's polyline) and 3-D scenes (spheres, the arm's joint origins and TCP).

``examples/env_traps.py`` draws the README's figures with ``draw_scene`` / ``draw_scene_3d``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

SIZE_PX, DPI = 400, 100


def draw_scene(ax, task, state, index: int, trails=()) -> None:
    """Draw sub-env ``index`` of a 2-D task (obstacles, goal, limits/floor, robot) on ``ax``; ``trails``:
    (points (T, 2), color, label) paths to overlay."""
    lo, hi = task.workspace_lo.cpu().numpy(), task.workspace_hi.cpu().numpy()
    scene = state.scene
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    for center, radius in _active_obstacles(scene, index):
        ax.add_patch(Circle(center, radius, color="tab:gray", alpha=0.8))
    for kind, value in task.render_boundaries():
        if kind == "box":  # coordinate limits ((x0, y0), (x1, y1))
            (x0, y0), (x1, y1) = value
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", lw=1.5))
        elif kind == "floor":  # floor height
            ax.axhspan(lo[1], value, color="saddlebrown", alpha=0.4)
    for points, color, label in trails:
        ax.plot(points[:, 0], points[:, 1], "-", color=color, lw=2, label=label)
    goal = scene.goal[index].cpu().numpy()
    ax.plot(goal[0], goal[1], marker="*", color="tab:green", markersize=16)
    body = task.skeleton(state.q[index : index + 1])[0].detach().cpu().numpy()  # (J, 2)
    ax.plot(body[:, 0], body[:, 1], "-o", color="tab:blue", lw=3, markersize=6)
    if trails:
        ax.legend(loc="upper left", fontsize=8)


def draw_scene_3d(ax, task, state, index: int, trails=()) -> None:
    """Draw sub-env ``index`` of a 3-D task on the 3-D axes ``ax``: obstacles, goal, the arm's joints and TCP;
    ``trails``: (points (T, 3), color, label) paths to overlay."""
    lo, hi = task.workspace_lo.cpu().numpy(), task.workspace_hi.cpu().numpy()
    scene = state.scene
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])  # (3, 9, 16)
    for center, radius in _active_obstacles(scene, index):
        ax.plot_surface(*(center[:, None, None] + radius * unit), color="tab:gray", alpha=0.5, linewidth=0)
    for points, color, label in trails:
        ax.plot(*points.T, "-", color=color, lw=2, label=label)
    ax.scatter(*scene.goal[index].cpu().numpy(), marker="*", s=200, color="tab:green")
    arm = task.skeleton(state.q[index : index + 1])[0].detach().cpu().numpy()  # (J, 3)
    ax.plot(*arm.T, "-o", color="tab:blue", lw=3, markersize=4)
    ax.set(
        xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]), xticklabels=[], yticklabels=[], zticklabels=[]
    )
    ax.set_box_aspect(tuple(hi - lo), zoom=1.3)
    ax.view_init(elev=20, azim=-35)
    if trails:
        ax.legend(loc="upper left", fontsize=8)


def render_scene(task, state, index: int) -> np.ndarray:
    """A (SIZE_PX, SIZE_PX, 3) uint8 frame of sub-env ``index`` (3-D axes for a task with ``dim`` 3)."""
    fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    if task.dim == 3:
        draw_scene_3d(fig.add_axes((0, 0, 1, 1), projection="3d"), task, state, index)
    else:
        draw_scene(fig.add_axes((0, 0, 1, 1)), task, state, index)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _active_obstacles(scene, index: int):
    """(center (d,), radius) of sub-env ``index``'s active obstacles, as numpy."""
    centers, radii = scene.centers[index].cpu().numpy(), scene.radii[index].cpu().numpy()
    return [(c, r) for c, r, active in zip(centers, radii, scene.mask[index].cpu().numpy(), strict=True) if active]
