"""``rgb_array`` frames of 2-D fabric scenes with matplotlib (Agg canvas, no pyplot state).

``python -m torchfabrics.envs.render --out docs/img`` draws the README figure: one trap scene per env with
the end-effector paths of the greedy policy and of the scripted detour.
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

SIZE_PX, DPI = 400, 100


def draw_scene(ax, task, state, index: int, trails=()) -> None:
    """Draw sub-env ``index`` (obstacles, goal, limits/floor, robot) on ``ax``; ``trails``: (points (T, 2),
    color, label) paths to overlay."""
    lo, hi = task.workspace_lo.cpu().numpy(), task.workspace_hi.cpu().numpy()
    scene = state.scene
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    centers, radii = scene.centers[index].cpu().numpy(), scene.radii[index].cpu().numpy()
    for center, radius, active in zip(centers, radii, scene.mask[index].cpu().numpy(), strict=True):
        if active:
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


def render_scene(task, state, index: int) -> np.ndarray:
    """A (SIZE_PX, SIZE_PX, 3) uint8 frame of sub-env ``index``."""
    fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    draw_scene(fig.add_axes((0, 0, 1, 1)), task, state, index)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def end_effector_path(env, policy, seed: int) -> tuple[np.ndarray, object]:
    """End-effector path (T, 2) of sub-env 0's first episode under ``policy``, and its start state."""
    env.reset(seed=seed)
    start = env._state
    path = [env.task.end_effector(start.q)[0].cpu().numpy()]
    for _ in range(env.max_episode_steps):
        _, _, terminated, truncated, _ = env.step(policy(env.task, env._state).cpu().numpy())
        if terminated[0] or truncated[0]:
            break
        path.append(env.task.end_effector(env._state.q)[0].cpu().numpy())
    return np.stack(path), start


def main() -> None:
    from .planar_arm import PlanarArmVectorEnv
    from .point_mass import PointMassVectorEnv
    from .policies import greedy, waypoint

    parser = argparse.ArgumentParser(description="draw the greedy-vs-detour figure of the fabric envs")
    parser.add_argument("--out", type=Path, default=Path("outputs"))
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args()
    cases = [
        ("PointMass-v0", PointMassVectorEnv, waypoint),
        ("PlanarArm-v0", PlanarArmVectorEnv, functools.partial(waypoint, prefer=(0.0, 1.0))),
    ]
    fig = Figure(figsize=(8, 4), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    for i, (name, env_class, detour) in enumerate(cases):
        env = env_class(num_envs=1, trap_fraction=1.0)
        trap, start = end_effector_path(env, greedy, args.seed)
        solved, _ = end_effector_path(env, detour, args.seed)
        ax = fig.add_subplot(1, 2, i + 1)
        draw_scene(ax, env.task, start, 0, [(trap, "tab:red", "target = goal"), (solved, "tab:green", "detour")])
        ax.set_title(name, fontsize=10)
    args.out.mkdir(parents=True, exist_ok=True)
    canvas.draw()
    fig.savefig(args.out / "envs_traps.png")
    print(f"wrote {args.out / 'envs_traps.png'}")


if __name__ == "__main__":
    main()
