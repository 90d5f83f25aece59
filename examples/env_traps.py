"""The environments' trap figures: one trap scene per env with the end-effector paths of the greedy policy
("target = goal", stuck at the trap) and of a scripted detour (``torchfabrics.envs.policies``).

    python examples/env_traps.py --out docs/img/

writes ``envs_traps.png`` (PointMass-v0 and PlanarArm-v0), ``panda_trap.png`` (PandaReach-v0) and
``panda_scenes.png`` (PandaReach-v0's scene options: a shelf on a box table with the greedy path into it, spheres
moving over a plane table, the same seen as a depth camera's points).
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from torchfabrics.envs import PandaReachTask, PlanarArmTask, PointMassTask
from torchfabrics.envs.episodes import episode_steps
from torchfabrics.envs.policies import greedy, lift_detour, waypoint
from torchfabrics.envs.render import DPI, draw_scene, draw_scene_3d
from torchfabrics.envs.rng import episode_key


def end_effector_path(task, policy, seed: int) -> tuple[np.ndarray, object]:
    """The end-effector path (T, d) of the first episode of an env seeded ``seed`` under ``policy(task, state)``
    (start included, up to the step before it ends) and its start ``State``."""
    keys = episode_key(torch.tensor([seed]), torch.zeros(1, dtype=torch.int64))
    path, start = [], None
    for step in episode_steps(task, keys, lambda state, obs: policy(task, state)):
        if step.t == 0:
            start = step.state
            path.append(task.end_effector(start.q)[0])
        if bool(step.ongoing[0]):
            path.append(task.end_effector(step.result.state.q)[0])
    return torch.stack(path).cpu().numpy(), start


def trails(task, detour, seed: int) -> tuple[list, object]:
    """The greedy and detour paths of one trap episode, as ``draw_scene`` trails, and its start state."""
    trap, start = end_effector_path(task, greedy, seed)
    solved, _ = end_effector_path(task, detour, seed)
    return [(trap, "tab:red", "target = goal"), (solved, "tab:green", "detour")], start


def planar_figure(path: Path, seed: int) -> None:
    cases = [
        ("PointMass-v0", PointMassTask, waypoint),
        ("PlanarArm-v0", PlanarArmTask, functools.partial(waypoint, prefer=(0.0, 1.0))),
    ]
    fig = Figure(figsize=(8, 4), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    for i, (name, task_class, detour) in enumerate(cases):
        task = task_class(trap_fraction=1.0)
        paths, start = trails(task, detour, seed)
        ax = fig.add_subplot(1, 2, i + 1)
        draw_scene(ax, task, start, 0, paths)
        ax.set_title(name, fontsize=10)
    canvas.draw()
    fig.savefig(path)


def panda_figure(path: Path, seed: int) -> None:
    task = PandaReachTask(trap_fraction=1.0)
    paths, start = trails(task, lift_detour, seed)
    fig = Figure(figsize=(4.5, 4.5), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    draw_scene_3d(fig.add_axes((0, 0, 1, 0.93), projection="3d"), task, start, 0, paths)
    fig.suptitle("PandaReach-v0: a sphere wall between start and goal", fontsize=10)
    canvas.draw()
    fig.savefig(path)


def scenes_figure(path: Path, seed: int) -> None:
    cases = [
        ("table + shelf (greedy path)", {"table": "box", "shelf": True}),
        ("table + 3 moving spheres", {"table": "plane", "moving": 3}),
        ("the shelf seen as 1,024 camera points", {"table": "plane", "shelf": True, "point_cloud": 1024}),
    ]
    fig = Figure(figsize=(12, 4.2), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    for i, (title, config) in enumerate(cases):
        task = PandaReachTask(**config)
        path_, start = end_effector_path(task, greedy, seed) if i == 0 else (None, None)
        if start is None:
            start, _ = task.reset(episode_key(torch.tensor([seed]), torch.zeros(1, dtype=torch.int64)))
        paths = [] if path_ is None else [(path_, "tab:red", "target = goal")]
        draw_scene_3d(fig.add_axes((i / 3, 0, 1 / 3, 0.9), projection="3d"), task, start, 0, paths)
        fig.text((i + 0.5) / 3, 0.93, title, ha="center", fontsize=10)
    canvas.draw()
    fig.savefig(path)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs"), help="folder for the PNGs")
    parser.add_argument("--seed", type=int, default=2, help="the planar envs' trap episode")
    parser.add_argument("--panda-seed", type=int, default=1, help="the Panda's trap episode")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # small batched linear algebra stalls with 2 threads on a loaded 2-core box
    args.out.mkdir(parents=True, exist_ok=True)
    planar_figure(args.out / "envs_traps.png", args.seed)
    panda_figure(args.out / "panda_trap.png", args.panda_seed)
    scenes_figure(args.out / "panda_scenes.png", args.panda_seed)
    names = ", ".join(str(args.out / name) for name in ("envs_traps.png", "panda_trap.png", "panda_scenes.png"))
    print(f"wrote {names}")


if __name__ == "__main__":
    main()
